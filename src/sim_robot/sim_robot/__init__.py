"""A MuJoCo arm with a ros2_control robot's interfaces (see docs/architecture.md)."""

import os

# Nothing here renders: MuJoCo without a GL backend (as robot_model; a user's own MUJOCO_GL wins).
os.environ.setdefault("MUJOCO_GL", "disable")

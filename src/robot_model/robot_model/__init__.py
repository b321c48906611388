"""One robot description (MJCF or URDF) for every node: joints, limits, frames, the MuJoCo model.

`description.py` loads a model and selects the task's joints; `kinematics.py` (forward kinematics for
task-space costs) builds on it. No ROS import: nodes pass the file path or the URDF text they received.
"""

import os

# Nothing here renders: with MUJOCO_GL unset, `import mujoco` loads a GL backend (glfw, which probes its
# library in a child process that a Ctrl-C then leaves writing to a closed pipe). A user's own value wins.
os.environ.setdefault("MUJOCO_GL", "disable")

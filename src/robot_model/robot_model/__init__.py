"""One robot description (MJCF or URDF) for every node: joints, limits, frames, the MuJoCo model.

`description.py` loads a model and selects the task's joints; `kinematics.py` (forward kinematics for
task-space costs) builds on it. No ROS import: nodes pass the file path or the URDF text they received.
"""

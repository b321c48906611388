"""The robot description: a MuJoCo model loaded from an MJCF or URDF file, with the task's joints selected.

(Work in progress: the loader lands in the next commit.)
"""

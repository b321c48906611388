"""DMP integration and the paper's cost functions (numpy only, no ROS import)."""

from .quiet_start import quiet_until_running

quiet_until_running()  # first: a stop while a node process imports prints one line, no traceback

from .amplitude_cost import AmplitudeCost
from .discrete_dmp import DiscreteDmp
from .rhythmic_dmp import RhythmicDmp
from .task import Task, TaskError, load_task
from .transformation_system import Rollouts
from .via_point_cost import ViaPointCost

__all__ = ["AmplitudeCost", "DiscreteDmp", "RhythmicDmp", "Rollouts", "Task", "TaskError", "ViaPointCost", "load_task"]

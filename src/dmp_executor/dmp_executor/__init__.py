"""DMP integration and the paper's cost functions (numpy only, no ROS import).

The names below load their module on first use (PEP 562), so that ``import dmp_executor`` is cheap:
a node process installs its quiet stop handler (:mod:`pi2_msgs_py.quiet_start`) before numpy loads.
"""

from importlib import import_module

_EXPORTS = {
    "AmplitudeCost": ".amplitude_cost",
    "DiscreteDmp": ".discrete_dmp",
    "RhythmicDmp": ".rhythmic_dmp",
    "Rollouts": ".transformation_system",
    "Task": ".task",
    "TaskError": ".task",
    "ViaPointCost": ".via_point_cost",
    "load_task": ".task",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name], __name__), name)

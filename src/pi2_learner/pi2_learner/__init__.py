"""The PI² family of learners (numpy only, ask/tell) and the nodes that run them over ROS 2.

The names below load their module on first use (PEP 562), so that ``import pi2_learner`` is cheap:
a node process installs its quiet stop handler (:mod:`pi2_msgs_py.quiet_start`) before numpy loads.
"""

from importlib import import_module

_EXPORTS = {
    "CmaEs": ".cma_es",
    "Learner": ".learner",
    "Pi2": ".pi2",
    "Pi2Cma": ".pi2_cma",
    "PiBb": ".pibb",
    "PiBbCma": ".pibb_cma",
    "VARIANTS": ".variants",
    "make_learner": ".variants",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name], __name__), name)

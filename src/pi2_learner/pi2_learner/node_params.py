"""The parameters of the learner and coordinator nodes, as data (no rclpy): each node declares its
table as its struct (``param_struct``: ``declare``), and the launcher checks every node's parameters against the same
tables before it starts anything (the recorder's is ``pi2_recording.recorder_params``, the
executor's ``dmp_executor.executor_params``).
The ``task.*`` parameters are the task's (``dmp_executor.task_params``), checked by building the task.
"""

from __future__ import annotations

from dataclasses import replace

from pi2_msgs_py.param_struct import param_struct
from pi2_msgs_py.params import RUN_ID_PATTERN, RUN_ID_TEXT, ParamSpec

from .variants import DEFAULT_VARIANT, LEARNER_OPTIONS, VARIANTS

__all__ = ["LEARNER_PARAMS", "COORDINATOR_PARAMS", "LearnerParams", "CoordinatorParams", "by_name", "learner_options"]

_BIG = 10**6


def by_name(*specs: ParamSpec) -> dict[str, ParamSpec]:
    return {s.name: s for s in specs}


#: what the learner node declares otherwise than the option's own default: a ROS parameter cannot be
#: unset, so 0 stands for the learner's default floor, and a node run is seeded (1) unless told otherwise
_NODE_DEFAULTS = {
    "eigenvalue_floor": {
        "default": 0.0,
        "low_open": False,  # 0 is the node's "unset"
        "description": LEARNER_OPTIONS["eigenvalue_floor"].description.replace("(default ", "(0: "),
    },
    "seed": {"default": 1},
}

LEARNER_PARAMS = by_name(
    ParamSpec("variant", "string", DEFAULT_VARIANT, "learner: " + ", ".join(VARIANTS), choices=tuple(VARIANTS)),
    ParamSpec("updates", "integer", 1000, "number of updates U", 1, 10**8),
    *(replace(option, **_NODE_DEFAULTS.get(name, {})) for name, option in LEARNER_OPTIONS.items()),
    ParamSpec(
        "run_id",
        "string",
        "",
        "run id in every message (default: random)",
        pattern=RUN_ID_PATTERN,
        pattern_text=RUN_ID_TEXT,
    ),
    ParamSpec(
        "expected_subscribers",
        "integer",
        2,
        "start when this many nodes subscribe to rollouts (executors + coordinator + recorder)",
        1,
        _BIG,
    ),
    ParamSpec(
        "start_timeout",
        "double",
        30.0,
        "seconds to wait for expected_subscribers before starting with "
        "those there (the coordinator and the watchers are always waited for; 0: no limit)",
        0.0,
        1e6,
    ),
    ParamSpec(
        "watcher_timeout",
        "double",
        60.0,
        "seconds to wait for the coordinator and the watchers before the run fails (0: no limit)",
        0.0,
        1e6,
    ),
    ParamSpec(
        "watchers",
        "integer",
        0,
        "nodes that must see the whole run (a recorder, monitors): the run starts "
        "when they subscribe to every output topic too",
        0,
        _BIG,
    ),
    ParamSpec("progress_every", "integer", 50, "log progress every this many updates", 1, 10**8),
    ParamSpec(
        "progress_seconds",
        "double",
        10.0,
        "on a robot run also log progress when this many s of wall time passed since the last line (0: never)",
        0.0,
        _BIG,
    ),
    ParamSpec("result_file", "string", "", "write the run's result as JSON here at the end (its directory must exist)"),
    ParamSpec(
        "checkpoint", "string", "", "save the run's state here (JSON) after every update (its directory must exist)"
    ),
    ParamSpec("resume", "bool", False, "continue from the checkpoint (same run id, same random stream)"),
    ParamSpec(
        "overwrite",
        "bool",
        False,
        "replace result_file and checkpoint if they exist (default: refuse to start; with resume they "
        "are the run's own and continued)",
    ),
)

COORDINATOR_PARAMS = by_name(
    ParamSpec(
        "retry_timeout",
        "double",
        2.0,
        "seconds without progress before missing rollouts are requested again",
        0.01,
        3600.0,
    ),
    ParamSpec(
        "executor_timeout",
        "double",
        60.0,
        "seconds an open iteration waits with no executor connected before the run fails (0: forever)",
        0.0,
        1e6,
    ),
    ParamSpec(
        "stall_timeout",
        "double",
        300.0,
        "seconds an open iteration waits for a new cost, its rollouts handed out again every "
        "retry_timeout, before the run fails (0: forever)",
        0.0,
        1e6,
    ),
    ParamSpec("run_id", "string", "", "serve only this run (default: the first run heard of)"),
)

#: the learner's parameters as one typed value (``LearnerParams.declare(node, given)``, ``from_given``)
LearnerParams = param_struct("LearnerParams", LEARNER_PARAMS, node="learner (pi2_learner/learner)")
#: the coordinator's
CoordinatorParams = param_struct("CoordinatorParams", COORDINATOR_PARAMS, node="coordinator (pi2_learner/coordinator)")


def learner_options(params, assigned) -> dict:
    """The learner options of the learner node's parameters (a :data:`LearnerParams`): every option's
    value as the task file, the names given with ``-p`` (``assigned``) as the command line
    (:func:`pi2_learner.options.resolve_options`: one the variant does not take is refused, ValueError
    'parameter …'); an ``eigenvalue_floor`` of 0 is the learner's default floor (None)."""
    from .options import resolve_options

    values = {name: getattr(params, name) for name in LEARNER_OPTIONS}
    try:
        options = resolve_options(
            params.variant, task_file=values, command_line={k: values[k] for k in assigned if k in LEARNER_OPTIONS}
        )
    except ValueError as exc:
        raise ValueError(str(exc).replace("option ", "parameter ", 1)) from None
    if options.get("eigenvalue_floor") == 0.0:
        options["eigenvalue_floor"] = None  # 0: the default, DEFAULT_FLOOR·λ_init
    return options

"""The parameters of the learner and coordinator nodes, as data (no rclpy): each node declares its
table with ``ros_io.declare_table``, and the launcher checks every node's parameters against the same
tables before it starts anything (the recorder's is ``pi2_recording.recorder_params``, the
executor's ``dmp_executor.executor_params``).
The ``task.*`` parameters are the task's (``dmp_executor.task_params``), checked by building the task.
"""

from __future__ import annotations

from pi2_msgs_py.params import RUN_ID_PATTERN, RUN_ID_TEXT, ParamSpec

from .learner import DEFAULT_FLOOR
from .variants import DEFAULT_VARIANT, LEARNER_OPTIONS, VARIANTS

__all__ = ["LEARNER_PARAMS", "COORDINATOR_PARAMS", "by_name"]

_BIG = 10**6


def by_name(*specs: ParamSpec) -> dict[str, ParamSpec]:
    return {s.name: s for s in specs}


def _opt(name: str) -> str:
    return LEARNER_OPTIONS[name].description


def _default(name: str):
    return LEARNER_OPTIONS[name].default


LEARNER_PARAMS = by_name(
    ParamSpec("variant", "string", DEFAULT_VARIANT, "learner: " + ", ".join(VARIANTS), choices=tuple(VARIANTS)),
    ParamSpec("updates", "integer", 1000, "number of updates U", 1, 10**8),
    ParamSpec("n_rollouts", "integer", _default("n_rollouts"), _opt("n_rollouts"), 2, _BIG),
    ParamSpec("lambda_init", "double", _default("lambda_init"), _opt("lambda_init"), 0.0, 1e300, low_open=True),
    ParamSpec("h", "double", _default("h"), _opt("h"), 0.0, 1e9, low_open=True),
    ParamSpec("decay", "double", _default("decay"), _opt("decay"), 0.0, 1.0, low_open=True),
    ParamSpec(
        "eigenvalue_floor",
        "double",
        0.0,
        f"pi2-cma, pibb-cma: absolute lower bound of Σ's eigenvalues (0: {DEFAULT_FLOOR:g}·λ_init)",
        0.0,
        1e300,
    ),
    ParamSpec(
        "eigenvalue_floor_relative",
        "double",
        _default("eigenvalue_floor_relative"),
        _opt("eigenvalue_floor_relative"),
        0.0,
        0.999,
    ),
    ParamSpec(
        "covariance_learning_rate",
        "double",
        _default("covariance_learning_rate"),
        _opt("covariance_learning_rate"),
        0.0,
        1.0,
        low_open=True,
    ),
    ParamSpec("reuse", "integer", _default("reuse"), _opt("reuse"), 0, _BIG),
    ParamSpec("seed", "integer", 1, _opt("seed"), 0, 2**63 - 1),
    ParamSpec("theta_init", "double_array", None, _opt("theta_init")),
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
        "watchers",
        "integer",
        0,
        "nodes that must see the whole run (a recorder, monitors): the run starts "
        "when they subscribe to every output topic too",
        0,
        _BIG,
    ),
    ParamSpec("progress_every", "integer", 50, "log progress every this many updates", 1, 10**8),
    ParamSpec("result_file", "string", "", "write the run's result as JSON here at the end (its directory must exist)"),
    ParamSpec(
        "checkpoint", "string", "", "save the run's state here (JSON) after every update (its directory must exist)"
    ),
    ParamSpec("resume", "bool", False, "continue from the checkpoint (same run id, same random stream)"),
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
    ParamSpec("run_id", "string", "", "serve only this run (default: the first run heard of)"),
)

"""The recorder node's parameters, as data (no rclpy): the node declares them with
its struct (``param_struct``: ``declare``); the launcher checks a run's recorder parameters against them before it
starts anything."""

from __future__ import annotations

from pi2_msgs_py.param_struct import param_struct
from pi2_msgs_py.params import ParamSpec

__all__ = ["RECORDER_PARAMS", "RecorderParams"]

RECORDER_PARAMS = {
    s.name: s
    for s in (
        ParamSpec(
            "path", "string", None, "the .mcap file to write (default: runs/run_<time>.mcap; directories are created)"
        ),
        ParamSpec(
            "record_trajectories", "bool", False, "also record every rollout's trajectory (rollout_trajectories)"
        ),
        ParamSpec(
            "record_intermediate",
            "bool",
            False,
            "also record rollout_costs and noiseless_trajectory (they "
            "repeat iteration_costs and learned_trajectory) and executor_ready, and the per-step "
            "iteration_costs of a black-box variant (else its totals)",
        ),
        ParamSpec("compression", "string", "zstd", "chunk compression", choices=("zstd", "none")),
        ParamSpec("chunk_size", "integer", 1 << 20, "bytes per chunk (a SIGKILL loses at most one)", 1 << 12, 1 << 30),
        ParamSpec(
            "run_id",
            "string",
            "",
            "the run to record: other runs' messages on this domain are counted, not recorded "
            "(default: the first run heard of on rollouts or run_status)",
        ),
        ParamSpec("overwrite", "bool", False, "replace the file at path if it exists (default: refuse to start)"),
        ParamSpec(
            "stop_when_done",
            "bool",
            True,
            "finalize the file and exit once the run is done or failed (its run_status); the launcher, "
            "which stops the recorder last, sets false",
        ),
        ParamSpec(
            "wait_for_executed",
            "bool",
            False,
            "robot executors take part: wait (up to 10 s) for a publisher of executed_trajectories too before "
            "the run may start (only robot executors publish it; run_pipeline.py --robot sets this)",
        ),
    )
}

#: the recorder's parameters as one typed value
RecorderParams = param_struct("RecorderParams", RECORDER_PARAMS, node="recorder (pi2_recording/recorder)")

"""pi2_msgs_py: the one place that knows topic names, QoS and how arrays become messages.

Only standard interfaces (std_msgs, trajectory_msgs, builtin_interfaces) are used, always sent as
pre-serialized little-endian CDR bytes built with numpy (``publisher.publish(bytes)``, subscriptions
with ``raw=True``). Modules: :mod:`.topics` (names, types, QoS names), :mod:`.qos` (rclpy profiles,
rosbag2 QoS metadata; the only module importing rclpy), :mod:`.cdr` (raw CDR codecs),
:mod:`.contract` (per-topic typed encode/decode with validation).

Importing this package does not import rclpy; ``LATCHED``, ``WORK``, ``qos_for`` and
``qos_to_dict`` are loaded from :mod:`.qos` on first access.
"""
from __future__ import annotations

from typing import Any

from .cdr import CdrError, JointTrajectoryData
from .contract import (STATES, CostChunk, ExecutorReady, IterationCosts, LearnedCost, MessageError,
                       Progress, RolloutRequest, Rollouts, Trajectory, decode_costs,
                       decode_executor_ready, decode_iteration_costs, decode_learned_cost,
                       decode_progress, decode_rollout_request, decode_rollouts, decode_status,
                       decode_trajectory, encode_costs, encode_executor_ready, encode_iteration_costs,
                       encode_learned_cost, encode_progress, encode_rollout_request, encode_rollouts,
                       encode_status, encode_trajectory, format_id, parse_id)
from .topics import (ALL_TOPICS, EXECUTOR_READY, ITERATION_COSTS, LEARNED_COST, LEARNED_TRAJECTORY,
                     PROGRESS, ROLLOUT_COSTS, ROLLOUT_REQUESTS, ROLLOUT_TRAJECTORIES, ROLLOUTS,
                     RUN_STATUS, TOPICS_BY_NAME, Topic)

_LAZY_QOS = ("LATCHED", "WORK", "PROFILES", "qos_for", "qos_to_dict")

__all__ = [
    "CdrError", "JointTrajectoryData", "MessageError", "STATES",
    "Rollouts", "CostChunk", "IterationCosts", "RolloutRequest", "Trajectory", "LearnedCost",
    "Progress", "format_id", "parse_id",
    "encode_rollouts", "decode_rollouts", "encode_costs", "decode_costs",
    "encode_iteration_costs", "decode_iteration_costs", "encode_rollout_request",
    "decode_rollout_request", "encode_executor_ready", "decode_executor_ready", "ExecutorReady",
    "EXECUTOR_READY", "encode_trajectory", "decode_trajectory", "encode_learned_cost",
    "decode_learned_cost", "encode_progress", "decode_progress", "encode_status", "decode_status",
    "Topic", "ALL_TOPICS", "TOPICS_BY_NAME", "ROLLOUTS", "ROLLOUT_COSTS", "ROLLOUT_TRAJECTORIES",
    "ROLLOUT_REQUESTS", "ITERATION_COSTS", "LEARNED_TRAJECTORY", "LEARNED_COST", "PROGRESS",
    "RUN_STATUS", *_LAZY_QOS,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY_QOS:
        from . import qos
        return getattr(qos, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

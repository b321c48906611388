"""The recording format: what the recorder writes and the analysis reads, in one place.

* Metadata record :data:`RUN_METADATA` (``pi2_run``), keys :data:`RUN_KEYS`: ``run_id``,
  ``config`` (the learner's configuration, from ``run_status``; JSON), ``started_at``,
  ``versions`` (JSON), ``recorded_topics`` (JSON list), and in the final record ``ended_at``,
  ``end`` (one of :data:`ENDS`: ``failed`` when the run's ``run_status`` said so, the learner's
  or the coordinator's), ``failure`` (why it failed, one line; only then) and ``other_runs`` (JSON
  ``{run id: messages}`` of other runs on the same ROS domain, counted, not recorded).  The
  recorder writes it when it starts, again when the run's configuration is known and a last time
  at the end: the last record counts.
* Metadata records ``parameters:<node>`` (:data:`PARAMETERS_PREFIX`): every node's parameters,
  JSON-encoded values.
* Topics: every topic of the contract with its own QoS (:func:`offered_qos`), except those of
  :func:`recorded_topics`'s options.  For the black-box variants (:func:`uses_step_costs` false:
  pibb, pibb-cma, cma-es) the K × N ``iteration_costs`` are recorded as their K row totals on
  :data:`ITERATION_TOTAL_COSTS` instead (the learner's update uses exactly ``costs.sum(axis=1)``,
  so the totals are all an analysis or an exact replay of such a run needs).
* The analysis reads the short names :data:`ANALYSED_TOPICS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pi2_msgs_py import contract as c
from pi2_msgs_py import topics as t

__all__ = [
    "RUN_METADATA",
    "RUN_KEYS",
    "PARAMETERS_PREFIX",
    "ENDS",
    "end_of",
    "INTERMEDIATE_TOPICS",
    "ROBOT_EXECUTOR_TOPICS",
    "recorded_topics",
    "offered_qos",
    "ITERATION_TOTAL_COSTS",
    "BLACK_BOX_VARIANTS",
    "uses_step_costs",
    "encode_total_costs",
    "ANALYSED_TOPICS",
    "PROJECT_TOPICS",
]

RUN_METADATA = "pi2_run"
RUN_KEYS = ("run_id", "config", "started_at", "versions", "recorded_topics", "ended_at", "end", "failure", "other_runs")
PARAMETERS_PREFIX = "parameters:"
ENDS = ("completed", "interrupted", "failed")

INTERMEDIATE_TOPICS = (t.ROLLOUT_COSTS, t.NOISELESS_TRAJECTORY, t.EXECUTOR_READY)
"""They repeat ``iteration_costs`` and ``learned_trajectory``, or only say who is free: recorded
with ``record_intermediate`` only."""

ROBOT_EXECUTOR_TOPICS = (t.EXECUTED_TRAJECTORIES, t.ROBOT_TIME)
"""Published by robot executors only: recorded whenever they are there, waited for (before the run
starts) only when the recorder is told that robots take part."""

ITERATION_TOTAL_COSTS = "iteration_total_costs"
"""Recorded (not published) instead of ``iteration_costs`` for the black-box variants: a
Float64MultiArray in ``iteration_costs``' layout with one column, the K totals
(:func:`encode_total_costs`; :func:`pi2_msgs_py.contract.decode_iteration_costs` reads it)."""

BLACK_BOX_VARIANTS = ("pibb", "pibb-cma", "cma-es", "lq-cma-es")
"""The variants whose update uses only each rollout's total cost; pi2 and pi2-cma use the per-step
costs (each step's cost-to-go).  The recorder's copy of ``pi2_learner.variants.VARIANTS[v].per_step_costs``
(this package cannot import the learners, which depend on it); test_recording_format.py holds the two
equal and both true to the learners' updates."""

ANALYSED_TOPICS = ("progress", "run_status", "learned_trajectory", "noiseless_trajectory")
PROJECT_TOPICS = frozenset({tp.name for tp in t.ALL_TOPICS} | {ITERATION_TOTAL_COSTS})


def end_of(state: str | None) -> str:
    """The ``end`` of a run whose last ``run_status`` state was ``state``."""
    return {"done": "completed", "failed": "failed"}.get(state or "", "interrupted")


def recorded_topics(*, trajectories: bool = False, intermediate: bool = False) -> list[t.Topic]:
    """The contract's topics the recorder subscribes to, in the contract's order."""
    skip = set() if intermediate else set(INTERMEDIATE_TOPICS)
    if not trajectories:
        skip.add(t.ROLLOUT_TRAJECTORIES)
    return [tp for tp in t.ALL_TOPICS if tp not in skip]


def offered_qos(topic: t.Topic) -> dict[str, Any]:
    """The QoS ``topic``'s publisher offers, as the dict the writer stores (imports rclpy)."""
    from pi2_msgs_py.qos import qos_for

    from .qos_yaml import qos_profile_to_dict

    return qos_profile_to_dict(qos_for(topic))


def uses_step_costs(variant: str | None) -> bool:
    """Whether a run of ``variant`` needs its per-step costs recorded (unknown: True, to be safe)."""
    return variant not in BLACK_BOX_VARIANTS


def encode_total_costs(data: bytes) -> bytes:
    """An ``iteration_costs`` message (CDR) -> its :data:`ITERATION_TOTAL_COSTS` record: the same id,
    the K totals ``costs.sum(axis=1)`` (as the learner sums them) as a K × 1 matrix.  Raises
    :class:`~pi2_msgs_py.contract.MessageError` on a malformed message."""
    msg = c.decode_iteration_costs(data)
    totals = msg.costs.sum(axis=1)
    return c.encode_iteration_costs(run=msg.run, iteration=msg.iteration, costs=np.ascontiguousarray(totals[:, None]))

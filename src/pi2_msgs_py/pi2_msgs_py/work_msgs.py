"""The messages that hand out an iteration's work: ``rollout_requests`` (coordinator -> one executor: the
rollouts it is to compute) and ``executor_ready`` (executor -> coordinator: free for work).  Layouts:
:mod:`.layouts`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import cdr
from .ids import INDEX_LIMIT, MessageError, check_index, check_run, format_id
from .layouts import (
    expect,
    read_multiarray,
    whole_iteration,
)

__all__ = [
    "RolloutRequest",
    "encode_rollout_request",
    "decode_rollout_request",
    "ExecutorReady",
    "encode_executor_ready",
    "decode_executor_ready",
]


@dataclass(frozen=True)
class RolloutRequest:
    """Rollout indices of one iteration that ``executor`` is to compute, in the order given, without
    duplicates (its share of the iteration, or a retry of rollouts another one did not deliver)."""

    run: str
    iteration: int
    executor: str
    rollouts: tuple[int, ...]


@dataclass(frozen=True)
class ExecutorReady:
    """``executor`` is free for work in one iteration and asks for ``batch`` rollouts (0: as many
    as the coordinator gives it)."""

    run: str
    iteration: int
    executor: str
    batch: int


def _check_indices(topic: str, values: np.ndarray) -> tuple[int, ...]:
    if values.size == 0:
        raise MessageError(f"{topic}: no rollouts")
    if not np.isfinite(values).all():
        raise MessageError(f"{topic}: non-finite rollout index")
    if np.any(values != np.floor(values)):
        bad = values[values != np.floor(values)][0]
        raise MessageError(f"{topic}: rollout index {bad} is not an integer")
    if np.any(values < 0) or np.any(values >= INDEX_LIMIT):
        bad = values[(values < 0) | (values >= INDEX_LIMIT)][0]
        raise MessageError(f"{topic}: rollout index {bad:.0f} is outside [0, 2**31)")
    out = tuple(int(v) for v in values)
    if len(set(out)) != len(out):
        raise MessageError(f"{topic}: duplicate rollout indices in {out}")
    return out


def _indices_in(topic: str, rollouts: object) -> tuple[int, ...]:
    if isinstance(rollouts, (str, bytes)):
        raise MessageError(f"{topic}: rollouts must be a sequence of integers")
    idx = tuple(check_index(r, f"{topic}: rollout index") for r in rollouts)  # type: ignore[union-attr]
    return _check_indices(topic, np.asarray(idx, dtype=np.float64))


def encode_rollout_request(*, run: str, iteration: int, executor: str, rollouts: Sequence[int]) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), n, n), (executor, 1, 1)], data the n indices."""
    t = "rollout_requests"
    ident = format_id(run, iteration, 0)
    who = check_run(executor, f"{t}: executor")
    idx = _indices_in(t, rollouts)
    return cdr.encode_float64_multiarray([(ident, len(idx), len(idx)), (who, 1, 1)], np.asarray(idx, dtype=np.float64))


def decode_rollout_request(buf: bytes, *, n_rollouts: int | None = None) -> RolloutRequest:
    """Inverse of :func:`encode_rollout_request`; optionally checks every index < n_rollouts."""
    t = "rollout_requests"
    ident, _, labels, data = read_multiarray(t, buf, (None, None))
    run, iteration = whole_iteration(t, ident)
    who = check_run(labels[1], f"{t}: layout.dim[1].label: executor")
    idx = _check_indices(t, data)
    if n_rollouts is not None and max(idx) >= n_rollouts:
        raise MessageError(f"{t}: rollout index {max(idx)} is not below {n_rollouts}")
    return RolloutRequest(run=run, iteration=iteration, executor=who, rollouts=idx)


def encode_executor_ready(*, run: str, iteration: int, executor: str, batch: int = 0) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), 1, 1), (executor, 1, 1)], data [batch]."""
    t = "executor_ready"
    ident = format_id(run, iteration, 0)
    who = check_run(executor, f"{t}: executor")
    b = check_index(batch, f"{t}: batch")
    return cdr.encode_float64_multiarray([(ident, 1, 1), (who, 1, 1)], np.array([float(b)]))


def decode_executor_ready(buf: bytes) -> ExecutorReady:
    """Inverse of :func:`encode_executor_ready`."""
    t = "executor_ready"
    ident, sizes, labels, data = read_multiarray(t, buf, (None, None))
    run, iteration = whole_iteration(t, ident)
    expect(t, "dim[0] size", sizes[0], 1)
    who = check_run(labels[1], f"{t}: layout.dim[1].label: executor")
    if data[0] != np.floor(data[0]) or not 0 <= data[0] < INDEX_LIMIT:
        raise MessageError(f"{t}: batch {data[0]} is not an integer in [0, 2**31)")
    return ExecutorReady(run=run, iteration=iteration, executor=who, batch=int(data[0]))

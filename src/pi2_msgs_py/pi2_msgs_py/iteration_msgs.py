"""The messages of an iteration's data: ``rollouts`` (learner -> executors, coordinator, recorder: the K
parameter samples), ``rollout_costs`` (executor -> coordinator: a chunk of rollouts' per-step costs) and
``iteration_costs`` (coordinator -> learner: the closed iteration's K x N costs).  Layouts: :mod:`.layouts`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cdr
from .ids import INDEX_LIMIT, MessageError, format_id
from .layouts import (
    expect,
    float_array,
    read_multiarray,
    whole_iteration,
)

__all__ = [
    "IterationSamples",
    "encode_rollouts",
    "decode_rollouts",
    "CostChunk",
    "encode_costs",
    "decode_costs",
    "IterationCosts",
    "encode_iteration_costs",
    "decode_iteration_costs",
]


@dataclass(frozen=True, eq=False)
class IterationSamples:
    """All parameter samples of one iteration: ``samples`` (K, P), or (K, N, P) when per-step."""

    run: str
    iteration: int
    samples: np.ndarray

    @property
    def n_rollouts(self) -> int:
        return int(self.samples.shape[0])

    @property
    def n_params(self) -> int:
        return int(self.samples.shape[-1])

    @property
    def per_step(self) -> bool:
        return self.samples.ndim == 3


def encode_rollouts(*, run: str, iteration: int, samples: np.ndarray) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), K, K*S*P), ("step", S, S*P), ("theta", P, P)].

    ``samples`` (K, P) gives S = 1; (K, N, P) gives S = N (a (K, 1, P) input decodes as (K, P)).
    """
    ident = format_id(run, iteration, 0)
    arr = float_array(samples, "rollouts: samples", (2, 3))
    k, p = arr.shape[0], arr.shape[-1]
    s = arr.shape[1] if arr.ndim == 3 else 1
    return cdr.encode_float64_multiarray([(ident, k, k * s * p), ("step", s, s * p), ("theta", p, p)], arr)


def decode_rollouts(buf: bytes, *, n_params: int | None = None, n_steps: int | None = None) -> IterationSamples:
    """Inverse of :func:`encode_rollouts`; optionally checks P == n_params and S in {1, n_steps}."""
    t = "rollouts"
    ident, (k, s, p), _, data = read_multiarray(t, buf, (None, "step", "theta"))
    run, iteration = whole_iteration(t, ident)
    expect(t, "number of parameters (theta size)", p, n_params)
    if n_steps is not None and s not in (1, n_steps):
        raise MessageError(f"{t}: step size is {s}, expected 1 or {n_steps}")
    samples = data.reshape((k, p) if s == 1 else (k, s, p))
    return IterationSamples(run=run, iteration=iteration, samples=samples)


@dataclass(frozen=True, eq=False)
class CostChunk:
    """Per-step costs (n, N) of rollouts ``first`` .. ``first + n - 1`` of one iteration."""

    run: str
    iteration: int
    first: int
    costs: np.ndarray

    @property
    def rollouts(self) -> range:
        return range(self.first, self.first + int(self.costs.shape[0]))


def _encode_cost_matrix(topic: str, run: str, iteration: int, first: int, costs: object) -> bytes:
    ident = format_id(run, iteration, first)
    arr = float_array(costs, f"{topic}: costs", (2,))
    n, steps = arr.shape
    if first + n > INDEX_LIMIT:
        raise MessageError(f"{topic}: rollouts {first}..{first + n - 1} exceed 2**31")
    return cdr.encode_float64_multiarray([(ident, n, n * steps), ("step", steps, steps)], arr)


def encode_costs(*, run: str, iteration: int, first: int, costs: np.ndarray) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, first), n, n*N), ("step", N, N)], costs (n, N)."""
    return _encode_cost_matrix("rollout_costs", run, iteration, first, costs)


def decode_costs(buf: bytes, *, n_steps: int | None = None) -> CostChunk:
    """Inverse of :func:`encode_costs`; optionally checks N == n_steps."""
    t = "rollout_costs"
    (run, iteration, first), (n, steps), _, data = read_multiarray(t, buf, (None, "step"))
    expect(t, "number of steps", steps, n_steps)
    if first + n > INDEX_LIMIT:
        raise MessageError(f"{t}: rollouts {first}..{first + n - 1} exceed 2**31")
    return CostChunk(run=run, iteration=iteration, first=first, costs=data.reshape(n, steps))


@dataclass(frozen=True, eq=False)
class IterationCosts:
    """The closed iteration's per-step cost matrix ``costs`` (K, N)."""

    run: str
    iteration: int
    costs: np.ndarray


def encode_iteration_costs(*, run: str, iteration: int, costs: np.ndarray) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), K, K*N), ("step", N, N)], costs (K, N)."""
    return _encode_cost_matrix("iteration_costs", run, iteration, 0, costs)


def decode_iteration_costs(buf: bytes, *, n_rollouts: int | None = None, n_steps: int | None = None) -> IterationCosts:
    """Inverse of :func:`encode_iteration_costs`; optionally checks K and N."""
    t = "iteration_costs"
    ident, (k, steps), _, data = read_multiarray(t, buf, (None, "step"))
    run, iteration = whole_iteration(t, ident)
    expect(t, "number of rollouts", k, n_rollouts)
    expect(t, "number of steps", steps, n_steps)
    return IterationCosts(run=run, iteration=iteration, costs=data.reshape(k, steps))

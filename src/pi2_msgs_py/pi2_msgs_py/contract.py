"""Typed conversions between numpy data and the pre-serialized CDR bytes of every topic.

Every message carries an id ``"<run>/<iteration>/<rollout>"`` (see :func:`format_id`): ``run`` is
1-64 characters of ``[A-Za-z0-9_-]``, ``iteration`` and ``rollout`` are decimal integers in
``[0, 2**31)`` without sign or leading zeros. In std_msgs/Float64MultiArray messages the id is
``layout.dim[0].label`` and dim[0] is the rollout dimension; in trajectory_msgs/JointTrajectory it
is ``header.frame_id``. Messages about a whole iteration use rollout 0 in their id. An executor
names itself by an id of the same form as a run (1-64 characters of ``[A-Za-z0-9_-]``): the label
of ``dim[1]`` of the messages between it and the coordinator.

All Float64MultiArray messages use ``layout.data_offset = 0``, C order, and the standard strides
(``dim[i].stride`` = product of ``dim[j].size`` for j >= i), so ``data`` has ``dim[0].stride`` values.

Layouts (K rollouts, N time steps, P parameters, J joints):

==================  ======================================================  ====================
message             layout.dim                                              data
==================  ======================================================  ====================
rollouts            (id(r=0), K, K*S*P), ("step", S, S*P), ("theta", P, P)  samples, S = 1 or N
rollout_costs       (id(r=first), n, n*N), ("step", N, N)                   costs of rollouts
                                                                            first .. first+n-1
iteration_costs     (id(r=0), K, K*N), ("step", N, N)                       K x N costs
rollout_requests    (id(r=0), n, n), (executor, 1, 1)                       the rollout indices
                                                                            this executor is to
                                                                            compute
executor_ready      (id(r=0), 1, 1), (executor, 1, 1)                       [batch]: rollouts
                                                                            wanted, 0 = the
                                                                            coordinator's choice
learned_cost        (id(r=0), 1, 1), ("value", 1, 1)                        [total cost]
progress            (id(r=0), 1, 3), ("value", 3, 3)                        [noiseless cost,
                                                                            exploration,
                                                                            best rollout cost]
robot_time          (id(r=rollout), 1, 3), (executor, 3, 3)                 [reset s, movement s,
                                                                            measured 1 | faulted 0]:
                                                                            one execution on a
                                                                            robot, its robot clock
==================  ======================================================  ====================

Trajectories (rollout_trajectories, learned_trajectory): header.stamp = ``stamp_ns``,
header.frame_id = id, joint_names (J unique non-empty names), one point per time step with
positions (J), velocities (J or empty), accelerations (J or empty), effort empty,
time_from_start = times rounded to ns (strictly increasing, >= 0).

run_status: std_msgs/String holding a JSON object with at least ``"run"`` (a valid run name) and
``"state"`` (one of :data:`STATES`); other keys are free-form JSON (no NaN/Infinity).

Every ``encode_*`` validates its input and every ``decode_*`` validates the bytes; both raise
:class:`MessageError` (a ``ValueError``) saying what is wrong, including malformed CDR. Decoded
arrays are fresh writable float64 copies. No rclpy import: usable offline.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from . import cdr

__all__ = [
    "MessageError",
    "encode_robot_description",
    "decode_robot_description",
    "STATES",
    "format_id",
    "parse_id",
    "IterationSamples",
    "CostChunk",
    "IterationCosts",
    "RolloutRequest",
    "ExecutorReady",
    "Trajectory",
    "LearnedCost",
    "Progress",
    "encode_rollouts",
    "decode_rollouts",
    "encode_costs",
    "decode_costs",
    "encode_iteration_costs",
    "decode_iteration_costs",
    "encode_rollout_request",
    "decode_rollout_request",
    "encode_executor_ready",
    "decode_executor_ready",
    "encode_trajectory",
    "decode_trajectory",
    "encode_learned_cost",
    "decode_learned_cost",
    "encode_progress",
    "decode_progress",
    "ReusedRollouts",
    "encode_reused_rollouts",
    "RobotTime",
    "encode_robot_time",
    "decode_robot_time",
    "decode_reused_rollouts",
    "encode_status",
    "decode_status",
    "JointState",
    "encode_joint_state",
    "decode_joint_state",
    "JointStateReader",
    "encode_clock",
    "decode_clock",
    "run_of",
]

STATES = frozenset({"waiting", "running", "done", "failed", "interrupted"})
"""Allowed values of the ``"state"`` key of run_status."""

_INDEX_LIMIT = 2**31
_RUN_RE = re.compile(r"[A-Za-z0-9_-]{1,64}\Z")
_ID_RE = re.compile(r"([A-Za-z0-9_-]{1,64})/(0|[1-9][0-9]{0,9})/(0|[1-9][0-9]{0,9})\Z")


class MessageError(ValueError):
    """A message (or the data to encode into one) that does not follow the contract."""


# --------------------------------------------------------------------------------------------------
# ids


def _index(value: object, what: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise MessageError(f"{what} must be an integer, got bool")
    try:
        i = int(value.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise MessageError(f"{what} must be an integer, got {type(value).__name__}") from None
    if not 0 <= i < _INDEX_LIMIT:
        raise MessageError(f"{what} = {i} is outside [0, 2**31)")
    return i


def _check_run(run: object, what: str = "run") -> str:
    if not isinstance(run, str) or not _RUN_RE.match(run):
        raise MessageError(f"{what} {run!r} is not 1-64 characters of [A-Za-z0-9_-]")
    return run


def format_id(run: str, iteration: int, rollout: int) -> str:
    """``"<run>/<iteration>/<rollout>"`` after validating each part."""
    return f"{_check_run(run)}/{_index(iteration, 'iteration')}/{_index(rollout, 'rollout')}"


def parse_id(text: str) -> tuple[str, int, int]:
    """Inverse of :func:`format_id`: ``(run, iteration, rollout)``; MessageError if malformed."""
    m = _ID_RE.match(text) if isinstance(text, str) else None
    if m is None:
        raise MessageError(
            f"id {text!r} is not '<run>/<iteration>/<rollout>' "
            "(run 1-64 chars of [A-Za-z0-9_-], canonical non-negative integers)"
        )
    iteration, rollout = int(m.group(2)), int(m.group(3))
    if iteration >= _INDEX_LIMIT or rollout >= _INDEX_LIMIT:
        raise MessageError(f"id {text!r}: iteration and rollout must be below 2**31")
    return m.group(1), iteration, rollout


# --------------------------------------------------------------------------------------------------
# helpers

_T = TypeVar("_T")


def _decoding(topic: str, fn: Callable[..., _T], buf: object) -> _T:
    try:
        return fn(buf)
    except cdr.CdrError as exc:
        raise MessageError(f"{topic}: malformed CDR: {exc}") from None


def _array(value: object, what: str, ndims: Sequence[int]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{what}: not convertible to a float64 array ({exc})") from None
    if arr.ndim not in ndims:
        shapes = " or ".join(f"{d}-D" for d in ndims)
        raise MessageError(f"{what}: expected a {shapes} array, got shape {arr.shape}")
    if 0 in arr.shape:
        raise MessageError(f"{what}: empty array of shape {arr.shape}")
    _finite(arr, what)
    return arr


def _finite(arr: np.ndarray, what: str) -> None:
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise MessageError(f"{what}: non-finite value {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")


def _multiarray(topic: str, buf: object, labels: Sequence[str | None]):
    """Decode and check labels (None after dim[0]: any), strides, data length, finiteness.
    Returns (id parts, sizes, labels, data)."""
    dims, data_offset, data = _decoding(topic, cdr.decode_float64_multiarray, buf)
    if len(dims) != len(labels):
        raise MessageError(f"{topic}: expected {len(labels)} layout dims, got {len(dims)}")
    if data_offset != 0:
        raise MessageError(f"{topic}: layout.data_offset is {data_offset}, expected 0")
    try:
        ident = parse_id(dims[0][0])
    except MessageError as exc:
        raise MessageError(f"{topic}: layout.dim[0].label: {exc}") from None
    for i, ((label, size, _), want) in enumerate(zip(dims, labels)):
        if i and want is not None and label != want:
            raise MessageError(f"{topic}: layout.dim[{i}].label is {label!r}, expected {want!r}")
        if size == 0:
            raise MessageError(f"{topic}: layout.dim[{i}] ({label!r}) has size 0")
    stride = 1
    for i in range(len(dims) - 1, -1, -1):
        stride *= dims[i][1]
        if dims[i][2] != stride:
            raise MessageError(
                f"{topic}: layout.dim[{i}].stride is {dims[i][2]}, expected {stride} "
                "(product of the sizes of this and the following dims)"
            )
    if data.size != stride:
        raise MessageError(f"{topic}: {data.size} data values, layout says {stride}")
    _finite(data, f"{topic}: data")
    return ident, [d[1] for d in dims], [d[0] for d in dims], data


def _whole_iteration(topic: str, ident: tuple[str, int, int]) -> tuple[str, int]:
    if ident[2] != 0:
        raise MessageError(f"{topic}: id rollout is {ident[2]}, expected 0 (whole-iteration message)")
    return ident[0], ident[1]


def _expect(topic: str, what: str, got: int, want: int | None) -> None:
    if want is not None and got != want:
        raise MessageError(f"{topic}: {what} is {got}, expected {want}")


# --------------------------------------------------------------------------------------------------
# rollouts: learner -> executors, coordinator, recorder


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
    arr = _array(samples, "rollouts: samples", (2, 3))
    k, p = arr.shape[0], arr.shape[-1]
    s = arr.shape[1] if arr.ndim == 3 else 1
    return cdr.encode_float64_multiarray([(ident, k, k * s * p), ("step", s, s * p), ("theta", p, p)], arr)


def decode_rollouts(buf: bytes, *, n_params: int | None = None, n_steps: int | None = None) -> IterationSamples:
    """Inverse of :func:`encode_rollouts`; optionally checks P == n_params and S in {1, n_steps}."""
    t = "rollouts"
    ident, (k, s, p), _, data = _multiarray(t, buf, (None, "step", "theta"))
    run, iteration = _whole_iteration(t, ident)
    _expect(t, "number of parameters (theta size)", p, n_params)
    if n_steps is not None and s not in (1, n_steps):
        raise MessageError(f"{t}: step size is {s}, expected 1 or {n_steps}")
    samples = data.reshape((k, p) if s == 1 else (k, s, p))
    return IterationSamples(run=run, iteration=iteration, samples=samples)


# --------------------------------------------------------------------------------------------------
# rollout_costs: executor -> coordinator; iteration_costs: coordinator -> learner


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
    arr = _array(costs, f"{topic}: costs", (2,))
    n, steps = arr.shape
    if first + n > _INDEX_LIMIT:
        raise MessageError(f"{topic}: rollouts {first}..{first + n - 1} exceed 2**31")
    return cdr.encode_float64_multiarray([(ident, n, n * steps), ("step", steps, steps)], arr)


def encode_costs(*, run: str, iteration: int, first: int, costs: np.ndarray) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, first), n, n*N), ("step", N, N)], costs (n, N)."""
    return _encode_cost_matrix("rollout_costs", run, iteration, first, costs)


def decode_costs(buf: bytes, *, n_steps: int | None = None) -> CostChunk:
    """Inverse of :func:`encode_costs`; optionally checks N == n_steps."""
    t = "rollout_costs"
    (run, iteration, first), (n, steps), _, data = _multiarray(t, buf, (None, "step"))
    _expect(t, "number of steps", steps, n_steps)
    if first + n > _INDEX_LIMIT:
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
    ident, (k, steps), _, data = _multiarray(t, buf, (None, "step"))
    run, iteration = _whole_iteration(t, ident)
    _expect(t, "number of rollouts", k, n_rollouts)
    _expect(t, "number of steps", steps, n_steps)
    return IterationCosts(run=run, iteration=iteration, costs=data.reshape(k, steps))


# --------------------------------------------------------------------------------------------------
# rollout_requests: coordinator -> one executor; executor_ready: executor -> coordinator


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
    if np.any(values < 0) or np.any(values >= _INDEX_LIMIT):
        bad = values[(values < 0) | (values >= _INDEX_LIMIT)][0]
        raise MessageError(f"{topic}: rollout index {bad:.0f} is outside [0, 2**31)")
    out = tuple(int(v) for v in values)
    if len(set(out)) != len(out):
        raise MessageError(f"{topic}: duplicate rollout indices in {out}")
    return out


def _indices_in(topic: str, rollouts: object) -> tuple[int, ...]:
    if isinstance(rollouts, (str, bytes)):
        raise MessageError(f"{topic}: rollouts must be a sequence of integers")
    idx = tuple(_index(r, f"{topic}: rollout index") for r in rollouts)  # type: ignore[union-attr]
    return _check_indices(topic, np.asarray(idx, dtype=np.float64))


def encode_rollout_request(*, run: str, iteration: int, executor: str, rollouts: Sequence[int]) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), n, n), (executor, 1, 1)], data the n indices."""
    t = "rollout_requests"
    ident = format_id(run, iteration, 0)
    who = _check_run(executor, f"{t}: executor")
    idx = _indices_in(t, rollouts)
    return cdr.encode_float64_multiarray([(ident, len(idx), len(idx)), (who, 1, 1)], np.asarray(idx, dtype=np.float64))


def decode_rollout_request(buf: bytes, *, n_rollouts: int | None = None) -> RolloutRequest:
    """Inverse of :func:`encode_rollout_request`; optionally checks every index < n_rollouts."""
    t = "rollout_requests"
    ident, _, labels, data = _multiarray(t, buf, (None, None))
    run, iteration = _whole_iteration(t, ident)
    who = _check_run(labels[1], f"{t}: layout.dim[1].label: executor")
    idx = _check_indices(t, data)
    if n_rollouts is not None and max(idx) >= n_rollouts:
        raise MessageError(f"{t}: rollout index {max(idx)} is not below {n_rollouts}")
    return RolloutRequest(run=run, iteration=iteration, executor=who, rollouts=idx)


def encode_executor_ready(*, run: str, iteration: int, executor: str, batch: int = 0) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), 1, 1), (executor, 1, 1)], data [batch]."""
    t = "executor_ready"
    ident = format_id(run, iteration, 0)
    who = _check_run(executor, f"{t}: executor")
    b = _index(batch, f"{t}: batch")
    return cdr.encode_float64_multiarray([(ident, 1, 1), (who, 1, 1)], np.array([float(b)]))


def decode_executor_ready(buf: bytes) -> ExecutorReady:
    """Inverse of :func:`encode_executor_ready`."""
    t = "executor_ready"
    ident, sizes, labels, data = _multiarray(t, buf, (None, None))
    run, iteration = _whole_iteration(t, ident)
    _expect(t, "dim[0] size", sizes[0], 1)
    who = _check_run(labels[1], f"{t}: layout.dim[1].label: executor")
    if data[0] != np.floor(data[0]) or not 0 <= data[0] < _INDEX_LIMIT:
        raise MessageError(f"{t}: batch {data[0]} is not an integer in [0, 2**31)")
    return ExecutorReady(run=run, iteration=iteration, executor=who, batch=int(data[0]))


# --------------------------------------------------------------------------------------------------
# rollout_trajectories (executor -> coordinator), learned_trajectory (coordinator -> anyone)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One rollout's trajectory: times (N,), positions (N, J), velocities/accelerations (N, J) or
    (N, 0) when absent."""

    run: str
    iteration: int
    rollout: int
    stamp_ns: int
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def _check_names(t: str, joint_names: object) -> tuple[str, ...]:
    if isinstance(joint_names, (str, bytes)):
        raise MessageError(f"{t}: joint_names must be a sequence of str, not a single string")
    try:
        names = tuple(joint_names)  # type: ignore[arg-type]
    except TypeError:
        raise MessageError(f"{t}: joint_names must be a sequence of str") from None
    if not names:
        raise MessageError(f"{t}: no joint names")
    for n in names:
        if not isinstance(n, str) or not n or "\x00" in n:
            raise MessageError(f"{t}: joint name {n!r} is not a non-empty str")
    if len(set(names)) != len(names):
        raise MessageError(f"{t}: duplicate joint names in {names}")
    return names


def _check_trajectory_arrays(t: str, j: int, times: np.ndarray, arrays: dict) -> None:
    n = times.shape[0]
    if n == 0:
        raise MessageError(f"{t}: no points")
    _finite(times, f"{t}: times")
    if times[0] < 0:
        raise MessageError(f"{t}: times[0] = {times[0]} is negative")
    if n > 1 and not (times[1:] > times[:-1]).all():
        bad = int(np.argmax(~(times[1:] > times[:-1]))) + 1
        raise MessageError(f"{t}: times are not strictly increasing at index {bad}")
    for name, a in arrays.items():
        allowed = [(n, j)] if name == "positions" else [(n, j), (n, 0)]
        if a.shape not in allowed:
            raise MessageError(
                f"{t}: {name} has shape {a.shape}, expected "
                + " or ".join(str(s) for s in allowed)
                + f" ({j} joint names)"
            )
        _finite(a, f"{t}: {name}")


def encode_trajectory(
    *,
    run: str,
    iteration: int,
    rollout: int,
    stamp_ns: int,
    joint_names: Sequence[str],
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
) -> bytes:
    """JointTrajectory with frame_id = id(run, iteration, rollout), stamp = stamp_ns (>= 0).

    times (N,) seconds, strictly increasing from >= 0 (also after rounding to ns); positions (N, J)
    with J = len(joint_names); velocities/accelerations (N, J) or None (empty sequences).
    """
    t = "trajectory"
    ident = format_id(run, iteration, rollout)
    stamp = _stamp(t, stamp_ns)
    names = _check_names(t, joint_names)
    times_a = _array_any(times, f"{t}: times", 1)
    arrays = {"positions": _array_any(positions, f"{t}: positions", 2)}
    for name, a in (("velocities", velocities), ("accelerations", accelerations)):
        arrays[name] = np.empty((times_a.shape[0], 0)) if a is None else _array_any(a, f"{t}: {name}", 2)
    _check_trajectory_arrays(t, len(names), times_a, arrays)
    if times_a[-1] >= 2**31:
        raise MessageError(f"{t}: times[-1] = {times_a[-1]} s does not fit a Duration")
    ns = np.rint(times_a * 1e9)
    if times_a.shape[0] > 1 and not (ns[1:] > ns[:-1]).all():
        raise MessageError(f"{t}: times are closer than 1 ns (not strictly increasing once rounded)")
    return cdr.encode_joint_trajectory(
        stamp_ns=stamp,
        frame_id=ident,
        joint_names=names,
        times=times_a,
        positions=arrays["positions"],
        velocities=arrays["velocities"] if arrays["velocities"].shape[1] else None,
        accelerations=arrays["accelerations"] if arrays["accelerations"].shape[1] else None,
    )


def _stamp(t: str, stamp_ns: object) -> int:
    if isinstance(stamp_ns, (bool, np.bool_)):
        raise MessageError(f"{t}: stamp_ns must be an integer, got bool")
    try:
        s = int(stamp_ns.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise MessageError(f"{t}: stamp_ns must be an integer, got {type(stamp_ns).__name__}") from None
    if not 0 <= s < 2**31 * 1_000_000_000:
        raise MessageError(f"{t}: stamp_ns = {s} is outside [0, 2**31 s)")
    return s


def _array_any(value: object, what: str, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{what}: not convertible to a float64 array ({exc})") from None
    if arr.ndim != ndim:
        raise MessageError(f"{what}: expected a {ndim}-D array, got shape {arr.shape}")
    return arr


def decode_trajectory(buf: bytes, *, n_joints: int | None = None) -> Trajectory:
    """Inverse of :func:`encode_trajectory`; optionally checks J == n_joints."""
    t = "trajectory"
    d = _decoding(t, cdr.decode_joint_trajectory, buf)
    try:
        run, iteration, rollout = parse_id(d.frame_id)
    except MessageError as exc:
        raise MessageError(f"{t}: header.frame_id: {exc}") from None
    if d.stamp_ns < 0:
        raise MessageError(f"{t}: header.stamp is negative ({d.stamp_ns} ns)")
    names = _check_names(t, d.joint_names)
    _expect(t, "number of joints", len(names), n_joints)
    arrays = {"positions": d.positions, "velocities": d.velocities, "accelerations": d.accelerations}
    _check_trajectory_arrays(t, len(names), d.times, arrays)
    return Trajectory(
        run=run,
        iteration=iteration,
        rollout=rollout,
        stamp_ns=d.stamp_ns,
        joint_names=names,
        times=d.times,
        positions=d.positions,
        velocities=d.velocities,
        accelerations=d.accelerations,
    )


# --------------------------------------------------------------------------------------------------
# learned_cost, progress


@dataclass(frozen=True)
class LearnedCost:
    """Total cost of the learned (noiseless) trajectory after ``iteration``."""

    run: str
    iteration: int
    cost: float


def _scalar(value: object, what: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MessageError(f"{what} must be a real number, got {type(value).__name__}") from None
    if not math.isfinite(x):
        raise MessageError(f"{what} = {x} is not finite")
    return x


def encode_learned_cost(*, run: str, iteration: int, cost: float) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), 1, 1), ("value", 1, 1)], data [cost]."""
    ident = format_id(run, iteration, 0)
    c = _scalar(cost, "learned_cost: cost")
    return cdr.encode_float64_multiarray([(ident, 1, 1), ("value", 1, 1)], np.array([c]))


def decode_learned_cost(buf: bytes) -> LearnedCost:
    """Inverse of :func:`encode_learned_cost`."""
    t = "learned_cost"
    ident, sizes, _, data = _multiarray(t, buf, (None, "value"))
    run, iteration = _whole_iteration(t, ident)
    if sizes != [1, 1]:
        raise MessageError(f"{t}: layout sizes are {sizes}, expected [1, 1]")
    return LearnedCost(run=run, iteration=iteration, cost=float(data[0]))


@dataclass(frozen=True)
class Progress:
    """Per update: noiseless rollout cost, exploration magnitude (>= 0), best rollout cost."""

    run: str
    iteration: int
    cost: float
    exploration: float
    best_cost: float


def encode_progress(*, run: str, iteration: int, cost: float, exploration: float, best_cost: float) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), 1, 3), ("value", 3, 3)],
    data [cost, exploration, best_cost]."""
    t = "progress"
    ident = format_id(run, iteration, 0)
    values = [
        _scalar(cost, f"{t}: cost"),
        _scalar(exploration, f"{t}: exploration"),
        _scalar(best_cost, f"{t}: best_cost"),
    ]
    if values[1] < 0:
        raise MessageError(f"{t}: exploration = {values[1]} is negative")
    return cdr.encode_float64_multiarray([(ident, 1, 3), ("value", 3, 3)], np.array(values))


def decode_progress(buf: bytes) -> Progress:
    """Inverse of :func:`encode_progress`."""
    t = "progress"
    ident, sizes, _, data = _multiarray(t, buf, (None, "value"))
    run, iteration = _whole_iteration(t, ident)
    if sizes != [1, 3]:
        raise MessageError(f"{t}: layout sizes are {sizes}, expected [1, 3]")
    if data[1] < 0:
        raise MessageError(f"{t}: exploration = {data[1]} is negative")
    return Progress(
        run=run, iteration=iteration, cost=float(data[0]), exploration=float(data[1]), best_cost=float(data[2])
    )


# --------------------------------------------------------------------------------------------------
# reused_rollouts: learner -> recorder, anyone


@dataclass(frozen=True, eq=False)
class ReusedRollouts:
    """The rollouts of earlier iterations that iteration ``iteration``'s update reused beside its K
    new ones (never re-executed): ``origins`` (R', 2) their (iteration, rollout) ids, ``costs`` (R',)
    their total costs."""

    run: str
    iteration: int
    origins: np.ndarray
    costs: np.ndarray


def encode_reused_rollouts(*, run: str, iteration: int, origins, costs) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), R', 3·R'), ("iteration_rollout_cost", 3, 3)],
    one row [origin iteration, origin rollout, total cost] per reused rollout (R' ≥ 1)."""
    t = "reused_rollouts"
    ident = format_id(run, iteration, 0)
    o = np.asarray(origins)
    if o.ndim != 2 or o.shape[1] != 2 or o.shape[0] == 0:
        raise MessageError(f"{t}: origins must have shape (R', 2) with R' >= 1, got {o.shape}")
    for a, b in o.tolist():
        _index(a, f"{t}: origin iteration")
        _index(b, f"{t}: origin rollout")
        if a >= iteration:
            raise MessageError(f"{t}: origin iteration {a} is not earlier than iteration {iteration}")
    cost = _array(costs, f"{t}: costs", (1,))
    if cost.size != o.shape[0]:
        raise MessageError(f"{t}: {cost.size} costs for {o.shape[0]} origins")
    rows = np.column_stack([o.astype(np.float64), cost])
    return cdr.encode_float64_multiarray([(ident, len(rows), rows.size), ("iteration_rollout_cost", 3, 3)], rows)


def decode_reused_rollouts(buf: bytes) -> ReusedRollouts:
    """Inverse of :func:`encode_reused_rollouts`."""
    t = "reused_rollouts"
    ident, (n, _), _, data = _multiarray(t, buf, (None, "iteration_rollout_cost"))
    run, iteration = _whole_iteration(t, ident)
    rows = data.reshape(n, 3)
    origins = rows[:, :2]
    if not np.all((origins >= 0) & (origins < _INDEX_LIMIT) & (origins == np.floor(origins))):
        raise MessageError(f"{t}: origins must be whole numbers in [0, 2**31)")
    if np.any(origins[:, 0] >= iteration):
        raise MessageError(f"{t}: an origin iteration is not earlier than iteration {iteration}")
    return ReusedRollouts(run=run, iteration=iteration, origins=origins.astype(np.int64), costs=rows[:, 2].copy())


# --------------------------------------------------------------------------------------------------
# robot_time: robot executor -> learner, recorder, anyone


@dataclass(frozen=True)
class RobotTime:
    """One execution of rollout ``rollout`` of ``iteration`` on the robot of ``executor``, timed on the
    robot's clock (its joint_states stamps): ``reset`` s bringing it to the start and at rest (the reset
    service or trajectory, the wait at rest, ``start_delay``), ``movement`` s from the movement's start
    to the joint state that completed it (or to the last one before a fault); ``measured``: its motion
    was measured (False: a fault ended it; the rollout may be executed again, another row)."""

    run: str
    iteration: int
    rollout: int
    executor: str
    reset: float
    movement: float
    measured: bool

    @property
    def seconds(self) -> float:
        return self.reset + self.movement


def encode_robot_time(
    *, run: str, iteration: int, rollout: int, executor: str, reset: float, movement: float, measured: bool
) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, rollout), 1, 3), (executor, 3, 3)], data
    [reset s, movement s, 1 measured | 0 faulted]."""
    t = "robot_time"
    ident = format_id(run, iteration, rollout)
    who = _check_run(executor, f"{t}: executor")
    values = _array([reset, movement], f"{t}: reset, movement", (1,))
    if np.any(values < 0):
        raise MessageError(f"{t}: reset and movement must be >= 0 s, got {values.tolist()}")
    data = np.array([values[0], values[1], 1.0 if measured else 0.0])
    return cdr.encode_float64_multiarray([(ident, 1, 3), (who, 3, 3)], data)


def decode_robot_time(buf: bytes) -> RobotTime:
    """Inverse of :func:`encode_robot_time`."""
    t = "robot_time"
    ident, sizes, labels, data = _multiarray(t, buf, (None, None))
    _expect(t, "dim[0] size", sizes[0], 1)
    _expect(t, "dim[1] size", sizes[1], 3)
    who = _check_run(labels[1], f"{t}: layout.dim[1].label: executor")
    if data[0] < 0 or data[1] < 0:
        raise MessageError(f"{t}: reset and movement must be >= 0 s, got {data[:2].tolist()}")
    if data[2] not in (0.0, 1.0):
        raise MessageError(f"{t}: measured must be 1 or 0, got {data[2]}")
    run, iteration, rollout = ident
    return RobotTime(
        run=run,
        iteration=iteration,
        rollout=rollout,
        executor=who,
        reset=float(data[0]),
        movement=float(data[1]),
        measured=bool(data[2]),
    )


# --------------------------------------------------------------------------------------------------
# run_status


def _check_status(status: object) -> dict:
    t = "run_status"
    if not isinstance(status, Mapping):
        raise MessageError(f"{t}: must be a JSON object, got {type(status).__name__}")
    for key in ("run", "state"):
        if key not in status:
            raise MessageError(f"{t}: missing key {key!r}")
    try:
        _check_run(status["run"])
    except MessageError as exc:
        raise MessageError(f"{t}: {exc}") from None
    if status["state"] not in STATES:
        raise MessageError(f"{t}: state {status['state']!r} is not one of {sorted(STATES)}")
    return dict(status)


def _reject_constant(name: str) -> Any:
    raise MessageError(f"run_status: JSON constant {name} is not allowed")


def encode_robot_description(urdf: str) -> bytes:
    """std_msgs/String with a robot's URDF (or MJCF) text, as robot_state_publisher publishes it."""
    if not isinstance(urdf, str) or not urdf.strip():
        raise MessageError("robot_description: the text must be a non-empty string")
    return cdr.encode_string(urdf)


def decode_robot_description(buf: bytes) -> str:
    """Inverse of :func:`encode_robot_description`; MessageError when it is not a String or empty."""
    text = _decoding("robot_description", cdr.decode_string, buf)
    if not text.strip():
        raise MessageError("robot_description: empty")
    return text


def encode_status(status: Mapping[str, Any]) -> bytes:
    """std_msgs/String with compact JSON of ``status`` (keys sorted)."""
    d = _check_status(status)
    try:
        text = json.dumps(d, allow_nan=False, sort_keys=True, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise MessageError(f"run_status: not JSON-serialisable: {exc}") from None
    return cdr.encode_string(text)


def decode_status(buf: bytes) -> dict:
    """Inverse of :func:`encode_status`."""
    text = _decoding("run_status", cdr.decode_string, buf)
    try:
        value = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MessageError(f"run_status: invalid JSON: {exc}") from None
    except RecursionError:
        raise MessageError("run_status: JSON nested too deeply") from None
    return _check_status(value)


# --------------------------------------------------------------------------------------------------
# the run of any message of the project, without decoding it all


def run_of(type_name: str, buf: bytes) -> str | None:
    """The run id a message of the project's topics carries (``type_name``: the topic's
    'pkg/msg/Type'), read from its first string only: Float64MultiArray's ``layout.dim[0].label``,
    JointTrajectory's ``header.frame_id``, run_status' ``"run"``.  None for a message that does not
    carry one the contract's way (malformed: whoever decodes it drops it)."""
    try:
        buf = cdr._as_bytes(buf)
        cdr._check_header(buf, type_name)
        if type_name == "std_msgs/msg/Float64MultiArray":
            n, pos = cdr._u32(buf, 4, "layout.dim length")
            if n == 0:
                return None
            text = cdr._string(buf, pos, "layout.dim[0].label")[0]
        elif type_name == "trajectory_msgs/msg/JointTrajectory":
            text = cdr._string(buf, 12, "header.frame_id")[0]  # after stamp.sec, stamp.nanosec
        elif type_name == "std_msgs/msg/String":
            return decode_status(buf)["run"]
        else:
            return None
        return parse_id(text)[0]
    except (cdr.CdrError, MessageError):
        return None


# --------------------------------------------------------------------------------------------------
# joint_states (robot -> robot executor), /clock (simulated robot -> anyone)

JointState = cdr.JointStateData


def encode_joint_state(
    *,
    stamp_ns: int,
    names: Sequence[str],
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    efforts: np.ndarray | None = None,
) -> bytes:
    """sensor_msgs/JointState: J unique names, positions (J), velocities / efforts (J) or None."""
    t = "joint_states"
    stamp = _stamp(t, stamp_ns)
    names = _check_names(t, names)
    arrays = [_array_any(positions, f"{t}: positions", 1)]
    for what, a in (("velocities", velocities), ("efforts", efforts)):
        arrays.append(np.empty(0) if a is None else _array_any(a, f"{t}: {what}", 1))
    for what, a in zip(("positions", "velocities", "efforts"), arrays):
        if a.size not in ((len(names),) if what == "positions" else (0, len(names))):
            raise MessageError(f"{t}: {what} has {a.size} values for {len(names)} joints")
        _finite(a, f"{t}: {what}")
    return cdr.encode_joint_state(
        stamp_ns=stamp, names=names, positions=arrays[0], velocities=arrays[1], efforts=arrays[2]
    )


class JointStateReader:
    """:func:`decode_joint_state` for one robot's stream: the names are checked once per layout."""

    def __init__(self) -> None:
        self._decoder = cdr.JointStateDecoder()
        self._checked: tuple[str, ...] | None = None

    def __call__(self, buf: bytes) -> JointState:
        d = _decoding("joint_states", self._decoder.decode, buf)
        d = _check_joint_state(d, names_checked=d.names is self._checked)  # the decoder's cached names
        self._checked = d.names
        return d


def decode_joint_state(buf: bytes) -> JointState:
    """Inverse of :func:`encode_joint_state`, for any robot's message: unique non-empty names,
    positions for each, velocities and efforts for each or empty, all finite."""
    return _check_joint_state(_decoding("joint_states", cdr.decode_joint_state, buf))


def _check_joint_state(d: JointState, names_checked: bool = False) -> JointState:
    t = "joint_states"
    if d.stamp_ns < 0:
        raise MessageError(f"{t}: header.stamp is negative ({d.stamp_ns} ns)")
    names = d.names if names_checked else _check_names(t, d.names)
    for what, a in (("position", d.positions), ("velocity", d.velocities), ("effort", d.efforts)):
        if a.size not in ((len(names),) if what == "position" else (0, len(names))):
            raise MessageError(f"{t}: {a.size} {what} values for {len(names)} joints")
        _finite(a, f"{t}: {what}")
    return d


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return cdr.encode_clock(_stamp("clock", stamp_ns))


def decode_clock(buf: bytes) -> int:
    """Inverse of :func:`encode_clock`: the time in ns."""
    return _decoding("clock", cdr.decode_clock, buf)

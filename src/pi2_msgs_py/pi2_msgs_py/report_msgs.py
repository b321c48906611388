"""The messages that report on a run: ``learned_cost`` (coordinator: the learned trajectory's cost),
``progress`` (learner, per update), ``reused_rollouts`` (learner, per update with reuse) and
``robot_time`` (robot executor, per execution on a robot).  Layouts: :mod:`.layouts`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cdr
from .ids import INDEX_LIMIT, MessageError, check_index, check_run, format_id
from .layouts import (
    expect,
    float_array,
    read_multiarray,
    real_number,
    whole_iteration,
)

__all__ = [
    "LearnedCost",
    "encode_learned_cost",
    "decode_learned_cost",
    "Progress",
    "encode_progress",
    "decode_progress",
    "ReusedRollouts",
    "encode_reused_rollouts",
    "decode_reused_rollouts",
    "RobotTime",
    "encode_robot_time",
    "decode_robot_time",
]


@dataclass(frozen=True)
class LearnedCost:
    """Total cost of the learned (noiseless) trajectory after ``iteration``."""

    run: str
    iteration: int
    cost: float


def encode_learned_cost(*, run: str, iteration: int, cost: float) -> bytes:
    """Float64MultiArray: dims [(id(run, iteration, 0), 1, 1), ("value", 1, 1)], data [cost]."""
    ident = format_id(run, iteration, 0)
    c = real_number(cost, "learned_cost: cost")
    return cdr.encode_float64_multiarray([(ident, 1, 1), ("value", 1, 1)], np.array([c]))


def decode_learned_cost(buf: bytes) -> LearnedCost:
    """Inverse of :func:`encode_learned_cost`."""
    t = "learned_cost"
    ident, sizes, _, data = read_multiarray(t, buf, (None, "value"))
    run, iteration = whole_iteration(t, ident)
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
        real_number(cost, f"{t}: cost"),
        real_number(exploration, f"{t}: exploration"),
        real_number(best_cost, f"{t}: best_cost"),
    ]
    if values[1] < 0:
        raise MessageError(f"{t}: exploration = {values[1]} is negative")
    return cdr.encode_float64_multiarray([(ident, 1, 3), ("value", 3, 3)], np.array(values))


def decode_progress(buf: bytes) -> Progress:
    """Inverse of :func:`encode_progress`."""
    t = "progress"
    ident, sizes, _, data = read_multiarray(t, buf, (None, "value"))
    run, iteration = whole_iteration(t, ident)
    if sizes != [1, 3]:
        raise MessageError(f"{t}: layout sizes are {sizes}, expected [1, 3]")
    if data[1] < 0:
        raise MessageError(f"{t}: exploration = {data[1]} is negative")
    return Progress(
        run=run, iteration=iteration, cost=float(data[0]), exploration=float(data[1]), best_cost=float(data[2])
    )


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
        check_index(a, f"{t}: origin iteration")
        check_index(b, f"{t}: origin rollout")
        if a >= iteration:
            raise MessageError(f"{t}: origin iteration {a} is not earlier than iteration {iteration}")
    cost = float_array(costs, f"{t}: costs", (1,))
    if cost.size != o.shape[0]:
        raise MessageError(f"{t}: {cost.size} costs for {o.shape[0]} origins")
    rows = np.column_stack([o.astype(np.float64), cost])
    return cdr.encode_float64_multiarray([(ident, len(rows), rows.size), ("iteration_rollout_cost", 3, 3)], rows)


def decode_reused_rollouts(buf: bytes) -> ReusedRollouts:
    """Inverse of :func:`encode_reused_rollouts`."""
    t = "reused_rollouts"
    ident, (n, _), _, data = read_multiarray(t, buf, (None, "iteration_rollout_cost"))
    run, iteration = whole_iteration(t, ident)
    rows = data.reshape(n, 3)
    origins = rows[:, :2]
    if not np.all((origins >= 0) & (origins < INDEX_LIMIT) & (origins == np.floor(origins))):
        raise MessageError(f"{t}: origins must be whole numbers in [0, 2**31)")
    if np.any(origins[:, 0] >= iteration):
        raise MessageError(f"{t}: an origin iteration is not earlier than iteration {iteration}")
    return ReusedRollouts(run=run, iteration=iteration, origins=origins.astype(np.int64), costs=rows[:, 2].copy())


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
    who = check_run(executor, f"{t}: executor")
    values = float_array([reset, movement], f"{t}: reset, movement", (1,))
    if np.any(values < 0):
        raise MessageError(f"{t}: reset and movement must be >= 0 s, got {values.tolist()}")
    data = np.array([values[0], values[1], 1.0 if measured else 0.0])
    return cdr.encode_float64_multiarray([(ident, 1, 3), (who, 3, 3)], data)


def decode_robot_time(buf: bytes) -> RobotTime:
    """Inverse of :func:`encode_robot_time`."""
    t = "robot_time"
    ident, sizes, labels, data = read_multiarray(t, buf, (None, None))
    expect(t, "dim[0] size", sizes[0], 1)
    expect(t, "dim[1] size", sizes[1], 3)
    who = check_run(labels[1], f"{t}: layout.dim[1].label: executor")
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

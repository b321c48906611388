"""Trajectory messages (trajectory_msgs/JointTrajectory): ``rollout_trajectories``, ``noiseless_trajectory``,
``learned_trajectory``, ``executed_trajectories`` and a controller's ``joint_trajectory``.

header.stamp = ``stamp_ns``, header.frame_id = id (:mod:`.ids`), joint_names (J unique non-empty names),
one point per time step with positions (J), velocities (J or empty), accelerations (J or empty), effort
empty, time_from_start = times rounded to ns (strictly increasing, >= 0).  Decoded arrays are fresh
writable float64 copies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import cdr
from .ids import MessageError, format_id, parse_id
from .layouts import (
    check_finite,
    check_names,
    check_stamp,
    decoding,
    expect,
    float_array_nd,
)

__all__ = ["Trajectory", "encode_trajectory", "decode_trajectory"]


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


def _check_trajectory_arrays(t: str, j: int, times: np.ndarray, arrays: dict) -> None:
    n = times.shape[0]
    if n == 0:
        raise MessageError(f"{t}: no points")
    check_finite(times, f"{t}: times")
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
        check_finite(a, f"{t}: {name}")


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
    stamp = check_stamp(t, stamp_ns)
    names = check_names(t, joint_names)
    times_a = float_array_nd(times, f"{t}: times", 1)
    arrays = {"positions": float_array_nd(positions, f"{t}: positions", 2)}
    for name, a in (("velocities", velocities), ("accelerations", accelerations)):
        arrays[name] = np.empty((times_a.shape[0], 0)) if a is None else float_array_nd(a, f"{t}: {name}", 2)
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


def decode_trajectory(buf: bytes, *, n_joints: int | None = None) -> Trajectory:
    """Inverse of :func:`encode_trajectory`; optionally checks J == n_joints."""
    t = "trajectory"
    d = decoding(t, cdr.decode_joint_trajectory, buf)
    try:
        run, iteration, rollout = parse_id(d.frame_id)
    except MessageError as exc:
        raise MessageError(f"{t}: header.frame_id: {exc}") from None
    if d.stamp_ns < 0:
        raise MessageError(f"{t}: header.stamp is negative ({d.stamp_ns} ns)")
    names = check_names(t, d.joint_names)
    expect(t, "number of joints", len(names), n_joints)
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

"""The robot's standard messages: ``joint_states`` (robot -> robot executor), ``/clock`` (simulated robot ->
anyone) and ``robot_description`` (the robot's URDF, as robot_state_publisher offers it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import cdr, cdr_robot
from .ids import MessageError
from .layouts import (
    check_finite,
    check_names,
    check_stamp,
    decoding,
    float_array_nd,
)

__all__ = [
    "JointState",
    "encode_joint_state",
    "decode_joint_state",
    "JointStateReader",
    "encode_clock",
    "decode_clock",
    "encode_robot_description",
    "decode_robot_description",
]


JointState = cdr_robot.JointStateData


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
    stamp = check_stamp(t, stamp_ns)
    names = check_names(t, names)
    arrays = [float_array_nd(positions, f"{t}: positions", 1)]
    for what, a in (("velocities", velocities), ("efforts", efforts)):
        arrays.append(np.empty(0) if a is None else float_array_nd(a, f"{t}: {what}", 1))
    for what, a in zip(("positions", "velocities", "efforts"), arrays):
        if a.size not in ((len(names),) if what == "positions" else (0, len(names))):
            raise MessageError(f"{t}: {what} has {a.size} values for {len(names)} joints")
        check_finite(a, f"{t}: {what}")
    return cdr_robot.encode_joint_state(
        stamp_ns=stamp, names=names, positions=arrays[0], velocities=arrays[1], efforts=arrays[2]
    )


class JointStateReader:
    """:func:`decode_joint_state` for one robot's stream: the names are checked once per layout."""

    def __init__(self) -> None:
        self._decoder = cdr_robot.JointStateDecoder()
        self._checked: tuple[str, ...] | None = None

    def __call__(self, buf: bytes) -> JointState:
        d = decoding("joint_states", self._decoder.decode, buf)
        d = _check_joint_state(d, names_checked=d.names is self._checked)  # the decoder's cached names
        self._checked = d.names
        return d


def decode_joint_state(buf: bytes) -> JointState:
    """Inverse of :func:`encode_joint_state`, for any robot's message: unique non-empty names,
    positions for each, velocities and efforts for each or empty, all finite."""
    return _check_joint_state(decoding("joint_states", cdr_robot.decode_joint_state, buf))


def _check_joint_state(d: JointState, names_checked: bool = False) -> JointState:
    t = "joint_states"
    if d.stamp_ns < 0:
        raise MessageError(f"{t}: header.stamp is negative ({d.stamp_ns} ns)")
    names = d.names if names_checked else check_names(t, d.names)
    for what, a in (("position", d.positions), ("velocity", d.velocities), ("effort", d.efforts)):
        if a.size not in ((len(names),) if what == "position" else (0, len(names))):
            raise MessageError(f"{t}: {a.size} {what} values for {len(names)} joints")
        check_finite(a, f"{t}: {what}")
    return d


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return cdr_robot.encode_clock(check_stamp("clock", stamp_ns))


def decode_clock(buf: bytes) -> int:
    """Inverse of :func:`encode_clock`: the time in ns."""
    return decoding("clock", cdr_robot.decode_clock, buf)


def encode_robot_description(urdf: str) -> bytes:
    """std_msgs/String with a robot's URDF (or MJCF) text, as robot_state_publisher publishes it."""
    if not isinstance(urdf, str) or not urdf.strip():
        raise MessageError("robot_description: the text must be a non-empty string")
    return cdr.encode_string(urdf)


def decode_robot_description(buf: bytes) -> str:
    """Inverse of :func:`encode_robot_description`; MessageError when it is not a String or empty."""
    text = decoding("robot_description", cdr.decode_string, buf)
    if not text.strip():
        raise MessageError("robot_description: empty")
    return text

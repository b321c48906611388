"""Hand-written CDR of the robot's standard messages: sensor_msgs/msg/JointState and
rosgraph_msgs/msg/Clock, on the wire format and with the decoders' rules of :mod:`.cdr`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .cdr import (
    _F64,
    _I32U32,
    _NS,
    _U32,
    ENCAPSULATION_HEADER,
    Buffer,
    CdrError,
    _as_bytes,
    _check_header,
    _f64_array,
    _f64_seq,
    _int,
    _string,
    _u32,
    _w_string,
    _w_u32,
)

__all__ = [
    "JointStateData",
    "encode_joint_state",
    "decode_joint_state",
    "encode_clock",
    "decode_clock",
    "JointStateEncoder",
    "JointStateDecoder",
]


@dataclass(frozen=True, eq=False)
class JointStateData:
    """A decoded sensor_msgs/JointState: ``stamp_ns``, ``names`` (J), and ``positions``,
    ``velocities``, ``efforts`` of J values each or empty (a robot may leave any of them out)."""

    stamp_ns: int
    frame_id: str
    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray


def _w_f64_seq(out: bytearray, values: np.ndarray, field: str) -> None:
    _w_u32(out, values.size, f"{field} length")
    if values.size:
        out += b"\x00" * ((-len(out)) & 7)
        out += values.astype(_F64).tobytes()


def encode_joint_state(
    *, stamp_ns: int, names: Sequence[str], positions, velocities=None, efforts=None, frame_id: str = ""
) -> bytes:
    """sensor_msgs/msg/JointState: ``header``, ``string[] name``, ``float64[] position, velocity,
    effort`` (None: an empty sequence)."""
    stamp_ns = _int(stamp_ns, "stamp_ns")
    s_sec, s_nsec = divmod(stamp_ns, _NS)
    if not -(2**31) <= s_sec < 2**31:
        raise CdrError(f"stamp_ns = {stamp_ns} out of the int32-seconds range")
    if isinstance(names, str):
        raise CdrError("names must be a sequence of str, not a str")
    out = bytearray(_I32U32.pack(s_sec, s_nsec))
    _w_string(out, frame_id, "header.frame_id")
    _w_u32(out, len(names), "name length")
    for i, name in enumerate(names):
        _w_string(out, name, f"name[{i}]")
    for field, values in (("position", positions), ("velocity", velocities), ("effort", efforts)):
        _w_f64_seq(out, np.empty(0) if values is None else _f64_array(values, field, 1), field)
    return ENCAPSULATION_HEADER + bytes(out)


def decode_joint_state(buf: Buffer) -> JointStateData:
    """Inverse of :func:`encode_joint_state` (any conforming writer's bytes)."""
    buf = _as_bytes(buf)
    _check_header(buf, "JointState")
    try:
        pos = 4
        if pos + 8 > len(buf):
            raise CdrError("truncated at header.stamp")
        sec, nsec = _I32U32.unpack_from(buf, pos)
        frame_id, pos = _string(buf, pos + 8, "header.frame_id")
        n, pos = _u32(buf, pos, "name length")
        if n > len(buf) - pos:
            raise CdrError(f"name: {n} strings exceed the {len(buf) - pos} bytes left")
        names = []
        for i in range(n):
            name, pos = _string(buf, pos, f"name[{i}]")
            names.append(name)
        arrays = []
        for field in ("position", "velocity", "effort"):
            a, pos = _f64_seq(buf, pos, field)
            arrays.append(a)
    except CdrError as exc:
        raise CdrError(f"JointState: {exc}") from None
    return JointStateData(
        stamp_ns=sec * _NS + nsec,
        frame_id=frame_id,
        names=tuple(names),
        positions=arrays[0],
        velocities=arrays[1],
        efforts=arrays[2],
    )


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock: ``builtin_interfaces/Time clock``."""
    stamp_ns = _int(stamp_ns, "stamp_ns")
    sec, nsec = divmod(stamp_ns, _NS)
    if not -(2**31) <= sec < 2**31:
        raise CdrError(f"stamp_ns = {stamp_ns} out of the int32-seconds range")
    return ENCAPSULATION_HEADER + _I32U32.pack(sec, nsec)


def decode_clock(buf: Buffer) -> int:
    """Inverse of :func:`encode_clock`: the time in ns."""
    buf = _as_bytes(buf)
    _check_header(buf, "Clock")
    if len(buf) < 12:
        raise CdrError(f"Clock: truncated: {len(buf)} bytes, needs 12")
    sec, nsec = _I32U32.unpack_from(buf, 4)
    return sec * _NS + nsec


class JointStateEncoder:
    """:func:`encode_joint_state` for a fixed list of names and full position, velocity and effort
    arrays, from a byte template (a simulated robot publishes thousands a second): the same bytes."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        n = len(names)
        self.n = n
        template = encode_joint_state(
            stamp_ns=0,
            names=names,
            positions=np.zeros(n),
            velocities=np.zeros(n),
            efforts=np.zeros(n),
            frame_id=frame_id,
        )
        self._buf = bytearray(template)
        # locate the three sequences from the end: each is u32 count, pad to 8, n doubles
        offs, pos = [], 4 + 8
        _, pos = _string(template, pos, "frame_id")
        k, pos = _u32(template, pos, "names")
        for _ in range(k):
            _, pos = _string(template, pos, "name")
        for _ in range(3):
            _, pos = _u32(template, pos, "count")
            pos += (-(pos - 4)) & 7
            offs.append(pos)
            pos += 8 * n
        self._offsets = offs
        self._view = np.frombuffer(self._buf, dtype=np.uint8)

    def encode(self, stamp_ns: int, positions: np.ndarray, velocities: np.ndarray, efforts: np.ndarray) -> bytes:
        sec, nsec = divmod(int(stamp_ns), _NS)
        _I32U32.pack_into(self._buf, 4, sec, nsec)
        for off, a in zip(self._offsets, (positions, velocities, efforts)):
            self._view[off : off + 8 * self.n] = np.asarray(a, dtype=_F64).view(np.uint8)
        return bytes(self._buf)


class JointStateDecoder:
    """:func:`decode_joint_state` that remembers the layout of the last message: a robot sends the
    same names every time, so the next message with the same bytes up to its first double is read at
    the known offsets (anything else goes through the full decoder)."""

    def __init__(self) -> None:
        self._key: bytes | None = None
        self._layout: tuple | None = None

    def decode(self, buf: Buffer) -> JointStateData:
        buf = _as_bytes(buf)
        lay = self._layout
        if (
            lay is not None
            and len(buf) == lay[0]
            and buf[12 : lay[1]] == self._key
            and all(_U32.unpack_from(buf, p)[0] == k for p, k in zip(lay[6], lay[5]))
        ):
            _, _, frame_id, names, offs, counts, _ = lay
            sec, nsec = _I32U32.unpack_from(buf, 4)
            arrays = [
                np.frombuffer(buf, dtype=_F64, count=k, offset=o).astype(np.float64) if k else np.empty(0)
                for o, k in zip(offs, counts)
            ]
            return JointStateData(
                stamp_ns=sec * _NS + nsec,
                frame_id=frame_id,
                names=names,
                positions=arrays[0],
                velocities=arrays[1],
                efforts=arrays[2],
            )
        d = decode_joint_state(buf)
        # remember where the arrays are (the names decide every offset after the stamp)
        pos = 4 + 8
        _, pos = _string(buf, pos, "frame_id")
        k, pos = _u32(buf, pos, "names")
        for _ in range(k):
            _, pos = _string(buf, pos, "name")
        first = pos
        offs, counts, count_at = [], [], []
        for _ in range(3):
            pos += (-(pos - 4)) & 3
            count_at.append(pos)
            cnt, pos = _u32(buf, pos, "count")
            if cnt:
                pos += (-(pos - 4)) & 7
            offs.append(pos)
            counts.append(cnt)
            pos += 8 * cnt
        self._key = buf[12 : first + 4]  # frame_id, names and the position count
        self._layout = (len(buf), first + 4, d.frame_id, d.names, offs, counts, count_at)
        return d

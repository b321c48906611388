"""Hand-written CDR for the standard message types this project sends and reads (the robot's
sensor_msgs/JointState and rosgraph_msgs/Clock: :mod:`.cdr_robot`).

Wire format: XCDR1 little-endian (the ROS 2 default, as Fast DDS puts it on the wire): a 4-byte
encapsulation header ``00 01 00 00``, then the fields in declaration order, each primitive aligned to
its own size (at most 8) relative to the first byte *after* the header. Strings are ``uint32 length``
(bytes including the terminating NUL), the UTF-8 bytes, a NUL. Sequences are ``uint32 count`` then the
elements; an empty ``float64[]`` gets no 8-byte alignment (rosbags and Fast DDS agree on that).

Encoders produce exactly the bytes rosbags' serializer produces (zero padding, no trailing bytes).

Decoders:

* accept ``bytes``, ``bytearray`` or ``memoryview`` (anything else is converted with ``bytes()``);
* require the header to start with ``00 01`` (little-endian CDR); the two option bytes are ignored;
* ignore the contents of padding bytes (rclpy's ``serialize_message`` leaves junk there);
* ignore any bytes after the end of the message (rclpy's ``serialize_message`` returns a buffer with
  tens of junk bytes appended; the wire bytes a ``raw=True`` subscription gets have none);
* return arrays that are fresh, writable, C-contiguous float64 copies (never views into ``buf``);
* raise :class:`CdrError` (a ``ValueError``) naming the field for truncated, garbage or inconsistent
  input, and check every length field against the remaining bytes before allocating anything.

This module imports numpy only (no rclpy), so it works offline (recorders, analysis scripts).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CdrError",
    "ENCAPSULATION_HEADER",
    "JointTrajectoryData",
    "encode_float64_multiarray",
    "decode_float64_multiarray",
    "encode_joint_trajectory",
    "decode_joint_trajectory",
    "encode_string",
    "decode_string",
]

ENCAPSULATION_HEADER = b"\x00\x01\x00\x00"
"""CDR_LE encapsulation (XCDR1, little-endian), options 0."""

Buffer = bytes | bytearray | memoryview

_U32 = struct.Struct("<I")
_U32x2 = struct.Struct("<II")
_I32U32 = struct.Struct("<iI")
_NS = 1_000_000_000
_U32_MAX = 0xFFFFFFFF
_F64 = np.dtype("<f8")


class CdrError(ValueError):
    """Bytes that are not a valid CDR encoding of the expected message type (or unencodable input)."""


# --------------------------------------------------------------------------------------------------
# reading helpers; positions are absolute offsets into the buffer (header included), alignment is
# relative to offset 4.


def _as_bytes(buf: Buffer) -> bytes:
    if isinstance(buf, bytes):
        return buf
    if isinstance(buf, (bytearray, memoryview)):
        return bytes(buf)
    raise CdrError(f"expected bytes, got {type(buf).__name__}")


def _check_header(buf: bytes, what: str) -> None:
    if len(buf) < 8:
        raise CdrError(f"{what}: truncated: {len(buf)} bytes, a message needs at least 8")
    if buf[0] != 0 or buf[1] != 1:
        if buf[0] == 0 and buf[1] == 0:
            raise CdrError(f"{what}: big-endian CDR (header 00 00) is not supported")
        raise CdrError(f"{what}: bad encapsulation header {buf[:4].hex()} (expected 0001xxxx)")


def _u32(buf: bytes, pos: int, field: str) -> tuple[int, int]:
    pos += (-(pos - 4)) & 3
    if pos + 4 > len(buf):
        raise CdrError(f"truncated at {field} (offset {pos}, message is {len(buf)} bytes)")
    return _U32.unpack_from(buf, pos)[0], pos + 4


def _string(buf: bytes, pos: int, field: str) -> tuple[str, int]:
    n, pos = _u32(buf, pos, f"{field} length")
    if n == 0:  # not produced by conforming writers, but Fast CDR reads it as ""
        return "", pos
    if n > len(buf) - pos:
        raise CdrError(f"{field}: string length {n} exceeds the {len(buf) - pos} bytes left")
    raw = buf[pos : pos + n - 1]
    if buf[pos + n - 1] != 0:
        raise CdrError(f"{field}: string is not NUL-terminated")
    if b"\x00" in raw:
        raise CdrError(f"{field}: string contains a NUL byte")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CdrError(f"{field}: string is not valid UTF-8 ({exc.reason})") from None
    return text, pos + n


def _f64_seq(buf: bytes, pos: int, field: str) -> tuple[np.ndarray, int]:
    n, pos = _u32(buf, pos, f"{field} length")
    if n == 0:
        return np.empty(0, dtype=np.float64), pos
    pos += (-(pos - 4)) & 7
    if 8 * n > len(buf) - pos:
        raise CdrError(f"{field}: {n} doubles exceed the {max(len(buf) - pos, 0)} bytes left")
    return np.frombuffer(buf, dtype=_F64, count=n, offset=pos).astype(np.float64), pos + 8 * n


# --------------------------------------------------------------------------------------------------
# writing helpers: ``out`` holds the body only (no header), so offsets are body-relative.


def _w_u32(out: bytearray, value: int, field: str) -> None:
    if not 0 <= value <= _U32_MAX:
        raise CdrError(f"{field} = {value} does not fit in uint32")
    out += b"\x00" * ((-len(out)) & 3)
    out += _U32.pack(value)


def _w_string(out: bytearray, text: str, field: str) -> None:
    if not isinstance(text, str):
        raise CdrError(f"{field} must be str, got {type(text).__name__}")
    raw = text.encode("utf-8")
    if b"\x00" in raw:
        raise CdrError(f"{field} contains a NUL character")
    _w_u32(out, len(raw) + 1, f"{field} length")
    out += raw
    out += b"\x00"


def _int(value: object, field: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise CdrError(f"{field} must be an integer, got bool")
    try:
        return int(value.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise CdrError(f"{field} must be an integer, got {type(value).__name__}") from None


def _f64_array(value: object, field: str, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CdrError(f"{field}: not convertible to float64 ({exc})") from None
    if arr.ndim != ndim:
        raise CdrError(f"{field}: expected {ndim}-D array, got shape {arr.shape}")
    return arr


# --------------------------------------------------------------------------------------------------
# std_msgs/msg/String


def encode_string(text: str) -> bytes:
    """std_msgs/msg/String: ``string data``."""
    out = bytearray()
    _w_string(out, text, "data")
    return ENCAPSULATION_HEADER + bytes(out)


def decode_string(buf: Buffer) -> str:
    """Inverse of :func:`encode_string`."""
    buf = _as_bytes(buf)
    _check_header(buf, "String")
    try:
        text, _ = _string(buf, 4, "data")
    except CdrError as exc:
        raise CdrError(f"String: {exc}") from None
    return text


# --------------------------------------------------------------------------------------------------
# std_msgs/msg/Float64MultiArray


def encode_float64_multiarray(dims: Sequence[tuple[str, int, int]], data: np.ndarray, data_offset: int = 0) -> bytes:
    """std_msgs/msg/Float64MultiArray.

    Layout: ``uint32 n_dims``, then per dim ``string label, uint32 size, uint32 stride``; ``uint32
    data_offset``; ``uint32 n_data``, (align 8) ``n_data`` float64. ``data`` of any shape is
    flattened in C order. No consistency between dims and data is imposed here (see :mod:`.layouts`).
    """
    try:
        arr = np.asarray(data, dtype=_F64).ravel()
    except (TypeError, ValueError) as exc:
        raise CdrError(f"data: not convertible to float64 ({exc})") from None
    out = bytearray()
    _w_u32(out, len(dims), "layout.dim length")
    for i, dim in enumerate(dims):
        try:
            label, size, stride = dim
        except (TypeError, ValueError):
            raise CdrError(f"layout.dim[{i}] must be (label, size, stride), got {dim!r}") from None
        _w_string(out, label, f"layout.dim[{i}].label")
        _w_u32(out, _int(size, f"layout.dim[{i}].size"), f"layout.dim[{i}].size")
        _w_u32(out, _int(stride, f"layout.dim[{i}].stride"), f"layout.dim[{i}].stride")
    _w_u32(out, _int(data_offset, "layout.data_offset"), "layout.data_offset")
    _w_u32(out, arr.size, "data length")
    if arr.size:
        out += b"\x00" * ((-len(out)) & 7)
        return b"".join((ENCAPSULATION_HEADER, out, arr.tobytes()))
    return ENCAPSULATION_HEADER + bytes(out)


def decode_float64_multiarray(buf: Buffer) -> tuple[list[tuple[str, int, int]], int, np.ndarray]:
    """Inverse of :func:`encode_float64_multiarray`: ``(dims, data_offset, data)``.

    ``data`` is a 1-D writable float64 copy.
    """
    buf = _as_bytes(buf)
    _check_header(buf, "Float64MultiArray")
    try:
        n_dims, pos = _u32(buf, 4, "layout.dim length")
        if 12 * n_dims > len(buf) - pos:  # each dim takes at least 12 bytes
            raise CdrError(f"layout.dim length {n_dims} exceeds the {len(buf) - pos} bytes left")
        dims = []
        for i in range(n_dims):
            label, pos = _string(buf, pos, f"layout.dim[{i}].label")
            size, pos = _u32(buf, pos, f"layout.dim[{i}].size")
            stride, pos = _u32(buf, pos, f"layout.dim[{i}].stride")
            dims.append((label, size, stride))
        data_offset, pos = _u32(buf, pos, "layout.data_offset")
        data, pos = _f64_seq(buf, pos, "data")
    except CdrError as exc:
        raise CdrError(f"Float64MultiArray: {exc}") from None
    return dims, data_offset, data


# --------------------------------------------------------------------------------------------------
# trajectory_msgs/msg/JointTrajectory


@dataclass(frozen=True, eq=False)
class JointTrajectoryData:
    """A decoded trajectory_msgs/msg/JointTrajectory.

    ``times`` (N,) seconds from ``time_from_start``; ``positions`` (N, Lp), ``velocities`` (N, Lv),
    ``accelerations`` (N, La) where each L is the common per-point length (0 when the sequences are
    empty). ``effort`` is parsed and discarded. With no points all arrays are (0, 0).
    """

    stamp_ns: int
    frame_id: str
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def _point_template(r: int, lens: Sequence[int]) -> tuple[list[int], list[int], int, int]:
    """Layout of one JointTrajectoryPoint starting at body offset ``≡ r (mod 8)``.

    Returns (length-field offsets, data offsets, Duration offset, size), all relative to the point.
    """
    o = r
    len_offs, data_offs = [], []
    for n in lens:
        o += (-o) & 3
        len_offs.append(o - r)
        o += 4
        if n:
            o += (-o) & 7
        data_offs.append(o - r)
        o += 8 * n
    o += (-o) & 3
    dur = o - r
    o += 8
    return len_offs, data_offs, dur, o - r


class _Layout:
    """Word indices of every field of ``n`` points that all have sequence lengths ``lens``, the
    first starting at body offset ``start`` (body = the bytes after the encapsulation header).

    The layout of a point depends only on its start offset mod 8 (0 or 4); iterating that map on a
    2-element set is periodic from the second point on (period 1 or 2), so it is computed with
    numpy. Index arrays are read-only (they are cached and shared).
    """

    __slots__ = ("end", "len_idx", "len_val", "len_idx_nz", "len_val_nz", "data_idx", "dur_idx")

    def __init__(self, start: int, n: int, lens: tuple[int, ...]):
        tmpl = {r: _point_template(r, lens) for r in (0, 4)}
        r0 = start & 7
        r1 = (r0 + tmpl[r0][3]) & 7
        r2 = (r1 + tmpl[r1][3]) & 7
        res = np.empty(n, dtype=np.int64)
        res[0:1] = r0
        res[1::2] = r1
        res[2::2] = r2
        is0 = res == 0
        sizes = np.where(is0, tmpl[0][3], tmpl[4][3])
        ends = start + np.cumsum(sizes)
        starts = ends - sizes
        self.end = int(ends[-1])
        len_idx = [(starts + np.where(is0, tmpl[0][0][k], tmpl[4][0][k])) >> 2 for k in range(len(lens))]
        self.len_idx = np.concatenate(len_idx)
        self.len_val = np.repeat(np.asarray(lens, dtype=np.uint32), n)
        nz = [k for k, m in enumerate(lens) if m]
        self.len_idx_nz = np.concatenate([len_idx[k] for k in nz] or [np.empty(0, np.int64)])
        self.len_val_nz = np.repeat(np.asarray([lens[k] for k in nz], dtype=np.uint32), n)
        self.data_idx = []
        for k, m in enumerate(lens[:3]):
            if m:
                rel = np.where(is0, tmpl[0][1][k], tmpl[4][1][k])
                self.data_idx.append(((starts + rel) >> 3)[:, None] + np.arange(m))
            else:
                self.data_idx.append(None)
        self.dur_idx = (starts + np.where(is0, tmpl[0][2], tmpl[4][2])) >> 2
        for arr in (
            self.len_idx,
            self.len_val,
            self.len_idx_nz,
            self.len_val_nz,
            self.dur_idx,
            *[d for d in self.data_idx if d is not None],
        ):
            arr.flags.writeable = False


_cached_layout = functools.lru_cache(maxsize=64)(_Layout)


def _layout(start: int, n: int, lens: tuple[int, ...]) -> _Layout:
    if n * (sum(lens) + 6) <= 100_000:  # keep the cache small: big messages are built afresh
        return _cached_layout(start, n, lens)
    return _Layout(start, n, lens)


def _durations(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if not np.isfinite(times).all():
        raise CdrError("times must be finite")
    ns = np.rint(times * 1e9)
    if ns.size and (ns.min() < -(2**31) * _NS or ns.max() >= 2**31 * _NS):
        raise CdrError("times out of the int32-seconds range of builtin_interfaces/Duration")
    ns = ns.astype(np.int64)
    sec = ns // _NS
    return sec, ns - sec * _NS


def encode_joint_trajectory(
    *,
    stamp_ns: int,
    frame_id: str,
    joint_names: Sequence[str],
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
) -> bytes:
    """trajectory_msgs/msg/JointTrajectory (effort always empty).

    Layout: ``header`` (``int32 sec, uint32 nanosec, string frame_id``), ``string[] joint_names``,
    ``uint32 n_points`` then per point four ``float64[]`` (positions, velocities, accelerations,
    effort; each ``uint32 count``, align 8 if non-empty, doubles) and ``time_from_start``
    (``int32 sec, uint32 nanosec``, floor seconds and 0 <= nanosec < 1e9). ``times`` (N,) in seconds
    are rounded to the nearest ns; ``positions`` (N, J); ``velocities``/``accelerations`` (N, J') or
    None for empty sequences. ``stamp_ns`` is split the same way into the header stamp.
    """
    stamp_ns = _int(stamp_ns, "stamp_ns")
    s_sec, s_nsec = divmod(stamp_ns, _NS)
    if not -(2**31) <= s_sec < 2**31:
        raise CdrError(f"stamp_ns = {stamp_ns} out of the int32-seconds range")
    times = _f64_array(times, "times", 1)
    n = times.shape[0]
    arrays = []
    for name, a in (("positions", positions), ("velocities", velocities), ("accelerations", accelerations)):
        if a is None:
            a = np.empty((n, 0))
        a = _f64_array(a, name, 2)
        if a.shape[0] != n:
            raise CdrError(f"{name} has {a.shape[0]} rows, times has {n}")
        arrays.append(a)
    sec, nsec = _durations(times)

    out = bytearray(_I32U32.pack(s_sec, s_nsec))
    _w_string(out, frame_id, "header.frame_id")
    if isinstance(joint_names, str):
        raise CdrError("joint_names must be a sequence of str, not a str")
    _w_u32(out, len(joint_names), "joint_names length")
    for i, name in enumerate(joint_names):
        _w_string(out, name, f"joint_names[{i}]")
    _w_u32(out, n, "points length")
    if n == 0:
        return ENCAPSULATION_HEADER + bytes(out)

    lay = _layout(len(out), n, (arrays[0].shape[1], arrays[1].shape[1], arrays[2].shape[1], 0))
    body = np.zeros((lay.end + 7) // 8 * 8, dtype=np.uint8)
    body[: len(out)] = np.frombuffer(out, dtype=np.uint8)
    u32 = body.view("<u4")
    f64 = body.view("<f8")
    u32[lay.len_idx_nz] = lay.len_val_nz
    for idx, a in zip(lay.data_idx, arrays):
        if idx is not None:
            f64[idx] = a
    body.view("<i4")[lay.dur_idx] = sec
    u32[lay.dur_idx + 1] = nsec
    return ENCAPSULATION_HEADER + body[: lay.end].tobytes()


def _decode_points_general(buf: bytes, pos: int, n: int):
    """Point-by-point parse for messages whose points do not all share the same lengths."""
    fields = ("positions", "velocities", "accelerations", "effort")
    cols: list[list[np.ndarray]] = [[], [], []]
    ns = np.empty(n, dtype=np.int64)
    for i in range(n):
        for k, f in enumerate(fields):
            arr, pos = _f64_seq(buf, pos, f"points[{i}].{f}")
            if k < 3:
                cols[k].append(arr)
        sec_, pos = _u32(buf, pos, f"points[{i}].time_from_start.sec")
        nsec, pos = _u32(buf, pos, f"points[{i}].time_from_start.nanosec")
        if nsec >= _NS:
            raise CdrError(f"points[{i}].time_from_start.nanosec = {nsec} is not below 1e9")
        ns[i] = (sec_ - (1 << 32) if sec_ >= 1 << 31 else sec_) * _NS + nsec
    out = []
    for k in range(3):
        lengths = {a.size for a in cols[k]}
        if len(lengths) > 1:
            bad = next(i for i, a in enumerate(cols[k]) if a.size != cols[k][0].size)
            raise CdrError(
                f"points have different {fields[k]} lengths (points[0] has {cols[k][0].size}, "
                f"points[{bad}] has {cols[k][bad].size})"
            )
        out.append(np.stack(cols[k]) if n else np.empty((0, 0)))
    return ns, out


def decode_joint_trajectory(buf: Buffer) -> JointTrajectoryData:
    """Inverse of :func:`encode_joint_trajectory` (any conforming JointTrajectory is read).

    Fast path: the lengths of the first point are assumed for all points, the resulting layout's
    length fields are checked in one vectorised comparison, and the values are gathered with numpy.
    Otherwise (ragged effort, differing lengths) a point-by-point parse is used; positions,
    velocities and accelerations must still have one common length per field.
    """
    buf = _as_bytes(buf)
    _check_header(buf, "JointTrajectory")
    try:
        s_sec, pos = _u32(buf, 4, "header.stamp.sec")
        s_nsec, pos = _u32(buf, pos, "header.stamp.nanosec")
        if s_nsec >= _NS:
            raise CdrError(f"header.stamp.nanosec = {s_nsec} is not below 1e9")
        if s_sec >= 1 << 31:
            s_sec -= 1 << 32
        frame_id, pos = _string(buf, pos, "header.frame_id")
        n_names, pos = _u32(buf, pos, "joint_names length")
        if 4 * n_names > len(buf) - pos:
            raise CdrError(f"joint_names length {n_names} exceeds the {len(buf) - pos} bytes left")
        names = []
        for i in range(n_names):
            name, pos = _string(buf, pos, f"joint_names[{i}]")
            names.append(name)
        n, pos = _u32(buf, pos, "points length")
        if 24 * n > len(buf) - pos:  # a point takes at least 24 bytes
            raise CdrError(f"points length {n} exceeds the {len(buf) - pos} bytes left")
        if n == 0:
            ns = np.empty(0, dtype=np.int64)
            arrays = [np.empty((0, 0)) for _ in range(3)]
        else:
            ns_arrays = _decode_points_fast(buf, pos, n)
            if ns_arrays is None:
                ns_arrays = _decode_points_general(buf, pos, n)
            ns, arrays = ns_arrays
    except CdrError as exc:
        raise CdrError(f"JointTrajectory: {exc}") from None
    return JointTrajectoryData(
        stamp_ns=s_sec * _NS + s_nsec,
        frame_id=frame_id,
        joint_names=tuple(names),
        times=ns / 1e9,
        positions=arrays[0],
        velocities=arrays[1],
        accelerations=arrays[2],
    )


def _decode_points_fast(buf: bytes, pos: int, n: int):
    """Vectorised parse assuming every point has the first point's lengths; None if they differ."""
    # Lengths of the first point (also checks that the first point fits).
    lens = []
    p = pos
    for f in ("positions", "velocities", "accelerations", "effort"):
        m, p = _u32(buf, p, f"points[0].{f} length")
        lens.append(m)
        if m:
            p += (-(p - 4)) & 7
            if 8 * m > len(buf) - p:
                raise CdrError(f"points[0].{f}: {m} doubles exceed the {max(len(buf) - p, 0)} bytes left")
            p += 8 * m
    body_len = len(buf) - 4
    # Body offset of the first point (after aligning to 4 for its first length field).
    start = pos - 4
    start += (-start) & 3
    if (sum(lens) * 8 + 24) * n > body_len - start:
        return None  # cannot all be like the first point; the general parse reports the problem
    lay = _layout(start, n, tuple(lens))
    if lay.end > body_len:
        return None
    body = np.zeros((lay.end + 7) // 8 * 8, dtype=np.uint8)
    body[: lay.end] = np.frombuffer(buf, dtype=np.uint8, count=lay.end, offset=4)
    u32 = body.view("<u4")
    if not np.array_equal(u32[lay.len_idx], lay.len_val):
        return None
    f64 = body.view("<f8")
    arrays = [np.empty((n, 0)) if idx is None else f64[idx] for idx in lay.data_idx]
    sec = body.view("<i4")[lay.dur_idx].astype(np.int64)
    nsec = u32[lay.dur_idx + 1].astype(np.int64)
    if nsec.max() >= _NS:
        bad = int(np.argmax(nsec >= _NS))
        raise CdrError(f"points[{bad}].time_from_start.nanosec = {nsec[bad]} is not below 1e9")
    return sec * _NS + nsec, arrays

"""The Float64MultiArray layouts of the project's topics, and the checks every codec shares.

All Float64MultiArray messages use ``layout.data_offset = 0``, C order, and the standard strides
(``dim[i].stride`` = product of ``dim[j].size`` for j >= i), so ``data`` has ``dim[0].stride`` values.
dim[0]'s label is the message's id (:mod:`.ids`).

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

reused_rollouts     (id(r=0), R', 3*R'), ("iteration_rollout_cost", 3, 3)   R' rows [origin
                                                                            iteration, origin
                                                                            rollout, total cost]
==================  ======================================================  ====================

Decoded arrays are fresh writable float64 copies. No rclpy import: usable offline.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

from . import cdr
from .ids import MessageError, parse_id

__all__ = [
    "decoding",
    "float_array",
    "float_array_nd",
    "check_finite",
    "read_multiarray",
    "whole_iteration",
    "expect",
    "real_number",
    "check_stamp",
    "check_names",
]

_T = TypeVar("_T")


def decoding(topic: str, fn: Callable[..., _T], buf: object) -> _T:
    """``fn(buf)``, its CdrError a MessageError naming ``topic``."""
    try:
        return fn(buf)
    except cdr.CdrError as exc:
        raise MessageError(f"{topic}: malformed CDR: {exc}") from None


def float_array(value: object, what: str, ndims: Sequence[int]) -> np.ndarray:
    """``value`` as a non-empty, finite float64 array of one of ``ndims`` dimensions."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{what}: not convertible to a float64 array ({exc})") from None
    if arr.ndim not in ndims:
        shapes = " or ".join(f"{d}-D" for d in ndims)
        raise MessageError(f"{what}: expected a {shapes} array, got shape {arr.shape}")
    if 0 in arr.shape:
        raise MessageError(f"{what}: empty array of shape {arr.shape}")
    check_finite(arr, what)
    return arr


def check_finite(arr: np.ndarray, what: str) -> None:
    """MessageError naming the first non-finite value of ``arr`` and its index."""
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise MessageError(f"{what}: non-finite value {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")


def read_multiarray(topic: str, buf: object, labels: Sequence[str | None]):
    """Decode and check labels (None after dim[0]: any), strides, data length, finiteness.
    Returns (id parts, sizes, labels, data)."""
    dims, data_offset, data = decoding(topic, cdr.decode_float64_multiarray, buf)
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
    check_finite(data, f"{topic}: data")
    return ident, [d[1] for d in dims], [d[0] for d in dims], data


def whole_iteration(topic: str, ident: tuple[str, int, int]) -> tuple[str, int]:
    """(run, iteration) of the id of a message about a whole iteration (rollout 0)."""
    if ident[2] != 0:
        raise MessageError(f"{topic}: id rollout is {ident[2]}, expected 0 (whole-iteration message)")
    return ident[0], ident[1]


def expect(topic: str, what: str, got: int, want: int | None) -> None:
    """MessageError unless ``got == want`` (None: anything)."""
    if want is not None and got != want:
        raise MessageError(f"{topic}: {what} is {got}, expected {want}")


def real_number(value: object, what: str) -> float:
    """``value`` as a finite float."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MessageError(f"{what} must be a real number, got {type(value).__name__}") from None
    if not math.isfinite(x):
        raise MessageError(f"{what} = {x} is not finite")
    return x


def check_stamp(t: str, stamp_ns: object) -> int:
    """A header stamp in ns: an integer (not a bool) in [0, 2**31 s)."""
    if isinstance(stamp_ns, (bool, np.bool_)):
        raise MessageError(f"{t}: stamp_ns must be an integer, got bool")
    try:
        s = int(stamp_ns.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise MessageError(f"{t}: stamp_ns must be an integer, got {type(stamp_ns).__name__}") from None
    if not 0 <= s < 2**31 * 1_000_000_000:
        raise MessageError(f"{t}: stamp_ns = {s} is outside [0, 2**31 s)")
    return s


def float_array_nd(value: object, what: str, ndim: int) -> np.ndarray:
    """``value`` as a float64 array of ``ndim`` dimensions (empty or not finite: checked by the caller)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{what}: not convertible to a float64 array ({exc})") from None
    if arr.ndim != ndim:
        raise MessageError(f"{what}: expected a {ndim}-D array, got shape {arr.shape}")
    return arr


def check_names(t: str, joint_names: object) -> tuple[str, ...]:
    """Joint names: a non-empty sequence of unique non-empty str without NUL."""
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

"""The run's state, ``run_status`` (std_msgs/String), and the run any message of the project belongs to.

run_status holds a JSON object with at least ``"run"`` (a valid run name) and ``"state"`` (one of
:data:`STATES`); other keys are free-form JSON (no NaN/Infinity).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from . import cdr
from .ids import MessageError, check_run, parse_id
from .layouts import (
    decoding,
)

__all__ = ["STATES", "PER_STEP_COSTS", "encode_status", "decode_status", "run_of"]

STATES = frozenset({"waiting", "running", "done", "failed", "interrupted"})
"""Allowed values of the ``"state"`` key of run_status."""

PER_STEP_COSTS = "per_step_costs"
"""The learner's key of run_status: whether its variant's update uses the per-step costs C (K, N)
(``true``: pi2, pi2-cma) or only each rollout's total (``false``: the black boxes pibb, pibb-cma,
cma-es), as its learner class says (``Learner.per_step_costs``)."""


def _check_status(status: object) -> dict:
    t = "run_status"
    if not isinstance(status, Mapping):
        raise MessageError(f"{t}: must be a JSON object, got {type(status).__name__}")
    for key in ("run", "state"):
        if key not in status:
            raise MessageError(f"{t}: missing key {key!r}")
    try:
        check_run(status["run"])
    except MessageError as exc:
        raise MessageError(f"{t}: {exc}") from None
    if status["state"] not in STATES:
        raise MessageError(f"{t}: state {status['state']!r} is not one of {sorted(STATES)}")
    return dict(status)


def _reject_constant(name: str) -> Any:
    raise MessageError(f"run_status: JSON constant {name} is not allowed")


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
    text = decoding("run_status", cdr.decode_string, buf)
    try:
        value = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MessageError(f"run_status: invalid JSON: {exc}") from None
    except RecursionError:
        raise MessageError("run_status: JSON nested too deeply") from None
    return _check_status(value)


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

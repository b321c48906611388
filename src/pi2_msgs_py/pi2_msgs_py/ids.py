"""Message ids and the error of every codec.

Every message carries an id ``"<run>/<iteration>/<rollout>"`` (see :func:`format_id`): ``run`` is
1-64 characters of ``[A-Za-z0-9_-]``, ``iteration`` and ``rollout`` are decimal integers in
``[0, 2**31)`` without sign or leading zeros. In std_msgs/Float64MultiArray messages the id is
``layout.dim[0].label`` and dim[0] is the rollout dimension; in trajectory_msgs/JointTrajectory it
is ``header.frame_id``. Messages about a whole iteration use rollout 0 in their id. An executor
names itself by an id of the same form as a run (1-64 characters of ``[A-Za-z0-9_-]``): the label
of ``dim[1]`` of the messages between it and the coordinator.

Every ``encode_*`` of the codec modules validates its input and every ``decode_*`` validates the
bytes; both raise :class:`MessageError` (a ``ValueError``) saying what is wrong, including malformed
CDR.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["MessageError", "INDEX_LIMIT", "check_index", "check_run", "format_id", "parse_id"]

INDEX_LIMIT = 2**31
"""Iterations, rollouts and batches are below it."""
_RUN_RE = re.compile(r"[A-Za-z0-9_-]{1,64}\Z")
_ID_RE = re.compile(r"([A-Za-z0-9_-]{1,64})/(0|[1-9][0-9]{0,9})/(0|[1-9][0-9]{0,9})\Z")


class MessageError(ValueError):
    """A message (or the data to encode into one) that does not follow the contract."""


def check_index(value: object, what: str) -> int:
    """An iteration, rollout or batch: an integer (not a bool) in [0, 2**31)."""
    if isinstance(value, (bool, np.bool_)):
        raise MessageError(f"{what} must be an integer, got bool")
    try:
        i = int(value.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise MessageError(f"{what} must be an integer, got {type(value).__name__}") from None
    if not 0 <= i < INDEX_LIMIT:
        raise MessageError(f"{what} = {i} is outside [0, 2**31)")
    return i


def check_run(run: object, what: str = "run") -> str:
    """A run or executor name: 1-64 characters of [A-Za-z0-9_-]."""
    if not isinstance(run, str) or not _RUN_RE.match(run):
        raise MessageError(f"{what} {run!r} is not 1-64 characters of [A-Za-z0-9_-]")
    return run


def format_id(run: str, iteration: int, rollout: int) -> str:
    """``"<run>/<iteration>/<rollout>"`` after validating each part."""
    return f"{check_run(run)}/{check_index(iteration, 'iteration')}/{check_index(rollout, 'rollout')}"


def parse_id(text: str) -> tuple[str, int, int]:
    """Inverse of :func:`format_id`: ``(run, iteration, rollout)``; MessageError if malformed."""
    m = _ID_RE.match(text) if isinstance(text, str) else None
    if m is None:
        raise MessageError(
            f"id {text!r} is not '<run>/<iteration>/<rollout>' "
            "(run 1-64 chars of [A-Za-z0-9_-], canonical non-negative integers)"
        )
    iteration, rollout = int(m.group(2)), int(m.group(3))
    if iteration >= INDEX_LIMIT or rollout >= INDEX_LIMIT:
        raise MessageError(f"id {text!r}: iteration and rollout must be below 2**31")
    return m.group(1), iteration, rollout

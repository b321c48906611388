"""The schema of a task's fields: :class:`TaskField` (a parameter and what the task does with it),
the task kinds, and :class:`TaskError` (a task definition that cannot be used).  ``task.py`` builds its
one table, ``TASK_FIELDS``, from these; modules of one group of fields (``pose_goals.py``) declare
theirs here too, so nothing below ``task.py`` imports it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pi2_msgs_py.params import ParamSpec

__all__ = ["TASK_KINDS", "TaskField", "TaskError", "task_field"]

TASK_KINDS = ("discrete", "rhythmic")
_BOTH = TASK_KINDS  # a field both kinds take


@dataclass(frozen=True)
class TaskField(ParamSpec):
    """One task field ``task.<name>``: a parameter (type, default when not given (None: unset),
    description and the range of its ROS parameter) and what the task does with it: the kinds
    that take it, the value a node declares when no params file sets it (``ros_default``: the
    discrete 3-D task), ``required`` (a task or its cost cannot do without it) and ``cost_field``
    (read by a cost, allowed only when the task's cost lists it in its ``TASK_FIELDS``)."""

    kinds: tuple[str, ...] = _BOTH
    ros_default: Any = None
    required: bool = False
    cost_field: bool = False


def task_field(
    name, type_, description, kinds=_BOTH, default=None, ros_default=..., low=None, high=None, **kw
) -> TaskField:
    """A :class:`TaskField`; ``ros_default`` (unless given) is ``default``."""
    ros = default if ros_default is ... else ros_default
    return TaskField(name, type_, default, description, low, high, kinds=kinds, ros_default=ros, **kw)


class TaskError(ValueError):
    """A task definition that cannot be used; the message names the field."""

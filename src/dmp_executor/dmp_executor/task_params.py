"""The task as ROS 2 parameters (``task.*``), declared with descriptors by every node that needs
it, from the one table of task fields (:data:`dmp_executor.task.TASK_FIELDS`) and the cost's own
parameter schema (``task.cost_params.*``, :mod:`dmp_executor.cost_plugins`).  Defaults are the
paper's discrete 3-D task (config/discrete_3d.yaml) for the discrete fields and the rhythmic 3-D
task for the rhythmic ones; ``--params-file config/<task>.yaml`` sets them all.  Only the fields
of ``task.kind`` and of its cost are used; a ``task.*`` value that no field or cost parameter
takes is refused (rclpy would ignore it silently).
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter

from pi2_msgs_py.params import GivenParameters
from pi2_msgs_py.ros_io import StartupError, declare

from .cost_plugins import cost_params
from .task import TASK_FIELDS, TASK_KINDS, Task, TaskError, allowed_fields, resolve_task_cost, robot_model_base

__all__ = ["declare_task", "parameter_type"]

_ARRAY_TYPES = {
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "string_array": Parameter.Type.STRING_ARRAY,
    "string": Parameter.Type.STRING,
    "double": Parameter.Type.DOUBLE,
    "integer": Parameter.Type.INTEGER,
    "bool": Parameter.Type.BOOL,
}


def parameter_type(type_) -> Parameter.Type:
    """The ROS parameter type of a task field's or cost parameter's type (``ParamSpec.type``)."""
    return _ARRAY_TYPES[type_]


def _value(value):
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


def declare_task(node: Node, given: GivenParameters | None = None) -> Task:
    """Declare every ``task.*`` parameter on ``node`` with the values ``given`` (its command line) and
    build the task (the cost is imported and dry-evaluated); StartupError if anything is invalid."""
    given = GivenParameters() if given is None else given
    kind = declare(node, "task.kind", "discrete", "discrete or rhythmic", choices=TASK_KINDS, given=given)
    fields: dict = {"kind": kind}
    declared = {"task.kind"}
    for spec in TASK_FIELDS:
        value = declare(
            node,
            f"task.{spec.name}",
            spec.ros_default,
            spec.description,
            low=spec.low,
            high=spec.high,
            type_=parameter_type(spec.type) if spec.ros_default is None else None,
            given=given,
        )
        declared.add(f"task.{spec.name}")
        if value is not None:
            fields[spec.name] = _value(value)
    try:
        cost_name, cost_cls = resolve_task_cost(kind, fields.get("cost"))
    except TaskError as exc:
        raise StartupError(str(exc)) from None
    allowed = allowed_fields(kind, cost_cls)
    fields = {k: v for k, v in fields.items() if k == "kind" or k in allowed}
    for p in cost_params(cost_cls):
        name = f"task.cost_params.{p.name}"
        value = declare(
            node,
            name,
            p.default,
            f"cost {cost_name}: {p.description}",
            low=p.low,
            high=p.high,
            type_=parameter_type(p.type) if p.default is None else None,
            given=given,
        )
        declared.add(name)
        if value is not None:
            fields[f"cost_params.{p.name}"] = _value(value)
    stray = sorted(n for n in given.values if n.startswith("task.") and n not in declared)
    if stray:
        takes = ", ".join(f"task.cost_params.{p.name}" for p in cost_params(cost_cls)) or "none"
        raise StartupError(
            f"parameter(s) {', '.join(stray)} are not task fields of a {kind} task with cost "
            f"{cost_name!r} (its cost parameters: {takes})"
        )
    # a relative task.robot_model is relative to the params file that sets it, as for the launcher
    files = [a for prev, a in zip(sys.argv, sys.argv[1:]) if prev == "--params-file"]
    try:
        return Task.from_params(fields, base_dir=robot_model_base(files, fields.get("robot_model")))
    except TaskError as exc:
        raise StartupError(str(exc)) from None

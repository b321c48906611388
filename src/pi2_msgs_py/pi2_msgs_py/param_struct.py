"""A node's parameters as one typed value: a frozen dataclass made from the node's table (the role
``generate_parameter_library`` plays for ros2_controllers; no rclpy at import).

:func:`param_struct` turns a table (name → :class:`~pi2_msgs_py.params.ParamSpec`, declared once,
beside the node) into a frozen dataclass whose fields are the parameters, each carrying its spec as
field metadata (``dataclasses.fields(S)[i].metadata["spec"]``).  A struct is made

- by a node: ``S.declare(node, given)`` declares every parameter (read-only, with its descriptor,
  the value checked against the spec: :func:`pi2_msgs_py.ros_io.declare_spec`) and returns the struct;
  ``S.from_node(node)`` reads a node's declared values back;
- by a launcher: ``S.from_given({...})`` checks the values it sets (ParamError naming the parameter, the
  value and what is allowed; an unknown name with the nearest known one) and ``s.to_ros_args()`` gives
  them to the node's process as ``-p NAME:=VALUE`` (the values set, nothing else: the params files the
  node also gets keep their say over every other parameter).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import yaml

from .params import GivenParameters, ParamError, ParamSpec, check_value, unknown_message, yaml_number

__all__ = ["ParamStruct", "param_struct", "ros_value_text"]

_PY_TYPES = {
    "bool": bool,
    "integer": int,
    "double": float,
    "string": str,
    "double_array": list,
    "string_array": list,
}


def ros_value_text(value: Any) -> str:
    """``value`` written as a ``-p NAME:=VALUE`` value that ROS (YAML) reads back as the same value:
    ``true``, ``5``, ``0.1``, ``1.0e-5`` (YAML 1.1 reads ``1e-05`` as text), ``[0.1, 0.2]``, ``'123'``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return yaml_number(value) if "e" in text else text
    if isinstance(value, str):
        return value if _reads_as(value) == value and "," not in value else _quoted(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value_text(v) for v in value) + "]"
    raise TypeError(f"no ROS parameter value for {value!r}")


def _reads_as(text: str) -> Any:
    try:
        return yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None


def _quoted(text: str) -> str:
    return yaml.safe_dump(text, default_flow_style=True, default_style="'").strip().removesuffix("...").strip()


class ParamStruct:
    """The base of every struct :func:`param_struct` makes (see the module docstring)."""

    SPECS: ClassVar[dict[str, ParamSpec]] = {}
    NODE: ClassVar[str] = ""  # the node as messages name it: 'learner (pi2_learner/learner)'

    # the names this value sets explicitly (from_given, with_values): what to_ros_args passes on
    _given: frozenset[str]

    @classmethod
    def defaults(cls) -> ParamStruct:
        """Every parameter at its default (None: unset), none given."""
        return cls._make({n: s.default for n, s in cls.SPECS.items()}, frozenset())

    @classmethod
    def _make(cls, values: Mapping[str, Any], given: frozenset[str]) -> Any:
        made = cls(**values)
        object.__setattr__(made, "_given", given)
        return made

    @classmethod
    def from_given(cls, values: Mapping[str, Any], *, convert: bool = False, where: str | None = None) -> Any:
        """The struct with ``values`` set (checked against the specs as ROS gives values, or as Python
        gives them with ``convert``), the other parameters at their defaults; ParamError for a value
        not allowed or a name the node does not declare (``where``: the node, default ``NODE``)."""
        out = {n: s.default for n, s in cls.SPECS.items()}
        for name, value in values.items():
            spec = cls.SPECS.get(name)
            if spec is None:
                raise ParamError(unknown_message(name, where or cls.NODE or cls.__name__, cls.SPECS))
            out[name] = check_value(spec, value, convert=convert)
        return cls._make(out, frozenset(values))

    def with_values(self, **values: Any) -> Any:
        """This struct with ``values`` set too (checked as :meth:`from_given` does)."""
        current = {n: getattr(self, n) for n in self.SPECS if n in self._given}
        return self.from_given({**current, **values})

    @classmethod
    def declare(cls, node: Any, given: GivenParameters | None = None) -> Any:
        """Declare every parameter on ``node`` (rclpy) with the values ``given`` (the node's command line);
        the declared values as the struct (StartupError naming a refused parameter)."""
        from .ros_io import declare_spec  # rclpy: only in a node

        values = {name: _plain(declare_spec(node, spec, given)) for name, spec in cls.SPECS.items()}
        return cls._make(values, frozenset(n for n in cls.SPECS if given is not None and n in given.values))

    @classmethod
    def from_node(cls, node: Any) -> Any:
        """The values ``node`` declared (after :meth:`declare`)."""
        values = {name: _plain(node.get_parameter(name).value) for name in cls.SPECS}
        return cls._make(values, frozenset())

    @property
    def given_names(self) -> frozenset[str]:
        return self._given

    def as_dict(self) -> dict[str, Any]:
        """Every parameter's value by name, in table order."""
        return {n: getattr(self, n) for n in self.SPECS}

    def to_ros_args(self) -> list[str]:
        """``-p NAME:=VALUE`` for every parameter this value sets (:meth:`from_given`), in table order."""
        out: list[str] = []
        for name in self.SPECS:
            if name in self._given and getattr(self, name) is not None:
                out += ["-p", f"{name}:={ros_value_text(getattr(self, name))}"]
        return out


def _plain(value: Any) -> Any:
    """A declared value as plain Python (rclpy gives a double array as ``array.array``)."""
    if value is not None and not isinstance(value, (bool, int, float, str, list)):
        try:
            return list(value)
        except TypeError:
            return value
    return value


def param_struct(name: str, specs: Mapping[str, ParamSpec], *, node: str = "", doc: str = "") -> type:
    """A frozen dataclass ``name`` (a :class:`ParamStruct`) with one field per spec of ``specs``: typed
    by the spec, defaulting to its default, its spec in the field's metadata."""
    fields = []
    for pname, spec in specs.items():
        if not pname.isidentifier():
            raise ValueError(f"param_struct {name}: {pname!r} is not a field name")
        kind = _PY_TYPES[spec.type]
        default = spec.default
        if isinstance(default, (list, dict, set)):
            f = dataclasses.field(default_factory=lambda d=default: list(d), metadata={"spec": spec})
        else:
            f = dataclasses.field(default=default, metadata={"spec": spec})
        fields.append((pname, kind | None if default is None else kind, f))
    cls = dataclasses.make_dataclass(
        name, fields, bases=(ParamStruct,), frozen=True, eq=True, namespace={"SPECS": dict(specs), "NODE": node}
    )
    cls.__doc__ = doc or f"The parameters of the {node or name}, typed (:func:`param_struct`)."
    # a struct made by the constructor sets every field it was given
    init = cls.__init__

    def __init__(self, *args, **kwargs):
        init(self, *args, **kwargs)
        object.__setattr__(self, "_given", frozenset(kwargs))

    cls.__init__ = __init__
    return cls

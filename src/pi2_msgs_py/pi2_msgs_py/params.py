"""Node parameters as data (no rclpy): one table per node that both its ROS declarations
(:mod:`pi2_msgs_py.param_struct`: a node's struct) and the launcher's check before anything starts use,
so that a bad value gets the same message from both.

A :class:`ParamSpec` is a name, a type, a default, a description and what is allowed (an
inclusive range ``low``/``high``, ``low_open``/``high_open`` for "> low"/"< high", or ``choices``).  Values come as ROS
gives them: ``-p name:=value`` is read as YAML (``5`` an integer, ``5.0`` a double, ``[1, 2]`` a
list), and an integer is accepted for a double parameter (``-p lambda_init:=100``).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ParamSpec",
    "ParamError",
    "check_value",
    "positive",
    "integer_at_least",
    "PYTHON_TYPES",
    "parse_value",
    "parse_assignment",
    "nearest",
    "unknown_message",
    "read_params_files",
    "CommandLine",
    "GivenParameters",
    "ROS_OWN_PARAMS",
    "TYPES",
    "RUN_ID_PATTERN",
    "RUN_ID_TEXT",
]

RUN_ID_PATTERN = r"[A-Za-z0-9_-]{0,64}"  # run and executor ids (pi2_msgs_py.ids', or empty for the default)
RUN_ID_TEXT = "1-64 characters of [A-Za-z0-9_-] (or empty: the default)"
TYPES = ("bool", "integer", "double", "string", "double_array", "string_array")


class ParamError(ValueError):
    """A parameter value or name that is not allowed; the message names the parameter, the value
    and what is allowed."""


#: Python types accepted for ``ParamSpec.type`` (a cost plug-in's ``ParamSpec("w", float, …)``), and
#: ``"names"`` for a list of strings
PYTHON_TYPES = {
    bool: "bool",
    int: "integer",
    float: "double",
    str: "string",
    list: "double_array",
    "names": "string_array",
}
_WORDS = {
    "bool": "true or false",
    "integer": "an integer",
    "double": "a number",
    "string": "a string",
    "double_array": "a list of numbers",
    "string_array": "a list of strings",
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter, option or field: a node's ROS parameter, a learner option, a task field or a
    cost plug-in's parameter (the one schema type of the workspace; :func:`check_value` its checker)."""

    name: str
    type: str  # one of TYPES (a Python type of PYTHON_TYPES is accepted and stored as its name)
    default: Any  # None: no default (the parameter is unset unless given)
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # "> low" rather than ">= low"
    high_open: bool = False  # "< high" rather than "<= high"
    choices: tuple[str, ...] | None = None
    pattern: str | None = None  # a string parameter: a regular expression it must match in full
    pattern_text: str = ""  # what ``pattern`` allows, in words
    finite: bool = False  # numbers (and list entries) must be finite (no inf, no NaN)

    def __post_init__(self) -> None:
        if not isinstance(self.type, str) or self.type not in TYPES:
            if self.type in PYTHON_TYPES:
                object.__setattr__(self, "type", PYTHON_TYPES[self.type])
            else:
                raise ValueError(f"ParamSpec {self.name!r}: type must be one of {', '.join(TYPES)}")

    @property
    def kind(self) -> str:
        """The type in words: 'an integer', 'a list of numbers'."""
        return _WORDS[self.type]

    def allowed(self) -> str:
        """What is allowed, in words: 'an integer in [2, 1000000]', 'a number > 0', 'one of a, b'."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        if self.pattern:
            return self.pattern_text or f"a string matching {self.pattern}"
        what = self.kind
        if self.type not in ("integer", "double"):
            return what
        lo, hi, big = self.low, self.high, 1e15
        if lo is not None and hi is not None and abs(hi) < big:
            return f"{what} in {'(' if self.low_open else '['}{_num(lo)}, {_num(hi)}{')' if self.high_open else ']'}"
        if lo is not None:
            return f"{what} {'>' if self.low_open else '>='} {_num(lo)}"
        if hi is not None and abs(hi) < big:
            return f"{what} {'<' if self.high_open else '<='} {_num(hi)}"
        return what


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _fail(spec: ParamSpec, value: Any, reason: str = "type") -> ParamError:
    """The message of a refused ROS parameter value (every ``reason`` alike); a misspelt choice gets
    the nearest one ("did you mean 'pibb-cma'?")."""
    near = nearest(value.lower(), spec.choices) if spec.choices and isinstance(value, str) else None
    hint = f" (did you mean {near!r}?)" if near else _number_as_text(spec, value)
    return ParamError(f"parameter {spec.name!r} must be {spec.allowed()}; got {value!r}{hint}")


def yaml_number(x: float) -> str:
    """``x`` written so that YAML 1.1 (PyYAML, ROS's params files) reads a float: 1e4 → ``1.0e+4``."""
    mantissa, exponent = np.format_float_scientific(float(x), unique=True, trim="0").split("e")
    return f"{mantissa}e{int(exponent):+d}"


def _number_as_text(spec: ParamSpec, value: Any) -> str:
    """For a number the YAML file gave as text (``1e4``: YAML 1.1 wants a dot and a signed exponent):
    how to write it; else ""."""
    if spec.type not in ("double", "integer", "double_array"):
        return ""
    texts = value if isinstance(value, (list, tuple)) else [value]
    for text in texts:
        if isinstance(text, str):
            try:
                x = float(text)
            except ValueError:
                continue
            return f" (YAML reads {text} as a string, not a number: write {yaml_number(x)})"
    return ""


class _Refused(Exception):
    """Raised inside :func:`check_value`: why the value is refused ("type", "finite" or "range")."""

    def __init__(self, reason: str = "type") -> None:
        self.reason = reason


def _as_ros(spec: ParamSpec, value: Any) -> Any:
    """``value`` as ROS gives it (YAML types, no conversion but integer → double)."""
    t = spec.type
    if t == "bool":
        if not isinstance(value, bool):
            raise _Refused
        return value
    if t == "string":
        return _string(spec, value)
    if t in ("double_array", "string_array"):
        items = list(value) if isinstance(value, (list, tuple)) else None
        if items is None:
            raise _Refused
        if t == "string_array":
            if not all(isinstance(v, str) for v in items):
                raise _Refused
            return items
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            raise _Refused
        floats = [float(v) for v in items]
        if spec.finite and not all(math.isfinite(v) for v in floats):
            raise _Refused("finite")
        return floats
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Refused
    if t == "integer":
        if not isinstance(value, int):
            raise _Refused
        return value
    value = float(value)
    if math.isnan(value):
        raise _Refused
    if spec.finite and math.isinf(value):
        raise _Refused("finite")
    return value


def _converted(spec: ParamSpec, value: Any) -> Any:
    """``value`` converted from what Python code or a YAML file gives (numpy arrays and scalars,
    5.0 for an integer, a tuple for a list)."""
    t = spec.type
    try:
        if t == "double_array":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise _Refused
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 1:
                raise _Refused
            if spec.finite and not np.all(np.isfinite(arr)):
                raise _Refused("finite")
            return arr.tolist()
        if t == "string_array":
            if isinstance(value, (str, bytes)) or not all(isinstance(v, str) for v in value):
                raise _Refused
            return list(value)
        if t == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise _Refused
            return bool(value)
        if t == "string":
            return _string(spec, value)
        if isinstance(value, (bool, str)):
            raise _Refused
        if t == "integer":
            if int(value) != value:
                raise _Refused
            v = int(value)
        else:
            v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise _Refused from None
    if spec.finite and not np.isfinite(v):
        raise _Refused("finite")
    return v


def _string(spec: ParamSpec, value: Any) -> str:
    if not isinstance(value, str):
        raise _Refused
    if spec.choices and value not in spec.choices:
        raise _Refused
    if spec.pattern and not re.fullmatch(spec.pattern, value):
        raise _Refused
    return value


def check_value(
    spec: ParamSpec,
    value: Any,
    *,
    convert: bool = False,
    ranges: bool = True,
    fail: Callable[[ParamSpec, Any, str], Exception] = _fail,
) -> Any:
    """``value`` as the parameter's type, or the exception ``fail(spec, value, reason)`` (default:
    :class:`ParamError` naming the parameter, the value and what is allowed), ``reason`` being
    "type", "finite" (``spec.finite``) or "range" (``low``/``high``, checked unless ``ranges`` is
    False).  As ROS gives values by default (None: unset; an integer becomes a float for a double);
    ``convert``: as Python or a YAML file gives them (a numpy array for a list, 5.0 for an integer)."""
    if value is None and not convert:
        return None
    try:
        v = _converted(spec, value) if convert else _as_ros(spec, value)
        if ranges and spec.type in ("integer", "double"):
            if spec.low is not None and (v < spec.low or (spec.low_open and v == spec.low)):
                raise _Refused("range")
            if spec.high is not None and (v > spec.high or (spec.high_open and v == spec.high)):
                raise _Refused("range")
    except _Refused as refused:
        raise fail(spec, value, refused.reason) from None
    return v


def _plain(spec: ParamSpec, value: Any, reason: str) -> ValueError:
    what = spec.allowed()
    if reason != "type" and spec.finite:
        what = what.replace("a number", "a finite number", 1)
    return ValueError(f"{spec.name} must be {what}, got {value!r}{_number_as_text(spec, value)}")


def positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0 (λ_init, h, a duration); ValueError '<name> must be a number
    > 0' (not a number) or '… a finite number > 0' (inf, NaN, ≤ 0), naming the value."""
    spec = ParamSpec(name, "double", None, "", 0.0, None, low_open=True, finite=True)
    return check_value(spec, value, convert=True, fail=_plain)


def integer_at_least(name: str, value: Any, low: int) -> int:
    """``value`` as an int >= ``low`` (5.0 is 5); ValueError '<name> must be an integer >= <low>'."""
    return check_value(ParamSpec(name, "integer", None, "", low), value, convert=True, fail=_plain)


def parse_value(text: str) -> Any:
    """A command-line value as ROS reads it (YAML): ``5`` → 5, ``5.0`` → 5.0, ``true``, ``[1, 2]``;
    else the text itself."""
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return text if value is None or isinstance(value, dict) else value


def parse_assignment(arg: str) -> tuple[str, Any]:
    """``name:=value`` → (name, value); ParamError if there is no ``:=``."""
    name, sep, text = arg.partition(":=")
    if not sep or not name:
        raise ParamError(f"a parameter is given as NAME:=VALUE; got {arg!r}")
    return name, parse_value(text)


def nearest(name: str, known: Iterable[str]) -> str | None:
    """The known name closest to ``name`` (difflib), if any is close."""
    match = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return match[0] if match else None


def unknown_message(name: str, node: str, known: Iterable[str]) -> str:
    """'unknown parameter 'lamda_init' of the learner; did you mean 'lambda_init'?'."""
    near = nearest(name, known)
    hint = f"; did you mean {near!r}?" if near else f"; its parameters are {', '.join(sorted(known))}"
    return f"unknown parameter {name!r} of the {node}{hint}"


def flatten(prefix: str, value: Any, out: dict) -> None:
    """Nested mappings into ``out`` with dotted names (``task: {kind: …}`` → ``task.kind``)."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def params_file_sections(path: str | Path) -> list[tuple[str, Mapping[str, Any]]]:
    """The (node key, ``ros__parameters``) sections of a ROS 2 params file, in file order;
    ParamError naming the file when it is missing, unreadable or not a params file."""
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamError(f"params file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamError(f"params file {str(path)!r} cannot be read: {exc}") from None
    except yaml.YAMLError as exc:
        raise ParamError(f"params file {str(path)!r} is not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping):
        raise ParamError(f"params file {str(path)!r} must map node names to 'ros__parameters'")
    sections = []
    for key, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParamError(f"params file {str(path)!r}: section {key!r} has no 'ros__parameters'")
        sections.append((str(key), section["ros__parameters"]))
    return sections


def read_params_files(paths: Sequence[str | Path], node: str) -> dict[str, Any]:
    """The parameters ROS 2 gives node ``node`` from these params files (``/**`` and ``node``
    or ``/node`` sections, later files win), flattened to dotted names; ParamError naming the file."""
    out: dict[str, Any] = {}
    for path in paths:
        for key, params in params_file_sections(path):
            if key in ("/**", node, f"/{node}") or key.endswith(f"/{node}"):
                flatten("", params, out)
    return out


ROS_OWN_PARAMS = ("use_sim_time", "start_type_description_service")  # declared by rclpy for every node


def _section_for(key: str, node: str) -> str | None:
    """'all' for a ``/**`` section, 'node' for a section of node ``node`` (``node``, ``/node``,
    ``/ns/node``), None for another node's."""
    if key == "/**":
        return "all"
    if key in (node, f"/{node}") or key.endswith(f"/{node}"):
        return "node"
    return None


@dataclass(frozen=True)
class CommandLine:
    """What a node process was given in its ``--ros-args`` (read once, by the project's parser, as
    ROS 2 reads it): the params files and the ``-p NAME:=VALUE`` assignments in their order, and
    the node name of a ``-r __node:=NAME`` remap.  Remaps (``-r``) are otherwise skipped."""

    items: tuple[tuple[str, Any], ...] = ()  # ("file", path) or ("param", (name, value)), in order
    node_name: str | None = None

    @classmethod
    def parse(cls, args: Sequence[str], *, ros_args_only: bool = False) -> CommandLine:
        """The ``--ros-args`` of a process's ``argv`` (up to ``--``); ``ros_args_only``: ``args`` is
        a ``--ros-args`` list itself (a launcher's :class:`NodeSpec`).  ParamError for a ``-p``
        without ``:=``."""
        items: list[tuple[str, Any]] = []
        node_name = None
        in_ros = ros_args_only
        it = iter(args)
        for a in it:
            if a == "--ros-args":
                in_ros = True
            elif a == "--":
                in_ros = ros_args_only
            elif not in_ros:
                continue
            elif a == "--params-file":
                items.append(("file", next(it, "")))
            elif a in ("-p", "--param"):
                items.append(("param", parse_assignment(next(it, ""))))
            elif a in ("-r", "--remap"):
                rule = next(it, "")
                if rule.startswith(("__node:=", "__name:=")):
                    node_name = rule.partition(":=")[2]
        return cls(tuple(items), node_name)

    @property
    def params_files(self) -> list[str]:
        return [v for kind, v in self.items if kind == "file"]

    @property
    def assignments(self) -> list[tuple[str, Any]]:
        return [v for kind, v in self.items if kind == "param"]

    def given(self, node: str) -> GivenParameters:
        """The parameters node ``node`` gets (params-file sections ``/**`` and the node's, and every
        ``-p``; a later one wins); ParamError naming a params file that cannot be read."""
        values: dict[str, Any] = {}
        specific: dict[str, str] = {}
        assigned: set[str] = set()
        for kind, value in self.items:
            if kind == "param":
                name, v = value
                values[name] = v
                assigned.add(name)
                continue
            for key, params in params_file_sections(value):
                which = _section_for(key, node)
                if which is not None:
                    section: dict[str, Any] = {}
                    flatten("", params, section)
                    values.update(section)
                    if which == "node":
                        specific.update(dict.fromkeys(section, value))
        return GivenParameters(values, frozenset(assigned), specific)


@dataclass
class GivenParameters:
    """The values a node was given, by name; which came from ``-p`` (``assigned``) and which from a
    params-file section of this node itself (``specific``: name → file), which must be the node's
    own.  ``declared`` collects the names the node declared (:meth:`get`)."""

    values: dict[str, Any] = field(default_factory=dict)
    assigned: frozenset[str] = frozenset()
    specific: Mapping[str, str] = field(default_factory=dict)
    declared: set[str] = field(default_factory=set)

    def get(self, name: str) -> Any:
        """The value given for parameter ``name`` (None if none), which is now declared."""
        self.declared.add(name)
        return self.values.get(name)

    def refuse_unknown(self, where: str) -> None:
        """ParamError in the launcher's words (:func:`unknown_message`) for a ``-p`` name, or a name
        of the node's own params-file section, that the node did not declare; ``where`` names the
        node as the launcher does ('learner (pi2_learner/learner)')."""
        known = self.declared | set(ROS_OWN_PARAMS)
        listed = sorted(n for n in self.declared if not n.startswith("task."))
        if any(n.startswith("task.") for n in self.declared):
            listed.append("task.<field>")
        for name in sorted(self.assigned - known):
            raise ParamError(unknown_message(name, where, listed))
        for name, path in sorted(self.specific.items()):
            if name not in known:
                raise ParamError(f"params file {path}: {unknown_message(name, where, listed)}")

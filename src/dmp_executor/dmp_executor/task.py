"""A learning task: a DMP and a per-step cost, built from plain parameters (the config files).

A task file in ``config/`` is a ROS 2 parameters file, so the same file serves the in-process
runner and ``--params-file`` of the nodes::

    /**:
      ros__parameters:
        task:
          name: discrete_2d
          kind: discrete            # discrete: eq. (1) | rhythmic: eq. (2)
          joint_names: [x, y]
          start: [0.0, 0.0]         # discrete: y0, g, q_v, t_v
          goal: [1.0, 1.0]
          via_point: [0.5, 0.2]
          via_time: 0.3
          # rhythmic instead: baseline (g), amplitude (A), amplitude_scale (r, default 1)
          n_kernels: 10             # D, optional: n_steps (N) 100, duration (s) 1.0,
                                    # q_e 1000, r_e 1, penalty 1e10, substeps 10
        lambda_init: 100.0          # learner parameters may sit beside the task

``Task.to_params()`` gives the flat ``task.*`` fields back, so a recording can rebuild its task.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .amplitude_cost import AmplitudeCost
from .discrete_dmp import DiscreteDmp
from .joint_limits import LIMIT_FIELDS, JointLimits
from .rhythmic_dmp import RhythmicDmp
from .transformation_system import Rollouts, TransformationSystem
from .via_point_cost import ViaPointCost

__all__ = ["Task", "TaskError", "load_task", "learner_params", "read_params_file", "TASK_KINDS", "LEARNER_PARAMS"]

TASK_KINDS = ("discrete", "rhythmic")
_COMMON = {"name": str, "kind": str, "joint_names": list, "n_kernels": int, "n_steps": int,
           "duration": float, "q_e": float, "r_e": float, "penalty": float, "substeps": int,
           **{name: list for name in LIMIT_FIELDS}}
_FIELDS = {
    "discrete": {"start": list, "goal": list, "via_point": list, "via_time": float},
    "rhythmic": {"baseline": list, "amplitude": list, "amplitude_scale": list},
}
_REQUIRED = {"discrete": ("start", "goal", "via_point", "via_time"),
             "rhythmic": ("baseline", "amplitude")}
_DEFAULTS = {"n_kernels": 10, "n_steps": 100, "duration": 1.0, "q_e": 1000.0, "r_e": 1.0,
             "penalty": 1e10, "substeps": 10}


class TaskError(ValueError):
    """A task definition that cannot be used; the message names the field."""


def _flatten(prefix: str, value: Any, out: dict) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The ``ros__parameters`` of a ROS 2 params file, flattened to dotted names.

    All node sections are merged in file order (``/**`` and named nodes alike).
    """
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise TaskError(f"params file {str(path)!r} does not exist") from None
    except yaml.YAMLError as exc:
        raise TaskError(f"params file {str(path)!r} is not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping):
        raise TaskError(f"params file {str(path)!r} must map node names to 'ros__parameters'")
    flat: dict[str, Any] = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise TaskError(f"params file {str(path)!r}: section {node!r} has no 'ros__parameters'")
        _flatten("", section["ros__parameters"], flat)
    return flat


@dataclass
class Task:
    """A DMP (``dmp``) and its cost (``cost``); ``evaluate`` turns θ samples into (K, N) costs."""

    name: str
    kind: str
    joint_names: tuple[str, ...]
    dmp: TransformationSystem
    cost: ViaPointCost | AmplitudeCost
    params: dict[str, Any] = field(default_factory=dict)
    limits: JointLimits | None = None  # the joint limits (task.position_min …); None: unbounded

    @property
    def n_params(self) -> int:
        return self.dmp.n_params

    @property
    def n_steps(self) -> int:
        return self.dmp.n_steps

    def evaluate(self, theta) -> tuple[Rollouts, np.ndarray]:
        """Integrate K rollouts (θ of shape (K, P) or (K, N, P)) and give their (K, N) costs."""
        r = self.dmp.rollouts(theta)
        return r, self.cost(r, theta)

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """How well one movement (N, J) meets the task: via-point distance or amplitude limits."""
        p = np.asarray(positions, dtype=float)[None]
        if self.kind == "discrete":
            return {"via_point_distance": float(self.cost.via_point_distance(p)[0])}
        return {"limit_violation": float(self.cost.limit_violation(p)[0]),
                "extremum_error": float(self.cost.extremum_error(p)[0])}

    def to_params(self) -> dict[str, Any]:
        """The flat ``task.*`` fields that rebuild this task with :meth:`from_params`."""
        return {f"task.{k}": v for k, v in self.params.items()}

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "Task":
        """Build from flat ``task.*`` parameters (or a mapping of the fields without the prefix)."""
        fields = {k[5:]: v for k, v in params.items() if k.startswith("task.")}
        if not fields:
            fields = dict(params)
        kind = fields.get("kind")
        if kind not in TASK_KINDS:
            raise TaskError(f"task.kind must be one of {', '.join(TASK_KINDS)}; got {kind!r}")
        allowed = {**_COMMON, **_FIELDS[kind]}
        unknown = sorted(set(fields) - set(allowed))
        if unknown:
            raise TaskError(f"unknown task field(s) {', '.join('task.' + u for u in unknown)} for a "
                            f"{kind} task; allowed: {', '.join('task.' + a for a in sorted(allowed))}")
        missing = [f for f in _REQUIRED[kind] if _empty(fields.get(f))]
        if missing:
            raise TaskError(f"missing task field(s) {', '.join('task.' + m for m in missing)} for a {kind} task")
        f = {**_DEFAULTS, **{k: v for k, v in fields.items() if not _empty(v)}}
        try:
            for name, typ in allowed.items():  # types first, so that errors name the field
                if name in f and name != "joint_names":
                    f[name] = _typed(name, f[name], typ)
            n_dofs = len(f["start" if kind == "discrete" else "baseline"])
            for name in ("goal", "via_point") if kind == "discrete" else ("amplitude", "amplitude_scale"):
                if name in f and len(f[name]) != n_dofs:
                    first = "start" if kind == "discrete" else "baseline"
                    raise TaskError(f"task.{name} must have {n_dofs} values (one per DOF, as many as "
                                    f"task.{first}), got {len(f[name])}: {f[name]}")
            names = tuple(str(n) for n in f.get("joint_names") or [f"joint_{j}" for j in range(n_dofs)])
            if len(names) != n_dofs:
                raise TaskError(f"task.joint_names must have {n_dofs} names (one per DOF), got {list(names)}")
            limits = JointLimits.from_fields(n_dofs, f)
            common = dict(n_kernels=f["n_kernels"], n_steps=f["n_steps"], duration=f["duration"],
                          substeps=f["substeps"])
            weights = dict(q_e=f["q_e"], r_e=f["r_e"], penalty=f["penalty"], n_dofs=n_dofs)
            if kind == "discrete":
                dmp = DiscreteDmp(start=f["start"], goal=f["goal"], **common)
                cost = ViaPointCost(via_point=f["via_point"], via_time=f["via_time"], times=dmp.times, **weights)
            else:
                dmp = RhythmicDmp(goal=f["baseline"], amplitude_scale=f.get("amplitude_scale"), **common)
                cost = AmplitudeCost(baseline=f["baseline"], amplitude=f["amplitude"],
                                     phases=dmp.phase(dmp.times), **weights)
        except TaskError:
            raise
        except (ValueError, TypeError) as exc:
            raise TaskError(f"task {fields.get('name', '?')!r}: {exc}") from None
        canon = {k: (list(map(float, v)) if isinstance(v, (list, tuple, np.ndarray)) and k != "joint_names" else v)
                 for k, v in f.items()}
        canon["joint_names"] = list(names)
        canon.setdefault("name", f"{kind}_{n_dofs}d")
        return cls(name=canon["name"], kind=kind, joint_names=names, dmp=dmp, cost=cost, params=canon,
                   limits=limits)


def _empty(value: Any) -> bool:
    """None, "" or an empty sequence/array (a field that was not given)."""
    if value is None or (isinstance(value, str) and value == ""):
        return True
    return hasattr(value, "__len__") and not isinstance(value, str) and len(value) == 0


def _typed(name: str, value: Any, typ: type) -> Any:
    """``value`` as ``typ`` (a list of floats for list fields); TaskError naming task.<name> if not."""
    try:
        if typ is list:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise TypeError
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 1:
                raise TypeError
            return arr.tolist()
        if typ is int:
            if isinstance(value, bool) or int(value) != value:
                raise TypeError
            return int(value)
        if typ is float:
            if isinstance(value, (bool, str)):
                raise TypeError
            return float(value)
        if not isinstance(value, str):
            raise TypeError
        return value
    except (TypeError, ValueError):
        kinds = {list: "a list of numbers", int: "an integer", float: "a number", str: "a string"}
        raise TaskError(f"task.{name} must be {kinds[typ]}, got {value!r}") from None


def load_task(path: str | Path) -> Task:
    """Read a task from a ``config/*.yaml`` params file."""
    return Task.from_params(read_params_file(path))


LEARNER_PARAMS = ("lambda_init", "h", "decay", "eigenvalue_floor", "eigenvalue_floor_relative", "n_rollouts")


def learner_params(path: str | Path) -> dict[str, Any]:
    """The learner parameters a task file sets beside its task (``lambda_init``, ``eigenvalue_floor``…)."""
    flat = read_params_file(path)
    return {k: flat[k] for k in LEARNER_PARAMS if k in flat}

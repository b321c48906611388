"""Cost plug-ins: how a task names its cost, and the contract every cost keeps.

A task file names its cost with ``task.cost``: a registered name (an entry point of the group
``dmp_executor.costs``: ``via_point`` is the paper's eq. (1), ``amplitude`` eq. (2), ``terms``
the composable terms of :mod:`dmp_executor.weighted_terms`) or an importable path
``package.module:Class``.  Its parameters are ``task.cost_params.<name>`` (ROS parameters, so
``--params-file`` and ``-p`` set them).  Without ``task.cost`` a discrete task has eq. (1) and a
rhythmic one eq. (2), as before.

The contract of a cost (a class):

- ``PARAMS``: a tuple of :class:`CostParam`, its parameter schema (names, types, defaults,
  descriptions, ranges).  Nodes declare exactly these as ``task.cost_params.*``; a parameter it
  does not declare is refused.  ``TASK_FIELDS``: task fields it reads (the paper's costs read
  ``task.via_point``… as before); these are required.  ``KINDS``: the task kinds it is for
  (default both).
- Construction, once per node: ``Cost(context, **params)`` with a :class:`CostContext` (the
  DMP, the step times t_i = (i + 1)·T/N, J, the joint names and limits, the task fields, the robot
  description when the task names a robot model) and the
  validated parameters (a class may define ``from_task(context, **params)`` instead).
- ``cost(rollouts, theta) -> (K, N)``: ``rollouts`` (``Rollouts``: positions, velocities and
  accelerations of shape (K, N, J)) and θ ((K, P), or (K, N, P) with per-step exploration) give
  the per-step costs S of eq. (1)/(2)'s form.  Each rollout's numbers must not depend on the
  other rollouts of the batch: work elementwise over K and sum in a fixed order
  (:mod:`dmp_executor.cost_terms`); never a BLAS product over the rollouts.  Executors call it
  on simulated and on measured motion alike.
- Optional ``constraint_report(positions (N, J)) -> {name: float}`` for result files.

:func:`check_cost` is the dry evaluation every node makes at start (the noiseless rollout θ = 0,
alone and beside another): wrong shape, NaN/inf or a batch-dependent result is refused there.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

from .joint_limits import JointLimits
from .transformation_system import Rollouts, TransformationSystem

__all__ = [
    "ENTRY_POINT_GROUP",
    "CostParam",
    "CostContext",
    "CostError",
    "resolve_cost",
    "cost_params",
    "build_cost",
    "check_cost",
    "registered_costs",
]

ENTRY_POINT_GROUP = "dmp_executor.costs"
#: the built-in costs, also registered as entry points (setup.py); used when the package's metadata is absent
BUILTIN = {
    "via_point": "dmp_executor.via_point_cost:ViaPointCost",
    "amplitude": "dmp_executor.amplitude_cost:AmplitudeCost",
    "terms": "dmp_executor.weighted_terms:WeightedTerms",
}
_KINDS = {float: "a number", int: "an integer", str: "a string", bool: "true or false", list: "a list of numbers"}


class CostError(ValueError):
    """A cost that cannot be used; the message names the cost and what is wrong."""


@dataclass(frozen=True)
class CostParam:
    """One parameter of a cost: ``task.cost_params.<name>``.  ``default=None``: unset unless given
    (only for ``list``); ``low``/``high`` bound numbers (inclusive)."""

    name: str
    type: type
    default: Any
    description: str
    low: float | None = None
    high: float | None = None

    def check(self, cost: str, value: Any) -> Any:
        """``value`` as this parameter's type; CostError naming the cost and the parameter if not."""
        where = f"task.cost_params.{self.name} (cost {cost!r})"
        try:
            if self.type is list:
                if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                    raise TypeError
                arr = np.asarray(value, dtype=float)
                if arr.ndim != 1 or not np.all(np.isfinite(arr)):
                    raise TypeError
                return arr.tolist()
            if self.type is bool:
                if not isinstance(value, (bool, np.bool_)):
                    raise TypeError
                return bool(value)
            if self.type is str:
                if not isinstance(value, str):
                    raise TypeError
                return value
            if isinstance(value, (bool, str)) or (self.type is int and int(value) != value):
                raise TypeError
            v = self.type(value)
            if not np.isfinite(v):
                raise TypeError
        except (TypeError, ValueError):
            raise CostError(f"{where} must be {_KINDS[self.type]}, got {value!r}") from None
        if (self.low is not None and v < self.low) or (self.high is not None and v > self.high):
            raise CostError(
                f"{where} must lie in [{self.low if self.low is not None else '-inf'}, "
                f"{self.high if self.high is not None else 'inf'}], got {value!r}"
            )
        return v


@dataclass(frozen=True)
class CostContext:
    """What a cost is built from: the task's DMP and everything fixed over a run."""

    kind: str  # discrete | rhythmic
    dmp: TransformationSystem
    joint_names: tuple[str, ...]
    limits: JointLimits
    fields: Mapping[str, Any] = field(default_factory=dict)  # the task's fields (canonical values)
    #: the robot description (task.robot_model; robot_model.description.RobotDescription) or None:
    #: ``robot.model`` (the MjModel), ``robot.joint_names`` (= joint_names), ``robot.frame(name)``
    robot: Any = None

    @property
    def n_dofs(self) -> int:
        return self.dmp.n_dofs

    @property
    def times(self) -> np.ndarray:
        """t_i = (i + 1)·T/N, (N,): the times of the N steps the cost receives."""
        return self.dmp.times


def registered_costs() -> dict[str, str]:
    """name -> "module:Class" of every registered cost (the built-ins and the entry points)."""
    out = dict(BUILTIN)
    try:
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            out[ep.name] = ep.value
    except Exception:  # broken metadata of some other distribution: the built-ins still work
        pass
    return out


def resolve_cost(spec: str) -> type:
    """The cost class named by ``spec`` (a registered name or ``module:Class``); CostError if none."""
    if not isinstance(spec, str) or not spec.strip():
        raise CostError(
            f"task.cost must be a registered cost ({', '.join(sorted(registered_costs()))}) "
            f"or 'package.module:Class'; got {spec!r}"
        )
    spec = spec.strip()
    # a built-in name needs no scan of every installed distribution's entry points (~0.1 s)
    registry = BUILTIN if spec in BUILTIN or ":" in spec else registered_costs()
    path = registry.get(spec, spec)
    if ":" not in path:
        raise CostError(
            f"task.cost {spec!r} is neither a registered cost ({', '.join(sorted(registry))}) "
            f"nor an importable 'package.module:Class'"
        )
    module_name, _, attr = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # ImportError, and whatever the module raises while importing
        raise CostError(
            f"task.cost {spec!r}: cannot import module {module_name!r}: {type(exc).__name__}: {exc}"
        ) from None
    obj = module
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise CostError(f"task.cost {spec!r}: module {module_name!r} has no {attr!r}")
    if not callable(obj):
        raise CostError(f"task.cost {spec!r}: {attr!r} is not a class or callable")
    return obj


def cost_params(cls: type) -> tuple[CostParam, ...]:
    """The parameter schema of a cost class (its ``PARAMS``; none if it declares none)."""
    params = tuple(getattr(cls, "PARAMS", ()) or ())
    if not all(isinstance(p, CostParam) for p in params):
        raise CostError(f"cost {getattr(cls, '__name__', cls)!r}: PARAMS must be a tuple of CostParam")
    return params


def validated_params(spec: str, cls: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """``given`` (names without the ``task.cost_params.`` prefix) checked against the schema, with
    the defaults filled in; unset list parameters are left out."""
    schema = {p.name: p for p in cost_params(cls)}
    unknown = sorted(set(given) - set(schema))
    if unknown:
        takes = ", ".join(f"task.cost_params.{n}" for n in schema) or "no parameters"
        raise CostError(
            f"cost {spec!r} has no parameter(s) {', '.join('task.cost_params.' + u for u in unknown)}; "
            f"it takes: {takes}"
        )
    out = {}
    for name, p in schema.items():
        value = given.get(name, p.default)
        if value is None or (
            hasattr(value, "__len__") and not isinstance(value, str) and len(value) == 0 and p.type is list
        ):
            if p.default is not None:
                out[name] = p.check(spec, p.default)
            continue
        out[name] = p.check(spec, value)
    return out


def build_cost(spec: str, cls: type, context: CostContext, params: Mapping[str, Any]):
    """Construct the cost once; CostError naming the cost when its constructor refuses."""
    make = getattr(cls, "from_task", None) or cls
    try:
        return make(context, **params)
    except CostError:
        raise
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        raise CostError(f"cost {spec!r} refused its parameters: {exc}") from None


def check_cost(spec: str, cost, dmp: TransformationSystem) -> None:
    """Dry evaluation at start: θ = 0 (the noiseless rollout of an untrained policy) alone and as
    row 0 of a batch of two must give a finite (K, N) array, the same bits both times.  The
    second row is the noiseless movement shifted by 0.01 (any other movement will do): the θ = 0
    movement is integrated once, nothing more, so the check costs a node almost nothing."""
    n, p = dmp.n_steps, dmp.n_params
    free = dmp._free  # (3, N, J): the θ = 0 movement, which every evaluation needs anyway
    one = Rollouts(free[0][None], free[1][None], free[2][None])
    two = Rollouts(*(np.stack([x, x + 0.01]) for x in (free[0], free[1], free[2])))
    results = []
    for rollouts, theta in ((one, np.zeros((1, p))), (two, np.vstack([np.zeros(p), np.ones(p)]))):
        try:
            with np.errstate(all="ignore"):
                c = cost(rollouts, theta)
        except Exception as exc:
            raise CostError(f"cost {spec!r} failed on the noiseless rollout: {type(exc).__name__}: {exc}") from None
        k = theta.shape[0]
        shape = getattr(c, "shape", None)
        if not isinstance(c, np.ndarray) or shape != (k, n) or not np.issubdtype(c.dtype, np.floating):
            raise CostError(
                f"cost {spec!r} returned {type(c).__name__} of shape {shape} "
                f"(dtype {getattr(c, 'dtype', None)}) for {k} rollout(s) of {n} steps; "
                f"a cost must return (K, N) = ({k}, {n}) floats, one per rollout and step"
            )
        if not np.all(np.isfinite(c)):
            bad = int(np.count_nonzero(~np.isfinite(c)))
            raise CostError(f"cost {spec!r} returned {bad} NaN or inf value(s) for the noiseless rollout θ = 0")
        results.append(c)
    if not np.array_equal(results[0][0], results[1][0]):
        raise CostError(
            f"cost {spec!r}: rollout 0's costs change when another rollout shares the call; "
            f"a cost must compute every rollout on its own (fixed-order sums, no product over K)"
        )

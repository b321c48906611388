"""Cost plug-ins: how a task names its cost, and the contract every cost keeps.

A task file names its cost with ``task.cost``: a registered name (an entry point of the group
``dmp_executor.costs``: ``via_point`` is the paper's eq. (1), ``amplitude`` eq. (2), ``terms``
the composable terms of :mod:`dmp_executor.weighted_terms`) or an importable path
``package.module:Class``.  Its parameters are ``task.cost_params.<name>`` (ROS parameters, so
``--params-file`` and ``-p`` set them).  Without ``task.cost`` a discrete task has eq. (1) and a
rhythmic one eq. (2).

The contract of a cost (a class), written as the ``typing.Protocol`` :class:`Cost`; the built-in
costs keep it like any plug-in:

- ``PARAMS``: a tuple of :func:`CostParam` (a :class:`~pi2_msgs_py.params.ParamSpec`), its
  parameter schema (names, types, defaults, descriptions, ranges).  Nodes declare exactly these
  as ``task.cost_params.*``; a parameter it does not declare is refused.  ``TASK_FIELDS``: the
  task fields it reads (the paper's costs read ``task.via_point``…, and their weights
  ``task.q_e``, ``r_e``, ``penalty``); those a task cannot do without (``task.via_point``) are
  required.  ``KINDS``: the task kinds it is for (default both).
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
- ``constraint_report(positions (N, J)) -> {name: float}`` for result files and plots (optional
  for a plug-in: without it the report is empty); its task terms first (a summary's headline).
- ``settle_cost(rollouts) -> (K,)`` (optional): the cost of a measured movement's motion after T
  (``rollouts`` of M steps on t_N + k·Δt), added to its last step; without it 0.5·q_e·Σ q̈ᵀq̈ over
  the steps.  A measured movement's terminal terms are those of its last step, which holds the
  settled state (:func:`dmp_executor.measured_motion.settled_cost`): a cost puts its end-of-movement
  terms at the last step.

:func:`check_cost` is the dry evaluation every node makes at start (the noiseless rollout θ = 0,
alone and beside another): wrong shape, NaN/inf or a batch-dependent result is refused there.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import metadata
from typing import Any, ClassVar, Protocol

import numpy as np

from pi2_msgs_py.params import ParamSpec, check_value

from .joint_limits import JointLimits
from .transformation_system import Rollouts, TransformationSystem

__all__ = [
    "ENTRY_POINT_GROUP",
    "Cost",
    "CostParam",
    "check_param",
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


class CostError(ValueError):
    """A cost that cannot be used; the message names the cost and what is wrong."""


def CostParam(
    name: str, type: Any, default: Any, description: str, low: float | None = None, high: float | None = None, **kw
) -> ParamSpec:
    """One parameter of a cost, ``task.cost_params.<name>``: a :class:`~pi2_msgs_py.params.ParamSpec`
    whose numbers must be finite.  ``type`` float, int, str, bool or list (of numbers);
    ``default=None``: unset unless given (only for ``list``); ``low``/``high`` bound numbers (inclusive)."""
    return ParamSpec(name, type, default, description, low, high, finite=True, **kw)


def check_param(cost: str, spec: ParamSpec, value: Any) -> Any:
    """``value`` as the parameter's type; CostError naming the cost and the parameter if not."""

    def refused(spec: ParamSpec, value: Any, reason: str) -> CostError:
        where = f"task.cost_params.{spec.name} (cost {cost!r})"
        if reason == "range":
            lo = spec.low if spec.low is not None else "-inf"
            hi = spec.high if spec.high is not None else "inf"
            return CostError(f"{where} must lie in [{lo}, {hi}], got {value!r}")
        return CostError(f"{where} must be {spec.kind}, got {value!r}")

    return check_value(spec if spec.finite else replace(spec, finite=True), value, convert=True, fail=refused)


class Cost(Protocol):
    """The contract of a cost (see the module docstring); the built-in costs keep it like any plug-in.

    The class says what it takes: ``PARAMS`` (its parameters), ``TASK_FIELDS`` (the task fields it
    reads), ``KINDS`` (the task kinds it is for); built once per node by ``Cost(context, **params)``
    or ``from_task(context, **params)``.  ``constraint_report`` is optional for a plug-in."""

    PARAMS: ClassVar[tuple[ParamSpec, ...]]
    TASK_FIELDS: ClassVar[tuple[str, ...]]
    KINDS: ClassVar[tuple[str, ...]]

    def __call__(self, rollouts: Rollouts, theta: np.ndarray) -> np.ndarray:
        """The per-step costs (K, N) of K rollouts (positions … (K, N, J)) and their θ ((K, P) or (K, N, P))."""
        ...

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """How well one movement (N, J) meets the cost's constraints, by name (for result files and plots)."""
        ...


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
    # a built-in name needs no scan of every installed distribution's entry points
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


def cost_params(cls: type) -> tuple[ParamSpec, ...]:
    """The parameter schema of a cost class (its ``PARAMS``; none if it declares none)."""
    params = tuple(getattr(cls, "PARAMS", ()) or ())
    if not all(isinstance(p, ParamSpec) for p in params):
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
            hasattr(value, "__len__") and not isinstance(value, str) and len(value) == 0 and p.type == "double_array"
        ):
            if p.default is not None:
                out[name] = check_param(spec, p, p.default)
            continue
        out[name] = check_param(spec, p, value)
    return out


def build_cost(spec: str, cls: type, context: CostContext, params: Mapping[str, Any]):
    """Construct the cost once; CostError naming the cost when its constructor raises anything (a
    refusal of its parameters, or a bug: RuntimeError, ZeroDivisionError, ...)."""
    make = getattr(cls, "from_task", None) or cls
    try:
        return make(context, **params)
    except CostError:
        raise
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        raise CostError(f"cost {spec!r} refused its parameters: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - whatever a plug-in raises is the plug-in's error, named
        raise CostError(f"cost {spec!r} could not be built: {type(exc).__name__}: {exc}") from None


def check_cost(spec: str, cost, dmp: TransformationSystem) -> None:
    """Dry evaluation at start: θ = 0 (the noiseless rollout of an untrained policy) alone and as
    row 0 of a batch of two must give a finite (K, N) array, the same bits both times.  The
    second row is the noiseless movement shifted by 0.01 (any other movement will do): the θ = 0
    movement is integrated once, nothing more, so the check costs a node almost nothing."""
    n, p = dmp.n_steps, dmp.n_params
    free = dmp.free_motion  # (3, N, J): the θ = 0 movement, which every evaluation needs anyway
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

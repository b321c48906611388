"""A learning task: a DMP and a per-step cost, built from plain parameters (the config files).

A task file in ``config/`` is a ROS 2 parameters file, so the same file serves the in-process
runner and ``--params-file`` of the nodes::

    /**:
      ros__parameters:
        task:
          name: discrete_2d
          kind: discrete            # discrete | rhythmic
          cost: via_point           # eq. (1) (the default of discrete; rhythmic: amplitude, eq. (2)),
                                    # terms, or package.module:Class; its parameters: cost_params.*
          joint_names: [x, y]
          start: [0.0, 0.0]         # discrete: y0, g, q_v, t_v
          goal: [1.0, 1.0]
          via_point: [0.5, 0.2]
          via_time: 0.3
          robot_model: arm.urdf     # optional: the robot's MJCF or URDF (relative: to this file); its
                                    # joints (task.joint_names) bound the task's limits, its frames
                                    # serve task-space costs (context.robot)
          # rhythmic instead: baseline (g), amplitude (A), amplitude_scale (r, default 1)
          n_kernels: 10             # D, optional: n_steps (N) 100, duration (s) 1.0,
                                    # q_e 1000, r_e 1, penalty 1e10, substeps 10
        lambda_init: 100.0          # learner parameters may sit beside the task

``Task.to_params()`` gives the flat ``task.*`` fields back, so a recording can rebuild its task.
The fields, their defaults and their ROS parameter descriptions are one table, :data:`TASK_FIELDS`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pi2_msgs_py.params import ParamError, ParamSpec, check_value, flatten, params_file_sections

from . import cost_plugins
from .cost_plugins import Cost, CostContext, CostError
from .cost_terms import PAPER_WEIGHTS
from .discrete_dmp import DEFAULT_FORCING_SCALING, FORCING_SCALINGS, DiscreteDmp
from .joint_limits import LIMIT_FIELDS, LIMIT_PENALTY, JointLimits
from .pose_goals import POSE_TASK_FIELDS, solve_pose_fields
from .rhythmic_dmp import RhythmicDmp
from .task_schema import TASK_KINDS, TaskError, TaskField, task_field
from .transformation_system import Rollouts, TransformationSystem

__all__ = [
    "Task",
    "TaskError",
    "GoalLearning",
    "TaskField",
    "TASK_FIELDS",
    "load_task",
    "read_params_file",
    "robot_model_base",
    "TASK_KINDS",
    "DEFAULT_COSTS",
]

#: the cost of a task that names none: the paper's eq. (1) or eq. (2)
DEFAULT_COSTS = {"discrete": "via_point", "rhythmic": "amplitude"}
_BOTH = TASK_KINDS
_f = task_field


#: The one table of the task's fields: validation (Task.from_params) and the nodes' ROS
#: parameter declarations (task_params.declare_task) both read it.  task.kind and the cost's own
#: task.cost_params.* (cost_plugins) are not in it.
TASK_FIELDS: tuple[TaskField, ...] = (
    _f("name", str, "task name (for logs and recordings; default <kind>_<J>d)", ros_default="discrete_3d"),
    _f(
        "cost",
        str,
        "the cost: a registered name (via_point = eq. 1, amplitude = eq. 2, terms) or "
        "'package.module:Class' (default: eq. 1 for discrete, eq. 2 for rhythmic)",
        ros_default="",
    ),
    _f(
        "joint_names",
        "names",
        "one joint name per DOF (J; default joint_0 …)",
        ros_default=["joint_x", "joint_y", "joint_z"],
    ),
    _f(
        "start",
        list,
        "discrete: start position y0, J values",
        ("discrete",),
        ros_default=[0.0, 0.0, 0.0],
        required=True,
    ),
    _f(
        "goal",
        list,
        "discrete: goal g, J values (must differ from start, unless task.forcing_scaling is pastor2009)",
        ("discrete",),
        ros_default=[1.0, 0.5, 0.8],
        required=True,
    ),
    _f("tau", float, "discrete: time constant τ of the DMP (s; default 1)", ("discrete",), low=1e-6, high=1e6),
    _f(
        "forcing_scaling",
        str,
        "discrete: how the forcing term is scaled: "
        + "; ".join(f"{k} = {v}" for k, v in FORCING_SCALINGS.items())
        + f" (default {DEFAULT_FORCING_SCALING})",
        ("discrete",),
        ros_default="",
        choices=tuple(FORCING_SCALINGS),
    ),
    _f(
        "learn_goal",
        bool,
        "discrete: learn the DMP goal g beside θ (Stulp, Theodorou, Schaal 2012; default false): the θ "
        "samples carry J goal columns after θ (P = J·D + J), task.goal is the initial goal",
        ("discrete",),
    ),
    _f(
        "goal_exploration",
        list,
        "discrete, with task.learn_goal: the goal's exploration, one standard deviation per DOF (in the "
        "joint's units; 0: that DOF's goal stays)",
        ("discrete",),
    ),
    _f(
        "goal_exploration_decay",
        float,
        "discrete, with task.learn_goal: γ_g, the goal's exploration variance is multiplied by it after every "
        "update (as PI^BB's Σ ← γΣ; default 1: fixed)",
        ("discrete",),
        low=0.0,
        high=1.0,
    ),
    _f(
        "via_point",
        list,
        "discrete, eq. 1: via-point q_v, J values",
        ("discrete",),
        ros_default=[0.3, 0.7, 0.2],
        required=True,
        cost_field=True,
    ),
    _f(
        "via_time",
        float,
        "discrete, eq. 1: via-point time t_v (s), a sample time",
        ("discrete",),
        ros_default=0.3,
        low=0.0,
        high=1e6,
        required=True,
        cost_field=True,
    ),
    _f(
        "baseline",
        list,
        "rhythmic: baseline g of the oscillation, J values",
        ("rhythmic",),
        ros_default=[0.0, 0.5, -0.5],
        required=True,
    ),
    _f(
        "amplitude",
        list,
        "rhythmic, eq. 2: amplitude A (peak to peak), J values",
        ("rhythmic",),
        ros_default=[1.0, 0.6, 0.4],
        required=True,
        cost_field=True,
    ),
    _f(
        "amplitude_scale", list, "rhythmic: amplitude scaling r of the forcing, J values (default all 1)", ("rhythmic",)
    ),
    _f(
        "period",
        float,
        "rhythmic: period of the oscillation (s; default 1/3, ω = 6π at τ = 1)",
        ("rhythmic",),
        low=1e-6,
        high=1e6,
    ),
    _f("n_kernels", int, "D, kernels per DOF", default=10, low=1, high=1000),
    _f("n_steps", int, "N, time steps of the movement", default=100, low=2, high=100000),
    _f("duration", float, "movement duration T (s)", default=1.0, low=1e-6, high=1e6),
    _f("substeps", int, "RK4 substeps per time step", default=10, low=1, high=10000),
    _f(
        "q_e",
        float,
        "eq. 1/2: Q_e, weight of the squared acceleration",
        default=PAPER_WEIGHTS.q_e,
        low=0.0,
        high=1e300,
        cost_field=True,
    ),
    _f("r_e", float, "eq. 1/2: R_e, weight of θᵀθ", default=PAPER_WEIGHTS.r_e, low=0.0, high=1e300, cost_field=True),
    _f(
        "penalty",
        float,
        "eq. 1/2: weight of the via-point / amplitude penalties",
        default=PAPER_WEIGHTS.penalty,
        low=0.0,
        high=1e300,
        cost_field=True,
    ),
    _f("position_min", list, "joint position lower limits, J values (default: none)"),
    _f("position_max", list, "joint position upper limits, J values (default: none)"),
    _f("velocity_max", list, "joint speed limits |q̇|, J values (default: none)"),
    _f("acceleration_max", list, "joint acceleration limits |q̈|, J values (default: none)"),
    _f(
        "limit_penalty",
        float,
        "w of the cost of a rollout beyond the joint limits (never sent): its planned cost plus "
        f"w·Δt·Σ_j relative excess at each step (default {LIMIT_PENALTY:g}; docs/explanation/joint_limits.md)",
        low=0.0,
        high=1e300,
    ),
    _f(
        "robot_model",
        str,
        "the robot's MJCF or URDF file (relative: to the task file; default: none): task.joint_names are its "
        "joints, its joint limits bound the task's, its frames serve task-space costs",
        ros_default="",
    ),
    _f(
        "robot_meshes",
        str,
        "a mesh the robot model names but that is missing: error (the default) or drop (leave out the geometry)",
        ros_default="",
    ),
    *POSE_TASK_FIELDS,
    _f("demo_source", str, "the demonstration θ_init was fitted to (scripts/fit_demo.py; default: none)"),
    _f("demo_rms_error", list, "the fit's RMS error per joint, relative to the joint's amplitude"),
    _f("demo_max_error", list, "the fit's largest error per joint, relative to the joint's amplitude"),
)
assert {f.name for f in TASK_FIELDS} >= set(LIMIT_FIELDS)
FIELDS_BY_NAME = {f.name: f for f in TASK_FIELDS}
_LENGTH_OF = {"discrete": "start", "rhythmic": "baseline"}  # the field that fixes J
_PER_DOF = ("goal", "via_point", "amplitude", "amplitude_scale", "ik_seed", "goal_exploration")


@dataclass(frozen=True, eq=False)
class GoalLearning:
    """A task's goal learning (``task.learn_goal``): the goal's exploration σ_g (J,) and the decay
    γ_g of its variance per update (1: fixed).  The samples are [θ (J·D), g (J)] per rollout."""

    exploration: np.ndarray
    decay: float = 1.0


def read_params_file(path: str | Path) -> dict[str, Any]:
    """The ``ros__parameters`` of a ROS 2 params file, flattened to dotted names.

    All node sections are merged in file order (``/**`` and named nodes alike); TaskError naming the
    file when it is not a params file.
    """
    try:
        sections = params_file_sections(path)
    except ParamError as exc:
        raise TaskError(str(exc)) from None
    flat: dict[str, Any] = {}
    for _node, params in sections:
        flatten("", params, flat)
    return flat


def robot_model_base(params_files: Sequence[str | Path], value: Any) -> Path | None:
    """The directory a relative ``task.robot_model`` of a node is relative to: that of the last of its
    params files that sets it to ``value`` (None when no file does: then the working directory)."""
    if not isinstance(value, str) or not value or Path(value).is_absolute():
        return None
    for path in reversed(list(params_files)):
        try:
            if read_params_file(path).get("task.robot_model") == value:
                return Path(path).resolve().parent
        except TaskError:
            continue
    return None


def resolve_task_cost(kind: str, spec: Any) -> tuple[str, type]:
    """The cost name and class of a task of ``kind`` (``spec`` empty: the kind's paper cost)."""
    name = DEFAULT_COSTS[kind] if _empty(spec) else spec
    try:
        cls = cost_plugins.resolve_cost(name)
    except CostError as exc:
        raise TaskError(str(exc)) from None
    kinds = getattr(cls, "KINDS", TASK_KINDS)
    if kind not in kinds:
        raise TaskError(f"task.cost {name!r} is for {' or '.join(kinds)} tasks, not {kind}")
    return name, cls


def allowed_fields(kind: str, cost_cls: type) -> dict[str, TaskField]:
    """The task fields a task of ``kind`` with this cost takes."""
    reads = set(getattr(cost_cls, "TASK_FIELDS", ()))
    return {f.name: f for f in TASK_FIELDS if kind in f.kinds and (not f.cost_field or f.name in reads)}


@dataclass
class Task:
    """A DMP (``dmp``) and its cost (``cost``); ``evaluate`` turns θ samples into (K, N) costs.

    ``cost(rollouts, theta) -> (K, N)`` is the contract of :mod:`dmp_executor.cost_plugins`;
    ``cost_name`` is what ``task.cost`` named."""

    name: str
    kind: str
    joint_names: tuple[str, ...]
    dmp: TransformationSystem
    cost: Cost
    params: dict[str, Any] = field(default_factory=dict)
    limits: JointLimits | None = None  # the joint limits (task.position_min …); None: unbounded
    cost_name: str = ""

    @property
    def n_params(self) -> int:
        """The width of a sample (the rollouts' P): J·D, and J more with goal learning."""
        return self.dmp.n_params + (self.dmp.n_dofs if self.goal_learning is not None else 0)

    @property
    def n_theta(self) -> int:
        """The DMP's weights θ: J·D (what the learner learns; the goal columns are not among them)."""
        return self.dmp.n_params

    @property
    def n_steps(self) -> int:
        return self.dmp.n_steps

    robot: Any = None  # the robot description (robot_model.description.RobotDescription) or None
    goal_learning: GoalLearning | None = None  # task.learn_goal: the goal is learned beside θ

    def split(self, samples) -> tuple[np.ndarray, np.ndarray | None]:
        """θ (K, J·D) or (K, N, J·D) and the goals (K, J) of samples; without goal learning the
        samples themselves and None.  Per-step samples must hold one goal over all steps."""
        if self.goal_learning is None:
            return samples, None
        arr = np.asarray(samples, dtype=float)
        if arr.ndim == 1:
            arr = arr[None]
        p = self.n_theta
        if arr.shape[-1] != self.n_params or arr.ndim not in (2, 3):
            raise ValueError(
                f"samples must have shape (K, P) or (K, N, P) with P = J·D + J = {self.n_params} "
                f"(θ, then the goal), got shape {arr.shape}"
            )
        if arr.ndim == 2:
            return arr[:, :p], arr[:, p:]
        goal = arr[:, 0, p:]
        if not np.array_equal(arr[:, :, p:], np.broadcast_to(goal[:, None], arr[:, :, p:].shape)):
            raise ValueError("per-step samples must carry the same goal at every step")
        return arr[..., :p], goal

    def evaluate(self, theta) -> tuple[Rollouts, np.ndarray]:
        """Integrate K rollouts (samples of shape (K, P) or (K, N, P)) and give their (K, N) costs;
        with goal learning each sample's last J columns are its goal (:meth:`split`)."""
        th, goal = self.split(theta)
        r = self.dmp.rollouts(th) if goal is None else self.dmp.rollouts(th, goal)
        return r, self.cost(r, th)

    def cost_of(self, rollouts: Rollouts, samples) -> np.ndarray:
        """The (K, N) costs of movements (a robot's, measured) executed from ``samples``: the cost sees θ alone."""
        return self.cost(rollouts, self.split(samples)[0])

    def constraint_report(self, positions: np.ndarray) -> dict[str, float]:
        """How well one movement (N, J) meets the task: the cost's own ``constraint_report`` (the
        paper's costs: the via-point distance, the amplitude limits), {} if it has none."""
        report = getattr(self.cost, "constraint_report", None)
        return {str(k): float(v) for k, v in report(np.asarray(positions, dtype=float)).items()} if report else {}

    def to_params(self) -> dict[str, Any]:
        """The flat ``task.*`` fields that rebuild this task with :meth:`from_params`."""
        return {f"task.{k}": v for k, v in self.params.items()}

    @classmethod
    def from_params(
        cls, params: Mapping[str, Any], base_dir: str | Path | None = None, robot_text: str | None = None
    ) -> Task:
        """Build from flat ``task.*`` parameters (or a mapping of the fields without the prefix).

        A relative ``task.robot_model`` is taken relative to ``base_dir`` (default: the working
        directory; :func:`load_task` passes the task file's directory) and kept absolute.  ``robot_text``:
        the robot's URDF text (a robot's ``robot_description`` topic) instead of task.robot_model's file;
        collision meshes it names that are not found are left out (limits and kinematics need none).
        The cost is imported, built from its parameters and dry-evaluated on the noiseless
        rollout (:func:`cost_plugins.check_cost`); TaskError names what is wrong."""
        fields, given_cost_params = _task_fields(params)
        kind = fields.get("kind")
        if kind not in TASK_KINDS:
            raise TaskError(f"task.kind must be one of {', '.join(TASK_KINDS)}; got {kind!r}")
        cost_name, cost_cls = resolve_task_cost(kind, fields.get("cost"))
        allowed = allowed_fields(kind, cost_cls)
        f = _given_fields(kind, cost_name, allowed, fields)
        try:
            for name, spec in allowed.items():  # types first, so that errors name the field
                if name in f and spec.type != "string_array":  # the joint names are checked below
                    f[name] = check_value(spec, f[name], convert=True, ranges=False, fail=_task_error)
            if _LENGTH_OF[kind] in f:
                n_dofs = len(f[_LENGTH_OF[kind]])
            elif not f.get("joint_names"):
                raise TaskError(
                    "a start pose (task.start_position) needs task.joint_names (the joints it is solved for)"
                )
            else:
                n_dofs = len(f["joint_names"])
            for name in _PER_DOF:
                if name in f and len(f[name]) != n_dofs:
                    raise TaskError(
                        f"task.{name} must have {n_dofs} values (one per DOF, as many as "
                        f"task.{_LENGTH_OF[kind]}), got {len(f[name])}: {f[name]}"
                    )
            names = tuple(str(n) for n in f.get("joint_names") or [f"joint_{j}" for j in range(n_dofs)])
            if len(names) != n_dofs:
                raise TaskError(f"task.joint_names must have {n_dofs} names (one per DOF), got {list(names)}")
            limits = JointLimits.from_fields(n_dofs, f)
            robot = None
            if robot_text is not None:
                robot = _robot_from_text(robot_text, names, base_dir)
            elif f.get("robot_model"):
                f["robot_model"], robot = _robot(f, names, base_dir)
            if robot is not None:
                limits = limits.within(robot.position_min, robot.position_max, robot.velocity_max)
            if kind == "discrete":
                solve_pose_fields(f, robot, limits)  # a pose start or goal into joints (IK), or checked
            if robot is not None:
                _check_within_model(kind, f, robot)
            dmp, goal_learning = _dmp_of(kind, f, n_dofs)
        except TaskError:
            raise
        except (ValueError, TypeError) as exc:
            raise TaskError(f"task {fields.get('name', '?')!r}: {exc}") from None
        canon = {
            k: (list(map(float, v)) if isinstance(v, (list, tuple, np.ndarray)) and k != "joint_names" else v)
            for k, v in f.items()
        }
        canon["joint_names"] = list(names)
        canon.setdefault("name", f"{kind}_{n_dofs}d")
        try:
            cparams = cost_plugins.validated_params(cost_name, cost_cls, given_cost_params)
            context = CostContext(kind=kind, dmp=dmp, joint_names=names, limits=limits, fields=dict(canon), robot=robot)
            cost = cost_plugins.build_cost(cost_name, cost_cls, context, cparams)
            cost_plugins.check_cost(cost_name, cost, dmp)
        except CostError as exc:  # also a task-space term naming a frame the model lacks
            raise TaskError(str(exc)) from None
        canon.update({f"cost_params.{k}": v for k, v in cparams.items()})
        return cls(
            name=canon["name"],
            kind=kind,
            joint_names=names,
            dmp=dmp,
            cost=cost,
            params=canon,
            limits=limits,
            cost_name=cost_name,
            robot=robot,
            goal_learning=goal_learning,
        )


def _task_fields(params: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The task's fields without the ``task.`` prefix (or ``params`` itself when none has it), and
    the cost's parameters given among them (``cost_params``, ``cost_params.<name>``)."""
    fields = {k[5:]: v for k, v in params.items() if k.startswith("task.")}
    if not fields:
        fields = dict(params)
    given_cost_params = dict(fields.pop("cost_params", None) or {})
    for key in [k for k in fields if k.startswith("cost_params.")]:
        given_cost_params[key[len("cost_params.") :]] = fields.pop(key)
    return fields, given_cost_params


def _given_fields(kind: str, cost_name: str, allowed: Mapping[str, Any], fields: Mapping[str, Any]) -> dict[str, Any]:
    """The fields of a ``kind`` task with their defaults, after refusing unknown and missing ones."""
    unknown = sorted(set(fields) - set(allowed) - {"kind"})
    if unknown:
        raise TaskError(
            f"unknown task field(s) {', '.join('task.' + u for u in unknown)} for a "
            f"{kind} task with cost {cost_name!r}; allowed: "
            f"{', '.join('task.' + a for a in sorted(allowed))}"
        )
    posed = {n for n in ("start", "goal") if not _empty(fields.get(f"{n}_position"))}  # solved by IK
    missing = [n for n, spec in allowed.items() if spec.required and _empty(fields.get(n)) and n not in posed]
    if missing:
        raise TaskError(
            f"missing task field(s) {', '.join('task.' + m for m in missing)} for a {kind} task"
            + (f" with cost {cost_name!r}" if cost_name != DEFAULT_COSTS[kind] else "")
            + "".join(
                f" (or task.{m} as a pose: task.pose_frame and task.{m}_position)"
                for m in missing
                if m in ("start", "goal")
            )
        )
    f = {n: spec.default for n, spec in allowed.items() if spec.default is not None}
    f.update({k: v for k, v in fields.items() if not _empty(v)})
    f["cost"] = cost_name
    return f


def _dmp_of(kind: str, f: Mapping[str, Any], n_dofs: int) -> tuple[DiscreteDmp | RhythmicDmp, GoalLearning | None]:
    """The task's DMP, and its goal learning (discrete tasks with task.learn_goal)."""
    common = dict(n_kernels=f["n_kernels"], n_steps=f["n_steps"], duration=f["duration"], substeps=f["substeps"])
    if kind == "discrete":
        if "tau" in f:
            common["tau"] = f["tau"]
        if "forcing_scaling" in f and f["forcing_scaling"] not in FORCING_SCALINGS:
            raise TaskError(
                f"task.forcing_scaling must be one of {', '.join(FORCING_SCALINGS)}; got {f['forcing_scaling']!r}"
            )
        common["forcing_scaling"] = f.get("forcing_scaling", DEFAULT_FORCING_SCALING)
        return DiscreteDmp(start=f["start"], goal=f["goal"], **common), _goal_learning(f, n_dofs)
    if "period" in f:  # φ = ω t / τ = 2π t / period
        common["tau"] = 3.0 * f["period"]  # τ = ω·period/2π with the paper's ω = 6π
    return RhythmicDmp(goal=f["baseline"], amplitude_scale=f.get("amplitude_scale"), **common), None


def _goal_learning(f: dict[str, Any], n_dofs: int) -> GoalLearning | None:
    """task.learn_goal's settings, or None; TaskError naming the field that is missing or wrong."""
    if not f.get("learn_goal"):
        stray = [n for n in ("goal_exploration", "goal_exploration_decay") if n in f]
        if stray:
            raise TaskError(f"{', '.join('task.' + n for n in stray)} need(s) task.learn_goal: true")
        return None
    if "goal_exploration" not in f:
        raise TaskError(
            f"task.learn_goal needs task.goal_exploration: {n_dofs} standard deviations (one per DOF, >= 0)"
        )
    sigma = np.asarray(f["goal_exploration"], dtype=float)
    if not np.all(np.isfinite(sigma)) or np.any(sigma < 0) or not np.any(sigma > 0):
        raise TaskError(
            "task.goal_exploration must be finite standard deviations >= 0, at least one > 0; "
            f"got {f['goal_exploration']}"
        )
    decay = float(f.get("goal_exploration_decay", 1.0))
    if not 0.0 < decay <= 1.0:
        raise TaskError(f"task.goal_exploration_decay must be a number in (0, 1]; got {decay!r}")
    return GoalLearning(exploration=sigma, decay=decay)


def _robot(f: dict[str, Any], names: tuple[str, ...], base_dir: str | Path | None):
    """The absolute path of task.robot_model and its description with the task's joints; TaskError
    naming the model and the joint, with the valid names."""
    from robot_model.description import MESH_POLICIES, DescriptionError, load_description  # mujoco: only here

    meshes = f.get("robot_meshes") or "error"
    if meshes not in MESH_POLICIES:
        raise TaskError(f"task.robot_meshes must be one of {', '.join(MESH_POLICIES)}; got {meshes!r}")
    path = Path(f["robot_model"]).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else Path.cwd()) / path
    path = path.resolve()
    try:
        return str(path), load_description(path, names, meshes=meshes)
    except DescriptionError as exc:
        raise TaskError(f"task.robot_model: {exc}") from None


def _robot_from_text(text: str, names: tuple[str, ...], base_dir: str | Path | None):
    from robot_model.description import DescriptionError, load_description

    try:
        return load_description(text=text, joint_names=names, base_dir=base_dir, meshes="drop")
    except DescriptionError as exc:
        raise TaskError(str(exc)) from None


def _check_within_model(kind: str, f: dict[str, Any], robot) -> None:
    """The start and goal (rhythmic: the baseline) inside the model's position limits; TaskError naming the joint."""
    for name in ("start", "goal") if kind == "discrete" else ("baseline",):
        if name in f:
            bad = robot.limits_violated(f[name])
            if bad:
                raise TaskError(
                    f"task.{name} lies outside the joint limits of robot model {robot.source}: {'; '.join(bad)}"
                )


def _empty(value: Any) -> bool:
    """None, "" or an empty sequence/array (a field that was not given)."""
    if value is None or (isinstance(value, str) and value == ""):
        return True
    return hasattr(value, "__len__") and not isinstance(value, str) and len(value) == 0


def _task_error(spec: ParamSpec, value: Any, reason: str) -> TaskError:
    return TaskError(f"task.{spec.name} must be {spec.allowed() if spec.choices else spec.kind}, got {value!r}")


def load_task(path: str | Path) -> Task:
    """Read a task from a ``config/*.yaml`` params file (a relative task.robot_model: relative to it)."""
    return Task.from_params(read_params_file(path), base_dir=Path(path).resolve().parent)

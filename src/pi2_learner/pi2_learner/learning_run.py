"""One learning run, pure (numpy only): the learner, the open iteration, the records, checkpoints and
the result.  Both drivers use it: ``experiment.run_experiment`` (in process) and the learner node
(through ROS), which only turns messages into its calls.

Iteration u = 0 … U−1 samples K rollouts around θ_u (rollout 0 is θ_u itself) and updates to
θ_{u+1}; iteration U evaluates θ_U alone (K = 1).  Per iteration the run records the noiseless
cost S_{0,1} (``costs``, U + 1 entries), the exploration λ = trace(Σ)/P before the update
(``exploration``, U + 1) and the best of the K total costs (``best_rollout_cost``, U).

    run = LearningRun(task, "pibb-cma", updates=U, options={"lambda_init": 100.0, "seed": 1})
    samples = run.next_samples()
    while not run.done:
        _, costs = task.evaluate(samples)       # (K, N) per-step costs
        run.tell(costs)
        if not run.done:
            samples = run.next_samples()
    result = run.result()

With goal learning (``task.learn_goal``) a :class:`~pi2_learner.goal_learning.GoalLearner` learns
the DMP goal beside the variant's θ: each sample is [θ_k, g_k] (P = J·D + J; per-step samples repeat
g_k at every step), the variant sees θ alone, and the result holds the learned goal
(``final_goal``).

A checkpoint (:meth:`save_checkpoint`) is one JSON file holding the run's configuration, its
records and the learner's ``state_dict``; :meth:`resume` continues after its last completed update
with the same random stream, so the same costs as an undisturbed run.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dmp_executor.measured_motion import settled_report
from dmp_executor.pose_goals import solved_pose
from dmp_executor.task import Task

from .convergence import convergence, rollouts_at, sent_convergence
from .goal_learning import GoalLearner
from .learner import Learner
from .robot_time import RobotTimeLedger
from .trajectory_model import StateMap
from .variants import make_learner, options_of

__all__ = [
    "RunResult",
    "Step",
    "LearningRun",
    "CheckpointError",
    "CHECKPOINT_FORMAT",
    "convergence_fields",
    "learner_for_task",
    "goal_learner_for_task",
    "read_checkpoint",
    "resume_point",
    "format_duration",
    "ProgressPace",
]

CHECKPOINT_FORMAT = "pi2-learning-run/1"


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from: unreadable, of another format, or of another run."""


@dataclass
class RunResult:
    task: str
    variant: str
    seed: int | None
    updates: int
    n_rollouts: int
    lambda_init: float
    costs: list[float]  # noiseless cost after u updates, u = 0 … U
    exploration: list[float]  # λ = trace(Σ)/P before update u
    best_rollout_cost: list[float]  # lowest total cost among the K rollouts of iteration u (u < U)
    final_theta: list[float]
    constraints: dict[str, float]  # via-point distance or amplitude limits of the final movement
    optimum: float | None = None  # J*
    wall_time: float = 0.0
    convergence: dict = field(default_factory=dict)
    robot_time: float | None = None  # s of robot time over all robots (None: not run on a robot)
    robot_time_by_robot: dict[str, float] | None = None  # s per robot (executor id)
    cumulative_robot_time: list[float] | None = None  # s until costs[u] was known, u = 0 … U
    #: the constraints' figures of the final movement as the robot executed it, settled (None: not measured)
    measured_constraints: dict[str, float] | None = None
    not_sent: list[int] | None = None  # on a robot: the updates whose noiseless rollout was never executed
    solved_pose: dict | None = None  # a task's start/goal pose: the joints inverse kinematics gave, residuals
    final_goal: list[float] | None = None  # the learned DMP goal (task.learn_goal), else None

    def summary(self) -> dict:
        c = self.costs
        s = {
            "task": self.task,
            "variant": self.variant,
            "seed": self.seed,
            "updates": self.updates,
            "initial_cost": c[0],
            "final_cost": c[-1],
            **self.constraints,
            **{f"measured_{k}": v for k, v in (self.measured_constraints or {}).items()},
            **self.convergence,
        }
        if self.robot_time is not None:
            s["robot_time"] = self.robot_time
        if self.optimum is not None:
            s.update(optimum=self.optimum, final_over_optimum=c[-1] / self.optimum)
        return s


@dataclass(frozen=True)
class Step:
    """What one closed iteration gave: its noiseless cost, the exploration before its update, its
    best rollout's total cost; ``final`` for iteration U (the mean alone, no update); with reuse, the
    earlier rollouts its update reused."""

    iteration: int
    cost: float
    exploration: float
    best_cost: float
    final: bool
    reused_origins: np.ndarray | None = None  # (R', 2) (iteration, rollout) the update reused (reuse > 0)
    reused_costs: np.ndarray | None = None  # (R',) their total costs


def convergence_fields(costs) -> dict:
    """The paper's convergence updates of a cost curve, as stored in a result file."""
    conv = convergence(costs)
    return {"converged_at": conv.update, "decrease_95_at": conv.decrease_95, "settled_1pct_at": conv.settled_1pct}


def learner_for_task(task: Task, variant: str, **options) -> Learner:
    """A learner of ``variant`` sized for ``task`` (P = J·D, N, and pi2's basis); ``options`` as
    :data:`~pi2_learner.variants.LEARNER_OPTIONS` (``lambda_init`` required), checked against the variant."""
    state_map = None
    if options.get("trajectory_model") and "trajectory_model" in options_of(variant):
        state_map = StateMap.of_rollouts(task.dmp.rollouts, task.n_theta)
    return make_learner(
        variant,
        n_params=task.n_theta,
        n_steps=task.n_steps,
        basis=task.dmp.basis(),
        state_map=state_map,
        **options,
    )


def goal_learner_for_task(task: Task, learner: Learner, seed: int | None) -> GoalLearner | None:
    """The goal learner of a task that learns its goal (task.learn_goal), beside ``learner``; None for
    one that does not; ValueError for a learner with reuse (kept rollouts were costed with goals of
    their own)."""
    if task.goal_learning is None:
        return None
    if learner.reuse:
        raise ValueError(
            f"reuse = {learner.reuse}: a task that learns its goal (task.learn_goal) takes no reuse "
            "(kept rollouts were costed with goals of their own); use reuse 0"
        )
    return GoalLearner(
        goal=task.dmp.goal,
        exploration=task.goal_learning.exploration,
        decay=task.goal_learning.decay,
        n_rollouts=learner.n_rollouts,
        h=learner.h,
        seed=seed,
    )


def format_duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``1 h 02 min``."""
    s = int(round(max(0.0, seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def resume_point(completed_updates: int, updates: int) -> str:
    """The resume point in the words the launcher and the learner both use."""
    return (
        f"{completed_updates} of {updates} updates done, continuing with update {completed_updates + 1}"
        if completed_updates < updates
        else f"all {updates} updates done, continuing with the final evaluation"
    )


class ProgressPace:
    """When the learner says its progress: after update 0 and every ``every`` updates, and on a robot run
    (one whose executions report robot time) also once ``seconds`` of wall time (passed in) have gone
    by since the last line, between updates too (0: never by time)."""

    def __init__(self, every: int, seconds: float, now: float) -> None:
        self.every, self.seconds, self.said = int(every), float(seconds), float(now)

    def after_update(self, completed: int, iteration: int, robot: bool, now: float) -> bool:
        """A line after an update (``completed`` updates so far, the step's ``iteration``)?"""
        due = completed % self.every == 0 or iteration == 0 or self._late(robot, now)
        if due:
            self.said = now
        return due

    def between_updates(self, robot: bool, now: float) -> bool:
        """A line while an iteration is open (asked at least once a second)?"""
        due = self._late(robot, now)
        if due:
            self.said = now
        return due

    def _late(self, robot: bool, now: float) -> bool:
        return robot and self.seconds > 0 and now - self.said >= self.seconds


def _jsonable(value):
    return value.tolist() if isinstance(value, np.ndarray) else value


class LearningRun:
    """A run of ``updates`` updates of ``variant`` on ``task``; see the module docstring.

    ``options`` are the learner's (checked: an option the variant does not take is a ValueError
    naming the ones it takes).  ``clock`` (seconds, monotonic) times the run for ``wall_time``
    and the progress line's estimate of the time left.
    """

    def __init__(
        self,
        task: Task,
        variant: str,
        *,
        updates: int,
        options: Mapping[str, Any],
        run_id: str = "",
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if isinstance(updates, bool) or int(updates) != updates or updates < 1:
            raise ValueError(f"updates must be an integer >= 1, got {updates!r}")
        self.task, self.variant, self.updates, self.run_id = task, variant, int(updates), run_id
        self.learner = learner_for_task(task, variant, **options)
        self.goal_learner = goal_learner_for_task(task, self.learner, options.get("seed"))
        self._clock = clock
        # the options as the learner resolved them (its defaults filled in), the seed and θ_init as given
        effective = {
            **self.learner.option_values(),
            "seed": options.get("seed"),
            "theta_init": _jsonable(options.get("theta_init")),
        }
        #: what a resume must match (JSON-able; the run_status message carries it too)
        self.config: dict[str, Any] = {
            "variant": variant,
            "task": task.to_params(),
            "updates": self.updates,
            **{k: effective[k] for k in options_of(variant)},
        }
        self.iteration = -1  # the open iteration; -1 before the first
        self.samples: np.ndarray | None = None  # the open iteration's θ samples
        self.costs: list[float] = []
        self.exploration: list[float] = []
        self.best_rollout_cost: list[float] = []
        self.robot_time = RobotTimeLedger()  # the robot executors' rows (empty: not run on a robot)
        self.final_executed: np.ndarray | None = None  # the final evaluation as the robot executed it
        self._started: float | None = None
        self._resumed_at = 0  # updates done when this process took the run over (for the estimate)
        self.wall_time = 0.0

    # -- the loop -----------------------------------------------------------------------------
    @property
    def completed_updates(self) -> int:
        return len(self.best_rollout_cost)

    @property
    def done(self) -> bool:
        """The final evaluation (iteration U) is recorded."""
        return len(self.costs) == self.updates + 1

    def next_samples(self) -> np.ndarray:
        """Open the next iteration and return its samples: K around the mean, or the mean alone (1, P)
        (its final mean, :attr:`~.learner.Learner.final_mean`) for the final evaluation."""
        if self.done:
            raise RuntimeError("the run is done: no iteration to open")
        if self._started is None:
            self._started = self._clock()
        self.iteration = len(self.costs)
        if self.iteration < self.updates:
            self.samples = self.learner.ask()
            if self.goal_learner is not None:
                self.samples = _with_goals(self.samples, self.goal_learner.ask())
        else:
            self.samples = self.learner.final_mean[None].copy()
            if self.goal_learner is not None:
                self.samples = _with_goals(self.samples, self.goal_learner.mean[None])
        return self.samples

    @property
    def goal(self) -> np.ndarray | None:
        """The learned goal's mean (J,) (task.learn_goal), else None."""
        return None if self.goal_learner is None else self.goal_learner.mean.copy()

    def tell(self, costs: np.ndarray) -> Step:
        """Close the open iteration with its per-step costs C (K, N): record it and update the
        learner (not after the final evaluation).  ValueError, and nothing changed, for costs of
        another shape or not finite."""
        if self.samples is None:
            raise RuntimeError("tell() without an open iteration (call next_samples() first)")
        costs = np.asarray(costs, dtype=float)
        if costs.shape != (self.samples.shape[0], self.task.n_steps):
            raise ValueError(
                f"costs must have shape {(self.samples.shape[0], self.task.n_steps)} (rollouts of "
                f"iteration {self.iteration}, steps), got {costs.shape}"
            )
        if not np.all(np.isfinite(costs)):
            raise ValueError("costs must be finite (no NaN or inf)")
        totals = costs.sum(axis=1)
        exploration = self.learner.exploration
        final = self.iteration == self.updates
        reused = (None, None)
        if not final:
            theta, goals = self.task.split(self.samples)
            if goals is not None:
                self.learner.set_goals(goals, self.goal_learner.mean)
            self.learner.tell(theta, costs)
            if self.goal_learner is not None:
                self.goal_learner.tell(goals, costs)
            self.best_rollout_cost.append(float(totals.min()))
            if self.learner.reuse and len(self.learner.reused_origins):
                reused = (self.learner.reused_origins.copy(), self.learner.reused_totals.copy())
        self.costs.append(float(totals[0]))
        self.exploration.append(exploration)
        self.samples = None
        if self.done:
            self.wall_time = self._clock() - (self._started or self._clock())
        return Step(self.iteration, float(totals[0]), exploration, float(totals.min()), final, *reused)

    def record_robot_time(self, iteration: int, rollout: int, seconds: float, robot: str = "") -> None:
        """One execution of a rollout on a robot (its ``robot_time`` row); ValueError for an iteration
        not opened yet or a rollout outside it (nothing recorded)."""
        if not 0 <= int(iteration) <= self.iteration:
            raise ValueError(f"robot time of iteration {iteration}: not opened (open: {self.iteration})")
        k = self.learner.n_rollouts if int(iteration) < self.updates else 1
        if not 0 <= int(rollout) < k:
            raise ValueError(f"robot time of rollout {rollout} of iteration {iteration}: it has {k} rollouts")
        self.robot_time.add(iteration, rollout, seconds, robot)

    # -- reporting ----------------------------------------------------------------------------
    def time_left(self) -> float | None:
        """Estimated seconds to the end, from this process's pace so far (None before an update)."""
        done_here = self.completed_updates - self._resumed_at
        if self._started is None or done_here < 1:
            return None
        pace = (self._clock() - self._started) / done_here
        return pace * (self.updates - self.completed_updates)

    def progress_line(self) -> str:
        """``update u/U: cost …, exploration …, best rollout …, n rollouts[, robot time …], ~T left``
        for the last closed iteration: n = u·K, the rollouts executed so far (what a robot pays), and
        the robot time they took where robot executors report it."""
        u = self.completed_updates
        left = self.time_left()
        eta = "" if left is None else f", ~{format_duration(left)} left"
        robot = f", {format_duration(self.robot_time.total)} of robot time" if self.robot_time else ""
        goal = "" if self.goal_learner is None else f", goal [{', '.join(f'{g:.4g}' for g in self.goal_learner.mean)}]"
        return (
            f"update {u}/{self.updates}: cost {self.costs[-1]:.6g}, exploration {self.exploration[-1]:.4g}, "
            f"best rollout {self.best_rollout_cost[-1]:.6g}{goal}, {u * self.learner.n_rollouts:,} rollouts{robot}{eta}"
        )

    def result(self, *, optimum: float | None = None) -> RunResult:
        """The run's result (after the final evaluation).  The within-5 %/1 % updates, and the rollouts
        and robot time until then, are measured against ``optimum`` J* where given and no robot measured
        the costs, else against the best noiseless cost of the run (``convergence.reference``, the one
        rule; ``convergence["reference"]`` says which); the robot time fields are
        None unless robot executors reported (:meth:`record_robot_time`)."""
        if not self.done:
            raise RuntimeError(f"the run is not done ({len(self.costs)} of {self.updates + 1} costs)")
        lr = self.learner
        mean = lr.mean[None] if self.goal_learner is None else _with_goals(lr.mean[None], self.goal_learner.mean[None])
        final, _ = self.task.evaluate(mean)
        robot = self.robot_time if self.robot_time else None
        not_sent = robot.not_sent(len(self.costs)) if robot else []
        sc = sent_convergence(self.costs, not_sent, optimum, measured_on_robot=robot is not None)
        conv = {k: sc[k] for k in ("converged_at", "decrease_95_at", "settled_1pct_at")}
        conv["rollouts_executed"] = self.updates * lr.n_rollouts + 1
        ref, ref_name = sc["reference_cost"], sc["reference"]
        w5, w1 = sc["within_5pct_at"], sc["within_1pct_at"]
        curve = robot.curve(len(self.costs)) if robot else None
        conv.update(
            within_5pct_at=w5,
            within_1pct_at=w1,
            rollouts_to_5pct=rollouts_at(w5, lr.n_rollouts),
            rollouts_to_1pct=rollouts_at(w1, lr.n_rollouts),
            robot_time_to_5pct=None if curve is None or w5 is None else curve[w5],
            robot_time_to_1pct=None if curve is None or w1 is None else curve[w1],
            reference=ref_name,
            reference_cost=ref,
        )
        return RunResult(
            task=self.task.name,
            variant=self.variant,
            seed=self.config.get("seed"),
            updates=self.updates,
            n_rollouts=lr.n_rollouts,
            lambda_init=lr.lambda_init,
            costs=list(self.costs),
            exploration=list(self.exploration),
            best_rollout_cost=list(self.best_rollout_cost),
            final_theta=lr.final_mean.tolist(),
            constraints=self.task.constraint_report(final.positions[0]),
            optimum=optimum,
            wall_time=self.wall_time,
            convergence=conv,
            robot_time=robot.total if robot else None,
            robot_time_by_robot=robot.by_robot if robot else None,
            cumulative_robot_time=curve,
            measured_constraints=self._measured_constraints(),
            not_sent=not_sent if robot else None,
            solved_pose=solved_pose(self.task.params),
            final_goal=None if self.goal_learner is None else self.goal_learner.mean.tolist(),
        )

    def record_executed(self, iteration: int, rollout: int, positions: np.ndarray) -> None:
        """What the robot did with rollout ``rollout`` of ``iteration`` (executed_trajectories: the N steps,
        the settle phase, the settled state last); the final evaluation's gives the measured figures."""
        if int(iteration) == self.updates and int(rollout) == 0:
            self.final_executed = np.asarray(positions, dtype=float)

    def _measured_constraints(self) -> dict[str, float] | None:
        """The task's figures (:meth:`Task.constraint_report`) of the final movement as the robot executed
        it and came to rest (``measured_motion.settled_report``), None where no robot measured it."""
        if self.final_executed is None:
            return None
        return settled_report(self.task.constraint_report, self.final_executed, self.task.n_steps)

    # -- checkpoints --------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The state after the last closed iteration (JSON-able; floats round-trip exactly)."""
        state = {
            "format": CHECKPOINT_FORMAT,
            "run_id": self.run_id,
            "config": self.config,
            "completed_updates": self.completed_updates,
            "costs": list(self.costs),
            "exploration": list(self.exploration),
            "best_rollout_cost": list(self.best_rollout_cost),
            "learner": self.learner.state_dict(),
        }
        if self.goal_learner is not None:
            state["goal"] = self.goal_learner.state_dict()
        if self.robot_time:  # a run on robots: the robot time so far (an interrupted iteration's is lost)
            state["robot_time"] = self.robot_time.state_dict()
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Continue from ``state`` (of a run of the same configuration; CheckpointError otherwise)."""
        if state.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError(
                f"not a checkpoint of this version (format {state.get('format')!r}, expected {CHECKPOINT_FORMAT!r})"
            )
        saved = state.get("config") or {}
        diff = sorted(k for k in set(saved) | set(self.config) if saved.get(k) != self.config.get(k))
        if diff:
            raise CheckpointError(f"the checkpoint is of another run configuration (differs in {', '.join(diff)})")
        costs, best = list(state["costs"]), list(state["best_rollout_cost"])
        if len(best) != int(state["completed_updates"]) or len(costs) != len(best) or len(best) > self.updates:
            raise CheckpointError("the checkpoint's records are inconsistent")
        try:
            self.learner.load_state_dict(state["learner"])
            if self.goal_learner is not None:
                self.goal_learner.load_state_dict(state["goal"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"the checkpoint's learner state cannot be loaded: {exc}") from None
        self.costs, self.best_rollout_cost = costs, best
        self.exploration = list(state["exploration"])
        self.robot_time = RobotTimeLedger.from_state(state.get("robot_time") or {})
        self.run_id = str(state.get("run_id", self.run_id))
        self.iteration, self.samples = len(costs) - 1, None
        self._resumed_at = len(best)

    def save_checkpoint(self, path: str | Path) -> None:
        """Write :meth:`state_dict` to ``path`` atomically (a kill leaves the previous one or this
        one), readable by the user only (mode 0600)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with open(fd, "w") as f:
            json.dump(self.state_dict(), f)
        os.replace(tmp, path)

    def resume(self, path: str | Path) -> None:
        """Continue after the last completed update saved in ``path`` (see :meth:`load_state_dict`)."""
        self.load_state_dict(read_checkpoint(path))


def _with_goals(theta: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """[θ_k, g_k] per rollout: (K, P) + (K, J) → (K, P + J); per-step θ (K, N, P): g_k at every step."""
    if theta.ndim == 3:
        goals = np.broadcast_to(goals[:, None, :], theta.shape[:2] + goals.shape[1:])
    return np.concatenate([theta, goals], axis=-1)


def read_checkpoint(path: str | Path) -> dict:
    """The state saved in ``path``; CheckpointError naming the file when it cannot be read.
    (cma-es states hold a pickle of pycma's strategy: resume only from files of your own.)"""
    try:
        state = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"cannot read the checkpoint {str(path)!r}: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{str(path)!r} is not a checkpoint of this version (expected format {CHECKPOINT_FORMAT!r})"
        )
    return state

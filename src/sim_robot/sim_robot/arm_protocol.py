"""The sim_arm node's bookkeeping: the simulated arm paced and published, its trajectories, its
reset and its FollowJointTrajectory goals, as joint_trajectory_controller handles them.

No ROS here (numpy, the simulator and the contract's codecs); times are seconds of any monotonic
wall clock, passed in.  The node hands each message to :class:`ArmProtocol` and carries out what
it returns: :class:`JointState` (publish it, and ``/clock`` with its stamp) and :class:`Feedback`
(a goal's desired, actual and error), and executes the goals :meth:`ArmProtocol.take_finished`
gives (their outcome known: an action goal stays ACCEPTED while it moves).  The rules:

* joint states go out every ``every`` steps (1/``rate`` s of simulated time), in
  ``joint_state_order``; a paced arm (``real_time_factor`` r > 0) simulates as many periods as
  the wall clock allows (a late callback catches up), an as-fast-as-possible one (r = 0) only
  while it is :attr:`~ArmProtocol.busy`, repeating its last state every :data:`IDLE_REPEAT` s of
  wall time while it waits;
* a trajectory on the topic or a new goal preempts the active goal; a reset ends it, puts the
  arm at rest at its initial positions and publishes that state at once and once more after the
  reply;
* an active goal is judged each period (:class:`~.trajectory_goal.GoalTracker`), its feedback
  sent every ``feedback_every`` steps and with its outcome; a goal that fails holds the arm;
* the joint states carry the measurement noise of ``joint_state_noise`` (positions) and
  ``joint_state_noise_velocity`` (velocities), :class:`JointStateNoise`; nothing else does (the
  simulation, the goals' judging and their feedback keep the exact state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pi2_msgs_py import cdr, cdr_robot
from pi2_msgs_py.params import ParamError, check_value

from .sim_params import SIM_ARM_PARAMS, simulator_options
from .simulator import ArmSimulator, SimulatorError, TrajectoryCommand
from .trajectory_goal import PREEMPTED, GoalTracker, Outcome, check_goal, goal_tolerances

__all__ = [
    "IDLE_REPEAT",
    "ArmRefused",
    "JointState",
    "JointStateNoise",
    "Feedback",
    "Goal",
    "ArmProtocol",
    "goal_end",
]

IDLE_REPEAT = 0.1
"""Seconds of wall time between repeated joint states of an idle as-fast-as-possible arm."""


class ArmRefused(Exception):
    """The arm cannot start with these parameters (the message says which and why)."""


@dataclass(frozen=True)
class JointState:
    """A joint state to publish: ``data`` (sensor_msgs/JointState, CDR) stamped ``stamp_ns``."""

    stamp_ns: int
    data: bytes


class JointStateNoise:
    """Encoder noise on the published joint states: independent Gaussian noise of standard deviation
    ``position`` on every position and ``velocity`` on every velocity (0: none, the values left as they
    are, bit for bit).  One draw of (2, J) standard normals per stamp, in the order of the stamps, from
    a numpy Generator seeded with ``seed`` (row 0 the positions', row 1 the velocities', so either
    noise is the same whether the other is on); a state published again at the same stamp (the idle
    repeat, the reset state) gets the same noise, as the same measurement sent again.  The arm
    publishes every period of its grid once, in order, so the same seed gives the same noise at the
    same stamps: runs are reproducible.  A value the sim_arm's table refuses raises its ParamError
    (``joint_state_noise``, ``joint_state_noise_velocity``, ``noise_seed``: the parameter, the value,
    what is allowed)."""

    def __init__(self, position: float = 0.0, velocity: float = 0.0, seed: int = 0) -> None:
        names = ("joint_state_noise", "joint_state_noise_velocity", "noise_seed")
        checked = [check_value(SIM_ARM_PARAMS[n], x, convert=True) for n, x in zip(names, (position, velocity, seed))]
        self.position, self.velocity, self.seed = float(checked[0]), float(checked[1]), int(checked[2])
        self._rng = np.random.default_rng(self.seed)
        self._stamp: int | None = None
        self._z = np.zeros((2, 0))

    @property
    def on(self) -> bool:
        return self.position > 0 or self.velocity > 0

    def __call__(self, stamp_ns: int, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q, q̇) of the exact ``q``, ``v`` (J each) at ``stamp_ns`` (new arrays; as given when off)."""
        if not self.on:
            return q, v
        if stamp_ns != self._stamp or self._z.shape[1] != len(q):
            self._stamp, self._z = stamp_ns, self._rng.standard_normal((2, len(q)))
        if self.position > 0:
            q = q + self.position * self._z[0]
        if self.velocity > 0:
            v = v + self.velocity * self._z[1]
        return q, v

    def describe(self) -> str:
        """The noise in words, for the node's first log line ("" when off)."""
        if not self.on:
            return ""
        return (
            f"; joint_states with noise σ {self.position:g} (positions), {self.velocity:g} (velocities), "
            f"seed {self.seed}"
        )


@dataclass(frozen=True)
class Feedback:
    """A goal's feedback over its joints ``joint_names``: ``points`` are (q, q̇) desired, actual and
    their error (desired − actual)."""

    handle: object
    stamp_ns: int
    joint_names: list[str]
    points: tuple[tuple[np.ndarray, np.ndarray], ...]


def goal_end(outcome: Outcome | None, cancel_requested: bool) -> tuple[str, Outcome]:
    """How an executed goal ends -- "canceled", "succeeded" or "aborted" -- with its outcome (every
    goal is executed with its outcome: one executed without is not ours, INVALID_GOAL)."""
    if outcome is None:
        outcome = Outcome("INVALID_GOAL", "goal executed before its outcome was known")
    return ("canceled" if cancel_requested else "succeeded" if outcome.succeeded else "aborted"), outcome


@dataclass
class Goal:
    """The active goal: its handle (opaque), tracker, reference and state columns, next feedback step."""

    handle: object
    tracker: GoalTracker
    ref_cols: np.ndarray
    state_cols: np.ndarray
    next_feedback: int


class ArmProtocol:
    """One simulated arm; see the module docstring."""

    def __init__(
        self,
        sim: ArmSimulator,
        *,
        rate: float,
        joint_state_order: list[str],
        real_time_factor: float,
        action_monitor_rate: float,
        tolerance_defaults: dict[str, float],
        now: float,
        joint_state_noise: float = 0.0,
        joint_state_noise_velocity: float = 0.0,
        noise_seed: int = 0,
    ) -> None:
        self.sim, self.rtf, self.tolerance_defaults = sim, real_time_factor, tolerance_defaults
        try:  # the table's checks and messages (a node's struct has made them already)
            self.noise = JointStateNoise(joint_state_noise, joint_state_noise_velocity, noise_seed)
        except ParamError as exc:
            raise ArmRefused(str(exc)) from None
        every = 1.0 / (rate * sim.h)
        if abs(every - round(every)) > 1e-9:
            raise ArmRefused(f"parameter 'rate' must divide the model's {1 / sim.h:g} steps/s; got {rate}")
        self.every = int(round(every))
        names = list(joint_state_order) if joint_state_order else list(sim.joint_names)
        missing = [n for n in sim.joint_names if n not in names]
        if missing or len(set(names)) != len(names):
            raise ArmRefused(
                f"parameter 'joint_state_order' must name every joint of the model "
                f"({', '.join(sim.joint_names)}) once, plus any extra names; got {names}"
            )
        self.state_names = names
        self._encoder = cdr_robot.JointStateEncoder(names)
        self._cols = np.array([names.index(n) for n in sim.joint_names])
        self.feedback_every = max(1, int(round(1.0 / (action_monitor_rate * sim.h))))
        self.goal: Goal | None = None
        self._finished: list[tuple[object, Outcome]] = []  # executed (result set) by the node's next poll
        self.goals = self.trajectories = 0
        self._wall0, self._step0 = now, 0
        self._last_publish = 0.0
        self._repeat = False

    @classmethod
    def from_params(cls, p, *, now: float) -> ArmProtocol:
        """The arm of the sim_arm's parameters ``p`` (a SimArmParams); ArmRefused says why not."""
        try:
            sim = ArmSimulator(**simulator_options(p))
        except SimulatorError as exc:
            raise ArmRefused(f"parameter 'model'/'joints'/'initial_positions': {exc}") from None
        defaults = {
            "default_path": p.path_tolerance,
            "default_goal": p.goal_tolerance,
            "stopped_velocity": p.stopped_velocity_tolerance,
            "default_goal_time": p.goal_time,
        }
        return cls(
            sim,
            rate=p.rate,
            joint_state_order=p.joint_state_order,
            real_time_factor=p.real_time_factor,
            action_monitor_rate=p.action_monitor_rate,
            tolerance_defaults=defaults,
            now=now,
            joint_state_noise=p.joint_state_noise,
            joint_state_noise_velocity=p.joint_state_noise_velocity,
            noise_seed=p.noise_seed,
        )

    @property
    def timer_period(self) -> float:
        """Seconds of wall time between the node's polls."""
        return 0.002 if self.rtf == 0 else min(0.01, self.every * self.sim.h / self.rtf)

    def summary(self, model: str, rate: float, topic: str, served: str) -> str:
        """The node's first log line (``topic``: the trajectory topic; ``served``: the action's)."""
        sim = self.sim
        mode = "as fast as it can" if self.rtf == 0 else f"at {self.rtf:g}x real time"
        return (
            f"sim_arm {model}: joints {', '.join(sim.joint_names)} ({sim.command_interface} interface "
            f"on {', '.join(sim.driven_names)}), {rate:g} Hz, {mode}; trajectories on {topic}{served}"
            f"{self.noise.describe()}"
        )

    @property
    def busy(self) -> bool:
        return self.sim.busy or self.goal is not None

    # -- time and joint states ---------------------------------------------------------------------
    def state(self, now: float) -> JointState:
        """The arm's joint state now, as measured (every joint of ``joint_state_order``, with the
        noise of :attr:`noise`; others 0)."""
        n = len(self.state_names)
        q, v, e = np.zeros(n), np.zeros(n), np.zeros(n)
        stamp = self.sim.time_ns
        q[self._cols], v[self._cols] = self.noise(stamp, self.sim.positions, self.sim.velocities)
        e[self._cols] = self.sim.efforts
        self._last_publish = now
        return JointState(stamp, self._encoder.encode(stamp, q, v, e))

    def advance(self, n_periods: int, now: float) -> list[JointState | Feedback]:
        """Simulate ``n_periods`` publishing periods: each one's joint state and goal feedback."""
        out: list[JointState | Feedback] = []
        for _ in range(n_periods):
            self.sim.advance(self.every)
            out.append(self.state(now))
            if self.goal is not None:
                out += self._follow_goal()
        return out

    def periods_due(self, now: float) -> int:
        """A paced arm: the periods the wall clock allows now."""
        target = self._step0 + int((now - self._wall0) * self.rtf / self.sim.h)
        return max(0, (target - self.sim.step) // self.every)

    def idle(self, now: float) -> list[JointState]:
        """An as-fast-as-possible arm that is not busy: its state again, alive with time standing still."""
        if self.busy or not (self._repeat or now - self._last_publish > IDLE_REPEAT):
            return []
        self._repeat = False
        return [self.state(now)]

    # -- trajectories and reset ----------------------------------------------------------------------
    def command(self, d: cdr.JointTrajectoryData) -> tuple[int, int]:
        """Run trajectory ``d`` (stamp 0: now, else its start on the arm's clock); its first and last step."""
        cmd = TrajectoryCommand(
            tuple(d.joint_names),
            d.times,
            d.positions,
            d.velocities if d.velocities.size else None,
            d.accelerations if d.accelerations.size else None,
        )
        start = None if d.stamp_ns == 0 else int(round(d.stamp_ns / self.sim.h_ns))
        return self.sim.command(cmd, start)

    def on_trajectory(self, d: cdr.JointTrajectoryData) -> None:
        """A trajectory on the topic (SimulatorError or ValueError: rejected); it preempts the goal."""
        self.command(d)
        self.end_goal("INVALID_GOAL", "Current goal cancelled: a trajectory came on the topic.")
        self.trajectories += 1

    def reset(self, now: float) -> tuple[JointState, str]:
        """The arm at rest at its initial positions: the state to publish now and the reply's message."""
        self.end_goal("INVALID_GOAL", "Current goal cancelled: the simulation was reset.")
        self.sim.reset()  # the step count stays on the publishing grid (whole periods only)
        self._repeat = True  # and once more right after the reply: a client may wait for a state after it
        state = self.state(now)
        return state, f"at rest at {self.sim.positions.tolist()} on the arm's clock at {self.sim.time_ns} ns"

    # -- goals -------------------------------------------------------------------------------------------
    def check_goal(self, g) -> None:
        """A goal (``trajectory_action.read_goal``) joint_trajectory_controller would accept; GoalRejected if not."""
        tr = g.trajectory
        check_goal(
            self.sim.controlled_names,
            tr.joint_names,
            tr.times,
            tr.stamp_ns,
            self.sim.time_ns,
            g.path_tolerance + g.goal_tolerance,
        )

    def accept(self, handle: object, g) -> bool:
        """Goal ``g`` accepted (``handle``: opaque): it preempts the active one and starts (True), or
        it cannot start (False: its outcome is known, to be executed at once)."""
        names = list(g.trajectory.joint_names)
        self.end_goal("INVALID_GOAL", PREEMPTED)
        try:
            start, end = self.command(g.trajectory)
        except (SimulatorError, ValueError) as exc:
            self._finished.append((handle, Outcome("INVALID_GOAL", str(exc))))
            return False
        tol = goal_tolerances(
            names, g.path_tolerance, g.goal_tolerance, g.goal_time_tolerance, **self.tolerance_defaults
        )
        ref_cols = np.array([self.sim.controlled_names.index(n) for n in names])  # the reference's columns
        state_cols = np.array([self.sim.joint_names.index(n) for n in names])  # the joint states' columns
        final = self.sim.reference(end)[0][ref_cols]
        tracker = GoalTracker(names, tol, start, end, self.sim.h, final)
        self.goal = Goal(handle, tracker, ref_cols, state_cols, self.sim.step)
        self.goals += 1
        return True

    def cancel(self, handle: object) -> None:
        """The client cancels goal ``handle``: the arm holds where it is (if it is the active goal)."""
        if self.goal is not None and self.goal.handle is handle:
            self.sim.hold()
            self.end_goal("SUCCESSFUL", "Goal cancelled by the client.")

    def _follow_goal(self) -> list[Feedback]:
        g, step = self.goal, self.sim.step
        q_r, v_r = self.sim.reference(step)
        q, v = self.sim.positions, self.sim.velocities
        desired, actual = (q_r[g.ref_cols], v_r[g.ref_cols]), (q[g.state_cols], v[g.state_cols])
        outcome = g.tracker.check(step, desired, actual)
        out = []
        if step >= g.next_feedback or outcome is not None:
            g.next_feedback = step + self.feedback_every
            error = (desired[0] - actual[0], desired[1] - actual[1])
            out.append(Feedback(g.handle, self.sim.time_ns, g.tracker.joint_names, (desired, actual, error)))
        if outcome is not None:
            if not outcome.succeeded:
                self.sim.hold()
            self.end_goal(outcome.code, outcome.text)
        return out

    def end_goal(self, code: str, text: str) -> None:
        """End the active goal (if any) with ``code``; it is executed with the next take_finished."""
        if self.goal is None:
            return
        g, self.goal = self.goal, None
        self._finished.append((g.handle, g.tracker.end(code, text)))

    def take_finished(self) -> list[tuple[object, Outcome]]:
        """The goals whose outcome is known, in order, to be executed now (each once)."""
        out, self._finished = self._finished, []
        return out

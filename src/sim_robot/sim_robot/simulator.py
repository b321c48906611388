"""A MuJoCo arm tracking JointTrajectory commands the way a ros2_control joint_trajectory_controller
does on the robot's command interface (pure: numpy and mujoco, no ROS).

Any arm model (MJCF or URDF, loaded by :mod:`robot_model.description`): with no actuators, with motors
(torque = gear·gain·ctrl, within ctrlrange / forcerange), with position servos (MuJoCo's
``<position>``), or with the package's PD effort loops.  The controller drives ``joints`` (the task's);
the model's other joints are simulated as the model says (a cart on a slide, a box on a free joint),
or held at their initial position where the model has an actuator for them (a gripper).  Gravity is
the model's.  At every physics step s (timestep h) the reference (q_r, q̇_r, q̈_r) is sampled from the
trajectory at t = s·h − t_start (:mod:`.interpolation`), and per joint:

* ``command_interface: effort`` (the default, unless every driven joint has a position servo):
  τ = clip(τ_id(q_r, q̇_r, q̈_r) + K_p (q_r − q) + K_d (q̇_r − q̇), −τ_max, τ_max), with τ_id MuJoCo's
  inverse dynamics along the reference (inertia, gravity, Coriolis and the joints' damping), K_p =
  M_jj ω², K_d = 2 M_jj ω (critically damped at ω = 2π·``gains_frequency``, M_jj the joint-space
  inertia at the initial pose) and τ_max the model's effort limit (:func:`joint_effort_limit`); it goes
  to the joint's motor (ctrl = τ / (gain·gear)) or, on a joint without actuator, is applied directly.
  On the package's arms (each actuator a PD loop, force = ctrl − K_p q − K_d q̇ clamped to its
  forcerange, K_p and K_d the model's) the law stays theirs, so that their costs do not change:
  ctrl = τ_ff + K_p q_r + K_d q̇_r with τ_ff = diag(M(0)) q̈_r + b q̇_r, a decoupled nominal model.
* ``command_interface: position``: the joint's position servo gets ctrl = q_r; a joint without one
  has an ideal position interface (it is where the reference says, as a mock ros2_control system).

Time is an integer step count, so that a trajectory started on step s₀ sees exactly the same
reference wherever s₀ lies: the same command from the same state gives the same motion, bit for
bit.  :meth:`ArmSimulator.reset` puts the arm at rest at given positions, every other body where the
model puts it, with the controller holding and every other piece of state (solver warm start)
cleared: an exact start state.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from robot_model.description import DescriptionError, joint_effort_limit, load_model

from .interpolation import sample_trajectory
from .joint_map import JointMap, JointMapError, actuator_kind, default_interface, map_joints
from .sim_params import COMMAND_INTERFACES, MODELS, SIM_ARM_PARAMS

__all__ = [
    "ArmSimulator",
    "TrajectoryCommand",
    "MODELS",
    "model_path",
    "SimulatorError",
    "COMMAND_INTERFACES",
    "DEFAULT_GAINS_FREQUENCY",
    "actuator_kind",
    "default_interface",
]

DEFAULT_GAINS_FREQUENCY = SIM_ARM_PARAMS["gains_frequency"].default  # Hz: the effort interface's PD loop
_MODEL_DIR = Path(__file__).resolve().parent / "models"


class SimulatorError(ValueError):
    """A model or command the arm cannot take (unknown joints, bad shapes); the message says why."""


def model_path(model: str) -> Path:
    """The MJCF file of one of :data:`MODELS`, or ``model`` itself when it is a path to a file."""
    if model in MODELS:
        return _MODEL_DIR / f"{model}.xml"
    path = Path(model)
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "does not exist" if not path.exists() else "is not a file"
        looks_like_a_path = path.suffix.lower() in (".xml", ".urdf", ".mjcf") or len(path.parts) > 1
        raise SimulatorError(
            (f"the file {str(path.resolve())!r} {what}; " if looks_like_a_path else "")
            + f"model must be one of {', '.join(MODELS)} or an MJCF or URDF file; got {model!r}"
        )
    return path


@dataclass(frozen=True, eq=False)
class TrajectoryCommand:
    """A JointTrajectory as the controller takes it: ``joint_names`` (J, any subset of the arm's
    joints, any order), point ``times`` (N,) since the start, ``positions`` (N, J), and
    ``velocities`` / ``accelerations`` (N, J) or None."""

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice where the indices are consecutive (numpy reads a slice faster than a list of indices)."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class ArmSimulator:
    """One arm: ``reset``, ``command`` a trajectory from a step on, ``advance`` the physics.

    ``joints``: the joints the trajectory controller drives (its ``joints`` parameter; the task's
    joints, any subset of the model's hinge and slide joints; default: those with an actuator, or all
    of them when the model has none).  ``command_interface``: ``effort`` or ``position`` (default
    :func:`default_interface`).  ``gains_frequency``: the effort interface's PD loop, ω = 2π·f (Hz).
    ``settle_time``: after its last point a trajectory keeps the arm "busy" this long, and then for
    as long as some controlled joint moves faster than ``rest_velocity`` (at most ``max_settle`` more
    seconds), so that an as-fast-as-possible driver simulates the end of a movement but no idle time.
    """

    def __init__(
        self,
        model: str = "arm_3dof",
        initial_positions: Sequence[float] | None = None,
        *,
        joints: Sequence[str] | None = None,
        command_interface: str = "",
        gains_frequency: float = DEFAULT_GAINS_FREQUENCY,
        meshes: str = "error",
        settle_time: float = 0.02,
        rest_velocity: float = 1e-3,
        max_settle: float = 2.0,
    ) -> None:
        path = model_path(model)
        try:
            self.model, _ = load_model(path, meshes=meshes)
        except DescriptionError as exc:
            raise SimulatorError(str(exc)) from None
        m = self.model
        self.data = mujoco.MjData(m)
        self.path = path
        self.h = float(m.opt.timestep)
        self.h_ns = int(round(self.h * 1e9))
        if abs(self.h_ns - self.h * 1e9) > 1e-3:
            raise SimulatorError(f"model timestep {self.h} s is not a whole number of ns")
        try:
            jm = map_joints(m, joints, command_interface, f"model {str(path)!r}")
        except JointMapError as exc:
            raise SimulatorError(str(exc)) from None
        #: every hinge and slide joint of the model (joint_states); free and ball joints are simulated, not published
        self.joint_names = jm.joint_names
        self._qadr, self._dadr = jm.qadr, jm.dadr
        self._index = {n: k for k, n in enumerate(self.joint_names)}
        self.command_interface = jm.command_interface
        self.controlled_names = jm.controlled_names
        self.driven_names = jm.driven_names
        self._cidx = {n: c for c, n in enumerate(self.controlled_names)}
        ctrl_joint = jm.controlled
        self._cq, self._cv = self._qadr[ctrl_joint], self._dadr[ctrl_joint]
        self._set_up_actuation(jm, ctrl_joint)
        self.gains_frequency = float(gains_frequency)
        self.settle_steps = int(round(settle_time / self.h))
        self.max_settle_steps = int(round(max_settle / self.h))
        self.rest_velocity = float(rest_velocity)
        self.step = 0
        self.initial_positions = self._positions(
            initial_positions if initial_positions is not None else m.qpos0[self._qadr], "initial_positions"
        )
        self.effort_kp = self.effort_kd = np.zeros(len(self._eff_cols))
        self.reset()
        # PD gains of the effort law, fixed at the initial pose: k_p = M_jj ω², k_d = 2 M_jj ω (critical damping)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, M)
        omega = 2.0 * math.pi * self.gains_frequency
        inertia = np.diag(M)[self._cv[self._eff_cols]]
        self.effort_kp, self.effort_kd = inertia * omega**2, 2.0 * inertia * omega
        self.reset()

    def _set_up_actuation(self, jm: JointMap, ctrl_joint: np.ndarray) -> None:
        """Each mode's columns (of the controlled joints) and actuators, the PD loops' gains and
        feed-forward model, the effort limits, and the model of the inverse dynamics."""
        m, cols, actuators = self.model, jm.cols, jm.actuators
        # the package's arms: each actuator a PD loop (force = ctrl - kp q - kd q̇); the law of the module docstring
        pd_order = np.argsort(actuators("pd_loop"), kind="stable")
        self._pd_cols, self._pd_acts = cols("pd_loop")[pd_order], actuators("pd_loop")[pd_order]
        self.kp = -m.actuator_biasprm[self._pd_acts, 1].copy()  # per PD-loop actuator
        self.kd = -m.actuator_biasprm[self._pd_acts, 2].copy()
        mujoco.mj_forward(m, self.data)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, M)
        pd_dofs = self._cv[self._pd_cols]
        self.ff_inertia = np.diag(M)[pd_dofs]
        self.ff_damping = m.dof_damping[pd_dofs]
        # effort interface on motors or on joints without actuators: inverse dynamics + PD
        self._eff_cols = cols("motor", "applied")
        self._motor_cols, self._motor_acts = cols("motor"), actuators("motor")
        self._motor_scale = m.actuator_gainprm[self._motor_acts, 0] * m.actuator_gear[self._motor_acts, 0]
        self._applied_cols = cols("applied")
        self._applied_dofs = self._cv[self._applied_cols]
        self._servo_cols, self._servo_acts = cols("servo"), actuators("servo")
        self._ideal_cols = cols("ideal")
        self.effort_max = np.array([joint_effort_limit(m, j) for j in jm.scalar])
        self.torque_max = self.effort_max  # per joint (the PD loops' forcerange on the package's arms)
        self._tau_max = self.effort_max[ctrl_joint[self._eff_cols]]
        self._tau_min = -self._tau_max
        self._eq, self._ev = _index(self._cq[self._eff_cols]), _index(self._cv[self._eff_cols])
        self._motor_gain = 1.0 / self._motor_scale  # ctrl per joint torque
        self._has_motor, self._has_applied = bool(len(self._motor_acts)), bool(len(self._applied_cols))
        # MjData's arrays are views that live as long as the data: looked up once, not at every step
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._ctrl_view, self._applied_view = self.data.ctrl, self.data.qfrc_applied
        self._motor_in_eff = np.searchsorted(self._eff_cols, self._motor_cols)
        self._applied_in_eff = np.searchsorted(self._eff_cols, self._applied_cols)
        # inverse dynamics without constraints: the feed-forward does not push against limits or contacts
        self._pd_only = (
            np.array_equal(self._pd_acts, np.arange(m.nu))
            and len(self._pd_acts) == len(jm.modes)
            and not len(self._eff_cols)
        )
        self._inverse_model = copy.deepcopy(m)
        self._inverse_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self._inverse = mujoco.MjData(self._inverse_model)

    # -- state ---------------------------------------------------------------------------------
    def _positions(self, values, what: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float)
        if arr.shape != (len(self.joint_names),) or not np.all(np.isfinite(arr)):
            raise SimulatorError(
                f"{what} must be {len(self.joint_names)} finite numbers (joints "
                f"{', '.join(self.joint_names)}), got {list(np.atleast_1d(values))}"
            )
        return arr

    def reset(self, positions: Sequence[float] | None = None) -> None:
        """At rest at ``positions`` (per joint of :attr:`joint_names`; default: the initial positions), every
        other body (free joints: objects) where the model puts it, the controller holding, no trajectory,
        every solver state cleared.  The step count (the clock) keeps running."""
        q = self.initial_positions if positions is None else self._positions(positions, "positions")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q
        mujoco.mj_forward(self.model, self.data)
        self._hold = self.data.qpos[self._cq].copy()  # per controlled joint: held without a trajectory
        self._ref_start = 0  # step of the first row of the reference
        C = len(self.controlled_names)
        self._ctrl = np.zeros((0, len(self._pd_acts)))  # PD-loop actuator controls, one row per step
        self._ref_q = np.zeros((0, C))
        self._ref_v = np.zeros((0, C))
        self._ff = np.zeros((0, len(self._eff_cols)))
        self._end_step = -1  # step of the trajectory's last point (-1: none)
        self._set_hold()

    def _set_hold(self) -> None:
        self._hold_ctrl = self.kp * self._hold[self._pd_cols]
        self._hold_v = np.zeros_like(self._hold)
        if len(self._eff_cols):
            tau_id = self._inverse_dynamics(self._hold[None], self._hold_v[None], self._hold_v[None])[0]
            self._hold_ff = tau_id + self.effort_kp * self._hold[self._eff_cols]
        self._apply_hold_outputs()

    def _apply_hold_outputs(self) -> None:
        d = self.data
        if len(self._servo_acts):
            d.ctrl[self._servo_acts] = self._hold[self._servo_cols]
        if len(self._ideal_cols):
            d.qpos[self._cq[self._ideal_cols]] = self._hold[self._ideal_cols]
            d.qvel[self._cv[self._ideal_cols]] = 0.0

    def _inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ (S, E) that moves the effort-law joints along (q, q̇, q̈) (S, C), gravity, Coriolis and the
        model's damping included, constraints (limits, contacts) not, the other joints where they are now."""
        m, inv = self._inverse_model, self._inverse
        out = np.empty((len(q), len(self._eff_cols)))
        dofs = self._cv[self._eff_cols]
        qpos, qvel, qacc, tau = inv.qpos, inv.qvel, inv.qacc, inv.qfrc_inverse
        base = self.data.qpos.copy()
        qvel[:] = 0.0
        qacc[:] = 0.0
        cq, cv = self._cq, self._cv
        for s in range(len(q)):
            qpos[:] = base
            qpos[cq] = q[s]
            qvel[cv] = v[s]
            qacc[cv] = a[s]
            mujoco.mj_inverse(m, inv)
            out[s] = tau[dofs]
        return out

    @property
    def positions(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.data.qvel[self._dadr].copy()

    @property
    def efforts(self) -> np.ndarray:
        """Joint torques (forces on slide joints) applied by the controller, after the clamp, per joint."""
        return self.data.qfrc_actuator[self._dadr] + self.data.qfrc_applied[self._dadr]

    @property
    def time_ns(self) -> int:
        return self.step * self.h_ns

    @property
    def busy(self) -> bool:
        """A trajectory is pending or running, or its movement has not settled yet."""
        if self._end_step < 0:
            return False
        if self.step <= self._end_step + self.settle_steps:
            return True
        if self.step > self._end_step + self.settle_steps + self.max_settle_steps:
            return False
        return bool(np.max(np.abs(self.data.qvel[self._cv]), initial=0.0) > self.rest_velocity)

    def desired(self, step: int) -> np.ndarray:
        """The controller's reference position per controlled joint (:attr:`controlled_names`) at ``step``."""
        return self.reference(step)[0]

    def reference(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The controller's reference (q_r, q̇_r) per controlled joint (:attr:`controlled_names`) at ``step``."""
        i = step - self._ref_start
        if 0 <= i < len(self._ref_q):
            return self._ref_q[i].copy(), self._ref_v[i].copy()
        return self._hold.copy(), np.zeros_like(self._hold)

    def hold(self) -> None:
        """Drop the trajectory and hold the controlled joints where they are now, at rest (a controller's stop)."""
        self._hold = self.data.qpos[self._cq].copy()
        self._ref_start, self._end_step = self.step, self.step
        self._ctrl = np.zeros((0, len(self._pd_acts)))
        self._ref_q = np.zeros((0, len(self._hold)))
        self._ref_v = np.zeros((0, len(self._hold)))
        self._ff = np.zeros((0, len(self._eff_cols)))
        self._set_hold()

    # -- commands ------------------------------------------------------------------------------
    def command(self, traj: TrajectoryCommand, start_step: int | None = None) -> tuple[int, int]:
        """Replace the current trajectory with ``traj`` starting on ``start_step`` (default: now);
        returns the steps of its start and of its last point.

        A start in the past is honoured as joint_trajectory_controller does: the reference is
        sampled at (now − start), so the arm joins the trajectory where it should be by now.  The
        first segment starts at rest from the reference at the time of the command; controlled
        joints the command does not name hold their reference.
        """
        names = tuple(traj.joint_names)
        unknown = [n for n in names if n not in self._cidx]
        if unknown or len(set(names)) != len(names) or not names:
            raise SimulatorError(
                f"trajectory joint names {list(names)}: each must be one of this arm's "
                f"joints {', '.join(self.controlled_names)}, once"
            )
        times = np.asarray(traj.times, dtype=float)
        N, Jc = len(times), len(names)
        arrays = {}
        for field in ("positions", "velocities", "accelerations"):
            a = getattr(traj, field)
            if a is None or np.size(a) == 0:
                arrays[field] = None
                continue
            a = np.asarray(a, dtype=float)
            if a.shape != (N, Jc) or not np.all(np.isfinite(a)):
                raise SimulatorError(f"trajectory {field} must be finite, of shape ({N}, {Jc}); got {a.shape}")
            arrays[field] = a
        if arrays["positions"] is None or N == 0:
            raise SimulatorError("trajectory has no points with positions")
        if not np.all(np.isfinite(times)) or times[0] <= 0 or np.any(np.diff(times) <= 0):
            raise SimulatorError("trajectory time_from_start must be > 0 and strictly increasing")
        now = self.step
        start = now if start_step is None else int(start_step)
        q_hold = self.desired(now)
        cols = np.array([self._cidx[n] for n in names])
        end = start + int(math.ceil(times[-1] / self.h - 1e-9))
        first = max(start, now)
        steps = np.arange(first, end + 1)
        t = (steps - start) * self.h
        q, qd, qdd = sample_trajectory(
            t,
            (q_hold[cols], np.zeros(Jc), np.zeros(Jc)),
            times,
            arrays["positions"],
            arrays["velocities"],
            arrays["accelerations"],
        )
        ref_q = np.repeat(q_hold[None], len(steps), axis=0)
        ref_v = np.zeros_like(ref_q)
        ref_a = np.zeros_like(ref_q)
        ref_q[:, cols], ref_v[:, cols], ref_a[:, cols] = q, qd, qdd
        pc = self._pd_cols
        ff = self.ff_inertia * ref_a[:, pc] + self.ff_damping * ref_v[:, pc]
        self._ctrl = ff + self.kp * ref_q[:, pc] + self.kd * ref_v[:, pc]
        if len(self._eff_cols):  # per step: τ_id + K_p q_r + K_d q̇_r, the part of the law known in advance
            e = self._eff_cols
            tau_id = self._inverse_dynamics(ref_q, ref_v, ref_a)
            self._ff = tau_id + self.effort_kp * ref_q[:, e] + self.effort_kd * ref_v[:, e]
        self._ref_q, self._ref_v = ref_q, ref_v
        self._ref_start = first
        # before the start the controller holds where it is; from the end on, the last point
        self._hold = q_hold.copy()
        self._final = ref_q[-1].copy()
        self._end_step = end
        self._set_hold()
        return start, end

    def _advance_pd_loops(self, n_steps: int) -> None:
        """:meth:`advance` when every actuator is a PD loop of a controlled joint (the package's arms): their
        control rows only, the same numbers as the general loop, without its bookkeeping."""
        m, d = self.model, self.data
        ctrl, start, rows = self._ctrl, self._ref_start, len(self._ref_q)
        for _ in range(n_steps):
            i = self.step - start
            if 0 <= i < rows:
                d.ctrl[:] = ctrl[i]
            else:
                if i >= rows and rows:  # the trajectory is over: hold its last point from now on
                    self._hold = self._final
                    self._ctrl = ctrl = np.zeros((0, m.nu))
                    self._ref_q = self._ref_v = np.zeros((0, len(self._hold)))
                    self._set_hold()
                    rows = 0
                d.ctrl[:] = self._hold_ctrl
            mujoco.mj_step(m, d)
            self.step += 1

    def _effort(self, base: np.ndarray) -> None:
        """τ = clip(base − K_p q − K_d q̇) with base = τ_id + K_p q_r + K_d q̇_r of this step, onto the motors'
        ctrl and the applied forces."""
        tau = base - self.effort_kp * self._qpos[self._eq] - self.effort_kd * self._qvel[self._ev]
        np.minimum(tau, self._tau_max, out=tau)
        np.maximum(tau, self._tau_min, out=tau)
        if self._has_motor:
            self._ctrl_view[self._motor_acts] = tau[self._motor_in_eff] * self._motor_gain
        if self._has_applied:
            self._applied_view[self._applied_dofs] = tau[self._applied_in_eff]

    def advance(self, n_steps: int) -> None:
        """Simulate ``n_steps`` physics steps under the controller."""
        if self._pd_only:
            return self._advance_pd_loops(int(n_steps))
        m, d = self.model, self.data
        ctrl, start, rows = self._ctrl, self._ref_start, len(self._ref_q)
        out, pd, servo, effort = self._ctrl_view, self._pd_acts, self._servo_acts, len(self._eff_cols)
        has_pd, has_servo, ideal = bool(len(pd)), bool(len(servo)), self._ideal_cols
        servo_ref = self._ref_q[:, self._servo_cols] if has_servo else None
        iq, iv = self._cq[ideal], self._cv[ideal]
        for _ in range(int(n_steps)):
            i = self.step - start
            if 0 <= i < rows:
                if has_pd:
                    out[pd] = ctrl[i]
                if has_servo:
                    out[servo] = servo_ref[i]
                if effort:
                    self._effort(self._ff[i])
            else:
                if i >= rows and rows:  # the trajectory is over: hold its last point from now on
                    self._hold = self._final
                    self._ctrl = ctrl = np.zeros((0, len(pd)))
                    self._ref_q = np.zeros((0, len(self._hold)))
                    self._ref_v = np.zeros((0, len(self._hold)))
                    self._ff = np.zeros((0, effort))
                    self._set_hold()  # the servos' ctrl: the last point
                    rows = 0
                if has_pd:
                    out[pd] = self._hold_ctrl
                if effort:
                    self._effort(self._hold_ff)
            mujoco.mj_step(m, d)
            self.step += 1
            if len(ideal):  # an ideal position interface: the joints are where the reference says
                j = self.step - start
                if 0 <= j < rows:
                    self._qpos[iq] = self._ref_q[j, ideal]
                    self._qvel[iv] = self._ref_v[j, ideal]
                else:  # before the start: the hold; after the end: the last point
                    self._qpos[iq] = (self._final if rows and j >= rows else self._hold)[ideal]
                    self._qvel[iv] = 0.0

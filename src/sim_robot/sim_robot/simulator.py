"""A MuJoCo arm tracking JointTrajectory commands the way a ros2_control joint_trajectory_controller
with an effort interface does (pure: numpy and mujoco, no ROS).

Controller, at every physics step s (timestep h: 2 ms, a 500 Hz controller, in the package's models), with the reference
(q_r, q̇_r, q̈_r) sampled from the trajectory at t = s·h − t_start (:mod:`.interpolation`):

    τ = clip(τ_ff + K_p (q_r − q) + K_d (q̇_r − q̇), −τ_max, τ_max)
    τ_ff = diag(M(0)) q̈_r + b q̇_r

K_p, K_d and τ_max are the model's (each actuator: force = ctrl − K_p q − K_d q̇ clamped to its
forcerange, with ctrl = τ_ff + K_p q_r + K_d q̇_r, so MuJoCo applies the law and the clamp).  The
feed-forward knows only a decoupled nominal model: the diagonal of the joint-space inertia at q = 0
(rotor inertia included) and the joints' viscous damping b; coupling, Coriolis forces and friction
are left to the feedback, so the arm lags where the movement is fast, and saturates where τ_max is
reached.

Time is an integer step count, so that a trajectory started on step s₀ sees exactly the same
reference wherever s₀ lies: the same command from the same state gives the same motion, bit for
bit.  :meth:`ArmSimulator.reset` puts the arm at rest at given positions with the controller
holding them and every other piece of state (solver warm start) cleared: an exact start state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .interpolation import sample_trajectory

__all__ = ["ArmSimulator", "TrajectoryCommand", "MODELS", "model_path", "SimulatorError"]

MODELS = ("arm_2dof", "arm_3dof")
_MODEL_DIR = Path(__file__).resolve().parent / "models"


class SimulatorError(ValueError):
    """A command the arm cannot take (unknown joints, bad shapes); the message says why."""


def model_path(model: str) -> Path:
    """The MJCF file of one of :data:`MODELS`, or ``model`` itself when it is a path to a file."""
    if model in MODELS:
        return _MODEL_DIR / f"{model}.xml"
    path = Path(model)
    if not path.is_file():
        raise SimulatorError(f"model must be one of {', '.join(MODELS)} or an MJCF file; got {model!r}")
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


class ArmSimulator:
    """One arm: ``reset``, ``command`` a trajectory from a step on, ``advance`` the physics.

    ``settle_time``: after its last point a trajectory keeps the arm "busy" this long, and then for
    as long as some joint moves faster than ``rest_velocity`` (at most ``max_settle`` more seconds),
    so that an as-fast-as-possible driver simulates the end of a movement but no idle time.
    """

    def __init__(
        self,
        model: str = "arm_3dof",
        initial_positions: Sequence[float] | None = None,
        *,
        settle_time: float = 0.02,
        rest_velocity: float = 1e-3,
        max_settle: float = 2.0,
    ) -> None:
        path = model_path(model)
        try:
            self.model = mujoco.MjModel.from_xml_path(str(path))
        except Exception as exc:  # mujoco raises ValueError with the parser's message
            raise SimulatorError(f"model {str(path)!r} could not be loaded: {exc}") from None
        m = self.model
        self.data = mujoco.MjData(m)
        if m.nu != m.njnt or any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in range(m.njnt)):
            raise SimulatorError(f"model {str(path)!r} must have hinge joints only, one actuator each")
        self.joint_names = tuple(m.joint(j).name for j in range(m.njnt))
        self._act_joint = np.array([m.actuator_trnid[i, 0] for i in range(m.nu)])  # joint of actuator i
        if sorted(self._act_joint.tolist()) != list(range(m.njnt)):
            raise SimulatorError(f"model {str(path)!r}: every joint needs exactly one actuator")
        self.h = float(m.opt.timestep)
        self.h_ns = int(round(self.h * 1e9))
        if abs(self.h_ns - self.h * 1e9) > 1e-3:
            raise SimulatorError(f"model timestep {self.h} s is not a whole number of ns")
        J = m.njnt
        dof = m.jnt_dofadr
        self.kp = -m.actuator_biasprm[:, 1].copy()  # per actuator
        self.kd = -m.actuator_biasprm[:, 2].copy()
        self.torque_max = m.actuator_forcerange[:, 1].copy()
        mujoco.mj_forward(m, self.data)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, self.data, M)
        self.ff_inertia = np.diag(M)[dof][self._act_joint]  # per actuator
        self.ff_damping = m.dof_damping[dof][self._act_joint]
        self.settle_steps = int(round(settle_time / self.h))
        self.max_settle_steps = int(round(max_settle / self.h))
        self.rest_velocity = float(rest_velocity)
        self.step = 0
        self._index = {n: j for j, n in enumerate(self.joint_names)}
        self.initial_positions = self._positions(
            initial_positions if initial_positions is not None else np.zeros(J), "initial_positions"
        )
        self.reset()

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
        """At rest at ``positions`` (default: the initial positions), the controller holding them,
        no trajectory, every solver state cleared.  The step count (the clock) keeps running."""
        q = self.initial_positions if positions is None else self._positions(positions, "positions")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.model.jnt_qposadr] = q
        mujoco.mj_forward(self.model, self.data)
        self._hold = q.copy()  # per joint: what the controller holds without a trajectory
        self._ref_start = 0  # step of the first row of _ctrl
        self._ctrl = np.zeros((0, self.model.nu))  # one control row per step of the current trajectory
        self._ref_q = np.zeros((0, len(q)))
        self._ref_v = np.zeros((0, len(q)))
        self._end_step = -1  # step of the trajectory's last point (-1: none)
        self._set_hold_ctrl()

    def _set_hold_ctrl(self) -> None:
        self._hold_ctrl = self.kp * self._hold[self._act_joint]

    @property
    def positions(self) -> np.ndarray:
        return self.data.qpos[self.model.jnt_qposadr].copy()

    @property
    def velocities(self) -> np.ndarray:
        return self.data.qvel[self.model.jnt_dofadr].copy()

    @property
    def efforts(self) -> np.ndarray:
        """Joint torques applied by the actuators (after the clamp), per joint."""
        out = np.zeros(len(self.joint_names))
        out[self._act_joint] = self.data.actuator_force
        return out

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
        return bool(np.max(np.abs(self.data.qvel)) > self.rest_velocity)

    def desired(self, step: int) -> np.ndarray:
        """The controller's reference position per joint at ``step``."""
        return self.reference(step)[0]

    def reference(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The controller's reference (q_r, q̇_r) per joint at ``step``."""
        i = step - self._ref_start
        if 0 <= i < len(self._ref_q):
            return self._ref_q[i].copy(), self._ref_v[i].copy()
        return self._hold.copy(), np.zeros_like(self._hold)

    def hold(self) -> None:
        """Drop the trajectory and hold where the arm is now, at rest (a controller's stop)."""
        self._hold = self.positions
        self._ref_start, self._end_step = self.step, self.step
        self._ctrl = np.zeros((0, self.model.nu))
        self._ref_q = np.zeros((0, len(self._hold)))
        self._ref_v = np.zeros((0, len(self._hold)))
        self._set_hold_ctrl()

    # -- commands ------------------------------------------------------------------------------
    def command(self, traj: TrajectoryCommand, start_step: int | None = None) -> tuple[int, int]:
        """Replace the current trajectory with ``traj`` starting on ``start_step`` (default: now);
        returns the steps of its start and of its last point.

        A start in the past is honoured as joint_trajectory_controller does: the reference is
        sampled at (now − start), so the arm joins the trajectory where it should be by now.  The
        first segment starts at rest from the reference at the time of the command; joints the
        command does not name hold their reference.
        """
        names = tuple(traj.joint_names)
        unknown = [n for n in names if n not in self._index]
        if unknown or len(set(names)) != len(names) or not names:
            raise SimulatorError(
                f"trajectory joint names {list(names)}: each must be one of this arm's "
                f"joints {', '.join(self.joint_names)}, once"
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
        cols = np.array([self._index[n] for n in names])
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
        aj = self._act_joint
        ff = self.ff_inertia * ref_a[:, aj] + self.ff_damping * ref_v[:, aj]
        self._ctrl = ff + self.kp * ref_q[:, aj] + self.kd * ref_v[:, aj]
        self._ref_q, self._ref_v = ref_q, ref_v
        self._ref_start = first
        # before the start the controller holds where it is; from the end on, the last point
        self._hold = q_hold.copy()
        self._final = ref_q[-1].copy()
        self._end_step = end
        self._set_hold_ctrl()
        return start, end

    def advance(self, n_steps: int) -> None:
        """Simulate ``n_steps`` physics steps under the controller."""
        m, d = self.model, self.data
        ctrl, start, rows = self._ctrl, self._ref_start, len(self._ctrl)
        for _ in range(int(n_steps)):
            i = self.step - start
            if 0 <= i < rows:
                d.ctrl[:] = ctrl[i]
            else:
                if i >= rows and rows:  # the trajectory is over: hold its last point from now on
                    self._hold = self._final
                    self._set_hold_ctrl()
                    self._ctrl = ctrl = np.zeros((0, m.nu))
                    self._ref_q = np.zeros((0, len(self._hold)))
                    self._ref_v = np.zeros((0, len(self._hold)))
                    rows = 0
                d.ctrl[:] = self._hold_ctrl
            mujoco.mj_step(m, d)
            self.step += 1

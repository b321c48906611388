"""Which joints of an arm model the simulator publishes, drives and controls, and through which
actuator: the index bookkeeping of :class:`~sim_robot.simulator.ArmSimulator`, pure (it reads the
MjModel only).

Notation: a *scalar joint* is a hinge or slide joint (free and ball joints are simulated, not
published); joint indices below count the scalar joints in the model's order.  The *driven* joints
are the trajectory controller's (the task's); the *controlled* joints are the driven ones and, after
them, the model's other actuated joints, held where they start.  Each controlled joint has a mode:
``motor``, ``pd_loop`` (the package's arms), ``applied`` (effort on a joint without actuator),
``servo`` (a position servo) or ``ideal`` (a position interface without actuator).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from .sim_params import COMMAND_INTERFACES

__all__ = ["JointMap", "map_joints", "actuator_kind", "default_interface", "JointMapError"]


class JointMapError(ValueError):
    """Joints or actuators the controller cannot take; the message says why."""


def actuator_kind(model: mujoco.MjModel, a: int) -> str:
    """What actuator ``a`` is to the controller: motor, servo (a position servo), pd_loop (force =
    ctrl − K_p q − K_d q̇, the package's arms) or unsupported."""
    if (
        model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT
        or model.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
    ):
        return "unsupported"
    gain, bias = model.actuator_gainprm[a], model.actuator_biasprm[a]
    if model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE:
        return "motor"
    if model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE and bias[0] == 0 and bias[1] < 0:
        if gain[0] == -bias[1]:
            return "servo"
        if gain[0] == 1:
            return "pd_loop"
    return "unsupported"


def default_interface(model: mujoco.MjModel, actuators_of_driven: Sequence[Sequence[int]], kinds=None) -> str:
    """position when every driven joint has one position servo, else effort."""
    kinds = kinds or {a: actuator_kind(model, a) for a in range(model.nu)}
    servo = all(len(on) == 1 and kinds[on[0]] == "servo" for on in actuators_of_driven)
    return "position" if actuators_of_driven and servo else "effort"


@dataclass(frozen=True, eq=False)
class JointMap:
    """The joints of a model as the controller sees them (see the module docstring)."""

    joint_names: tuple[str, ...]
    """Every scalar joint's name (joint_states)."""
    scalar: tuple[int, ...]
    """Their MuJoCo joint ids."""
    qadr: np.ndarray
    """Their qpos addresses."""
    dadr: np.ndarray
    """Their dof addresses."""
    driven: tuple[int, ...]
    """The driven joints (indices of :attr:`joint_names`), in the controller's order."""
    command_interface: str
    modes: tuple[tuple[int, str, int], ...]
    """Per controlled joint: (its index, its mode, its actuator or -1)."""

    @property
    def driven_names(self) -> tuple[str, ...]:
        return tuple(self.joint_names[k] for k in self.driven)

    @property
    def controlled_names(self) -> tuple[str, ...]:
        return tuple(self.joint_names[k] for k, _, _ in self.modes)

    @property
    def controlled(self) -> np.ndarray:
        """The controlled joints' indices (of :attr:`joint_names`)."""
        return np.array([k for k, _, _ in self.modes], dtype=int)

    def cols(self, *wanted: str) -> np.ndarray:
        """The controlled joints (their positions among :attr:`modes`) whose mode is one of ``wanted``."""
        return np.array([c for c, (_, md, _) in enumerate(self.modes) if md in wanted], dtype=int)

    def actuators(self, *wanted: str) -> np.ndarray:
        """The actuators of the controlled joints whose mode is one of ``wanted``, in the same order."""
        return np.array([a for _, md, a in self.modes if md in wanted], dtype=int)


def map_joints(m: mujoco.MjModel, joints: Sequence[str] | None, command_interface: str, where: str) -> JointMap:
    """The :class:`JointMap` of model ``m`` (named ``where`` in errors) for the driven ``joints``
    (None or empty: those with an actuator, or all when the model has none) on ``command_interface``
    (empty: :func:`default_interface`); :class:`JointMapError` when the controller cannot take them."""
    scalar = [
        j
        for j in range(m.njnt)
        if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    ]
    joint_names = tuple(m.joint(j).name for j in scalar)
    index = {n: k for k, n in enumerate(joint_names)}
    acts: dict[int, list[int]] = {}  # scalar joint index -> actuators on it
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] in scalar:
            acts.setdefault(scalar.index(int(m.actuator_trnid[a, 0])), []).append(a)
    if joints is None or len(joints) == 0:
        driven = [k for k in range(len(scalar)) if k in acts] if acts else list(range(len(scalar)))
    else:
        unknown = [n for n in joints if n not in index]
        if unknown:
            raise JointMapError(
                f"{where} has no joint(s) {unknown} to drive; its hinge and slide joints: {', '.join(joint_names)}"
            )
        if len(set(joints)) != len(joints):
            raise JointMapError(f"joints {list(joints)}: each joint once")
        driven = [index[n] for n in joints]
    kinds = {a: actuator_kind(m, a) for a in range(m.nu)}
    interface = command_interface or default_interface(m, [acts.get(k, []) for k in driven], kinds)
    if interface not in COMMAND_INTERFACES:
        raise JointMapError(
            f"command_interface must be one of {', '.join(COMMAND_INTERFACES)} (or empty: the default); "
            f"got {command_interface!r}"
        )
    modes: list[tuple[int, str, int]] = []
    for k in driven:
        on = acts.get(k, [])
        name = joint_names[k]
        if len(on) > 1:
            raise JointMapError(f"{where}: joint {name!r} has {len(on)} actuators; the controller needs at most one")
        a = on[0] if on else -1
        kind = kinds[a] if on else "none"
        if interface == "effort":
            mode = {"motor": "motor", "pd_loop": "pd_loop", "none": "applied"}.get(kind)
            if mode is None:
                raise JointMapError(
                    f"{where}: joint {name!r} has a {kind} actuator ({m.actuator(a).name!r}); command_interface "
                    f"effort needs a motor, a PD effort loop or no actuator (use command_interface: position "
                    f"for position servos)"
                )
        else:
            mode = "servo" if kind == "servo" else "ideal"
        modes.append((k, mode, a))
    for k, on in sorted(acts.items()):  # joints the task does not drive: held where the model has actuators
        if k not in driven and len(on) == 1 and kinds[on[0]] in ("motor", "pd_loop", "servo"):
            modes.append((k, {"motor": "motor", "pd_loop": "pd_loop", "servo": "servo"}[kinds[on[0]]], on[0]))
    return JointMap(
        joint_names=joint_names,
        scalar=tuple(scalar),
        qadr=m.jnt_qposadr[scalar].astype(int),
        dadr=m.jnt_dofadr[scalar].astype(int),
        driven=tuple(driven),
        command_interface=interface,
        modes=tuple(modes),
    )

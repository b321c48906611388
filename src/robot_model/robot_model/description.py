"""The robot description: one MuJoCo model, from an MJCF or URDF file (or a URDF's text, as a ROS robot
publishes it on ``robot_description``), with the task's joints selected.

:func:`load_description` gives a :class:`RobotDescription`: the compiled ``model`` (``mujoco.MjModel``:
what the simulator steps and the kinematics evaluate), the task's ``joint_names`` (any subset of the
model's hinge and slide joints, in the task's order) with their addresses, their limits (position range
where the model limits the joint; speed and effort where the model states them: a URDF's
``<limit velocity effort>``, an MJCF joint's ``actuatorfrcrange`` or its actuators' ``forcerange`` /
``gear``·``ctrlrange``), and the named frames (sites and bodies) for task-space costs.

Meshes: MuJoCo compiles a URDF itself, but a URDF names its meshes as ``package://<pkg>/<path>``,
``file://<path>`` or a path relative to the file.  They are resolved here: relative paths and
``file://`` against the URDF's directory, ``package://<pkg>/<path>`` against the nearest directory
named ``<pkg>`` above the URDF (a package's ``urdf/`` beside its ``meshes/``), else against the URDF's
directory.  Visual elements are left out (looks only).  A collision mesh not found is a
:class:`DescriptionError` naming the file and where it was looked for; ``meshes="drop"``
(``task.robot_meshes: drop``) instead leaves out the collision geometry that uses it (kinematics and
dynamics come from the URDF's ``<inertial>`` and ``<joint>`` elements, which do not need meshes); of an
MJCF it leaves out the ``<mesh>`` assets whose files are missing and the geoms that use them (a body
whose mass came from such a geom only is then massless: MuJoCo says so).
MJCF files resolve their own assets (``meshdir``); a missing one is the same error.

A URDF is compiled with bodies joined by fixed joints kept apart (``fusestatic`` off), so that every
link, a tool flange included, is a named frame.  No ROS import (nodes pass a path or a text).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

__all__ = [
    "RobotDescription",
    "DescriptionError",
    "Frame",
    "MESH_POLICIES",
    "describe",
    "joint_effort_limit",
    "load_description",
    "load_model",
]

MESH_POLICIES = ("error", "drop")
_SCALAR_JOINTS = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}
_JOINT_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}


class DescriptionError(ValueError):
    """A model that cannot be used as asked (not loadable, a joint or frame it lacks); the message names
    the model and the valid names."""


@dataclass(frozen=True)
class Frame:
    """A named frame of the model: ``kind`` "site" or "body", and its id in the model."""

    name: str
    kind: str
    id: int


def _urdf_limits(root: ET.Element) -> dict[str, dict[str, float]]:
    """joint name -> {"velocity": v, "effort": e} as a URDF's ``<limit>`` states them (> 0 only)."""
    out: dict[str, dict[str, float]] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is None or not joint.get("name"):
            continue
        stated = {}
        for key in ("velocity", "effort"):
            try:
                value = float(limit.get(key, "nan"))
            except ValueError:
                continue
            if math.isfinite(value) and value > 0:
                stated[key] = value
        out[joint.get("name")] = stated
    return out


def _package_root(base: Path, package: str) -> Path | None:
    for parent in (base, *base.parents):
        if parent.name == package:
            return parent
        if (parent / package).is_dir():
            return parent / package
    return None


def _resolve_mesh(filename: str, base: Path) -> Path:
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        root = _package_root(base, package)
        return (root / rest) if root is not None else (base / rest)
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    path = Path(filename)
    return path if path.is_absolute() else base / path


def _prepare_urdf(text: str, base: Path | None, source: str, meshes: str) -> tuple[str, dict[str, dict[str, float]]]:
    """The URDF text with absolute mesh paths and the compiler options MuJoCo needs; its stated limits."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DescriptionError(f"robot model {source}: not well-formed XML: {exc}") from None
    for parent in list(root.iter()):
        for element in list(parent):
            if element.tag == "visual":  # looks only: neither simulation nor kinematics needs them
                parent.remove(element)
                continue
            mesh = element.find("geometry/mesh") if element.tag == "collision" else None
            if mesh is None or not mesh.get("filename"):
                continue
            path = _resolve_mesh(mesh.get("filename"), base if base is not None else Path.cwd())
            if path.is_file():
                mesh.set("filename", str(path.resolve()))
            elif meshes == "drop":
                parent.remove(element)
            else:
                raise DescriptionError(
                    f"robot model {source}: collision mesh {mesh.get('filename')!r} not found (looked for "
                    f"{str(path)!r}); put it there, or set task.robot_meshes: drop to leave out the collision "
                    f"geometry that uses it"
                )
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", {"fusestatic": "false", "discardvisual": "true", "strippath": "false"})
    return ET.tostring(root, encoding="unicode"), _urdf_limits(root)


def load_model(
    path: str | Path | None = None,
    *,
    text: str | None = None,
    base_dir: str | Path | None = None,
    meshes: str = "error",
) -> tuple[mujoco.MjModel, dict[str, dict[str, float]]]:
    """The compiled model of an MJCF or URDF file (or of ``text``, a URDF or MJCF document whose relative
    files lie in ``base_dir``) and the speed/effort limits a URDF states ({} for MJCF)."""
    if meshes not in MESH_POLICIES:
        raise DescriptionError(f"meshes must be one of {', '.join(MESH_POLICIES)}; got {meshes!r}")
    if (path is None) == (text is None):
        raise DescriptionError("give the robot model as a file path or as text, not both")
    if path is not None:
        p = Path(path)
        source = repr(str(p))
        if not p.is_file():
            raise DescriptionError(f"robot model {source}: no such file")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise DescriptionError(f"robot model {source}: cannot be read: {exc}") from None
        base = p.resolve().parent
    else:
        source = "(robot_description text)"
        base = Path(base_dir).resolve() if base_dir is not None else None
    try:
        is_urdf = ET.fromstring(text).tag == "robot"
    except ET.ParseError as exc:
        if not text.strip():
            raise DescriptionError(f"robot model {source}: empty") from None
        raise DescriptionError(f"robot model {source}: not well-formed XML: {exc}") from None
    stated: dict[str, dict[str, float]] = {}
    try:
        if is_urdf:
            text, stated = _prepare_urdf(text, base, source, meshes)
            model = mujoco.MjModel.from_xml_string(text)
        elif meshes == "drop":
            model = _mjcf_without_missing_meshes(path, text, base)
        elif path is not None:
            model = mujoco.MjModel.from_xml_path(str(Path(path)))
        else:
            if base is not None:
                raise DescriptionError("an MJCF text with a base_dir: load the file instead (its assets are relative)")
            model = mujoco.MjModel.from_xml_string(text)
    except DescriptionError:
        raise
    except Exception as exc:  # mujoco's parser and compiler raise ValueError with their message
        hint = ""
        if not is_urdf and "opening file" in str(exc) and meshes == "error":
            hint = (
                " (a mesh file that is not there: put it there, or set task.robot_meshes: drop to leave out its geoms)"
            )
        raise DescriptionError(f"robot model {source} could not be loaded: {exc}{hint}") from None
    return model, stated


def _mjcf_without_missing_meshes(path: str | Path | None, text: str | None, base: Path | None) -> mujoco.MjModel:
    """An MJCF compiled without the meshes whose files are not there, nor the geoms that use them
    (``meshes="drop"``; files are looked for as MuJoCo does: the mesh's file, relative to the
    compiler's meshdir, relative to the model's directory)."""
    spec = mujoco.MjSpec.from_file(str(path)) if path is not None else mujoco.MjSpec.from_string(text)
    root = Path(path).resolve().parent if path is not None else (base or Path.cwd())
    missing = {m.name for m in spec.meshes if m.file and not (root / (spec.meshdir or "") / m.file).is_file()}
    for geom in [g for g in spec.geoms if g.meshname in missing]:
        spec.delete(geom)
    for mesh in [m for m in spec.meshes if m.name in missing]:
        spec.delete(mesh)
    return spec.compile()


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """A compiled model and the task's joints in it (J of them, in the task's order).

    ``position_min``/``position_max`` (J,): the joint ranges, ±inf where a joint is not limited;
    ``velocity_max``/``effort_max`` (J,): +inf where the model states no bound.  ``qpos_adr`` and
    ``dof_adr`` (J,) index ``MjData.qpos`` and ``qvel`` for the task's joints.
    """

    source: str
    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    joint_ids: np.ndarray
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    joint_types: tuple[str, ...]
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_max: np.ndarray
    effort_max: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def model_joint_names(self) -> tuple[str, ...]:
        """Every joint of the model, in the model's order."""
        return tuple(self.model.joint(j).name for j in range(self.model.njnt))

    @property
    def site_names(self) -> tuple[str, ...]:
        return tuple(n for n in (self.model.site(i).name for i in range(self.model.nsite)) if n)

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(n for n in (self.model.body(i).name for i in range(1, self.model.nbody)) if n)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Named frames: the sites, then the bodies (world excluded)."""
        return self.site_names + self.body_names

    def frame(self, name: str) -> Frame:
        """The site (first) or body called ``name``; DescriptionError listing the valid names if none."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid >= 0:
            return Frame(name, "site", sid)
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid > 0:
            return Frame(name, "body", bid)
        raise DescriptionError(
            f"robot model {self.source} has no frame (site or body) {name!r}; its frames: "
            f"{', '.join(self.frame_names) or 'none'}"
        )

    def limits_violated(self, positions: Sequence[float]) -> list[str]:
        """The task joints whose position lies outside its range (one description each)."""
        q = np.asarray(positions, dtype=float)
        return [
            f"{n} = {q[j]:g} outside [{self.position_min[j]:g}, {self.position_max[j]:g}]"
            for j, n in enumerate(self.joint_names)
            if not (self.position_min[j] <= q[j] <= self.position_max[j])
        ]


def joint_effort_limit(model: mujoco.MjModel, j: int) -> float:
    """The largest joint torque/force the model allows at joint ``j`` (inf: no bound stated)."""
    bound = math.inf
    if model.jnt_actfrclimited[j]:
        bound = min(bound, float(np.max(np.abs(model.jnt_actfrcrange[j]))))
    acts = [a for a in range(model.nu) if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT]
    acts = [a for a in acts if model.actuator_trnid[a, 0] == j]
    if acts:
        total = 0.0
        for a in acts:
            gear = abs(float(model.actuator_gear[a, 0]))
            if model.actuator_forcelimited[a]:
                total += gear * float(np.max(np.abs(model.actuator_forcerange[a])))
            elif (
                model.actuator_ctrllimited[a]
                and model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
                and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            ):
                total += (
                    gear * abs(float(model.actuator_gainprm[a, 0])) * float(np.max(np.abs(model.actuator_ctrlrange[a])))
                )
            else:
                total = math.inf
                break
        bound = min(bound, total)
    return bound


def describe(
    model: mujoco.MjModel,
    joint_names: Sequence[str] | None = None,
    *,
    source: str = "(model)",
    stated: dict[str, dict[str, float]] | None = None,
) -> RobotDescription:
    """The description of ``model`` with ``joint_names`` selected (default: every hinge and slide joint)."""
    names = [model.joint(j).name for j in range(model.njnt)]
    scalar = [n for j, n in enumerate(names) if int(model.jnt_type[j]) in _SCALAR_JOINTS]
    if joint_names is None or len(joint_names) == 0:
        joint_names = scalar
    joint_names = [str(n) for n in joint_names]
    dup = sorted({n for n in joint_names if joint_names.count(n) > 1})
    if dup:
        raise DescriptionError(f"task.joint_names names joint(s) {', '.join(dup)} more than once")
    ids = []
    for n in joint_names:
        if n not in names:
            raise DescriptionError(
                f"robot model {source} has no joint {n!r} (task.joint_names); its hinge and slide joints: "
                f"{', '.join(scalar) or 'none'}"
            )
        j = names.index(n)
        if int(model.jnt_type[j]) not in _SCALAR_JOINTS:
            raise DescriptionError(
                f"robot model {source}: joint {n!r} is a {_JOINT_TYPES.get(int(model.jnt_type[j]), '?')} joint; "
                f"a task drives hinge or slide joints only: {', '.join(scalar) or 'none'}"
            )
        ids.append(j)
    ids_a = np.array(ids, dtype=int)
    lo = np.full(len(ids), -np.inf)
    hi = np.full(len(ids), np.inf)
    for k, j in enumerate(ids):
        if model.jnt_limited[j]:
            lo[k], hi[k] = model.jnt_range[j]
    stated = stated or {}
    vel = np.array([stated.get(n, {}).get("velocity", np.inf) for n in joint_names], dtype=float)
    eff = np.array([joint_effort_limit(model, j) for j in ids], dtype=float)
    eff = np.minimum(eff, [stated.get(n, {}).get("effort", np.inf) for n in joint_names])
    arrays = {}
    for key, arr in (
        ("qpos_adr", model.jnt_qposadr[ids_a].astype(int)),
        ("dof_adr", model.jnt_dofadr[ids_a].astype(int)),
        ("position_min", lo),
        ("position_max", hi),
        ("velocity_max", vel),
        ("effort_max", eff),
    ):
        arr = np.array(arr)
        arr.setflags(write=False)
        arrays[key] = arr
    ids_a.setflags(write=False)
    return RobotDescription(
        source=source,
        model=model,
        joint_names=tuple(joint_names),
        joint_ids=ids_a,
        joint_types=tuple(_SCALAR_JOINTS[int(model.jnt_type[j])] for j in ids),
        **arrays,
    )


def load_description(
    path: str | Path | None = None,
    joint_names: Sequence[str] | None = None,
    *,
    text: str | None = None,
    base_dir: str | Path | None = None,
    meshes: str = "error",
) -> RobotDescription:
    """Load an MJCF or URDF file (or ``text``) and select ``joint_names`` (default: every hinge and slide
    joint); DescriptionError naming the model and, for a joint, the valid names."""
    model, stated = load_model(path, text=text, base_dir=base_dir, meshes=meshes)
    source = repr(str(path)) if path is not None else "(robot_description text)"
    return describe(model, joint_names, source=source, stated=stated)

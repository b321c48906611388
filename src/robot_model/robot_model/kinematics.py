"""Forward kinematics of a MuJoCo model, vectorised over configurations: the world positions of named
frames (sites or bodies) for joint positions q of shape (..., J).

Notation: the task drives J joints of the model (hinge or slide); every other joint is held at a
fixed configuration (the model's ``qpos0`` unless a full ``qpos`` is given).  For each body b on the
path from the world to a requested frame, in MuJoCo's order (a parent before its children):

    p_b = p_parent + R_parent · pos_b,   R_b = R_parent · R(quat_b)            the body's offset
    hinge j (axis a, anchor o in b's frame):  R_b ← R_b · Rot(a, q_j − q0_j),   p_b ← o_w − R_b · o
                                             with o_w = p_b + R_b · o taken before the rotation
    slide j (axis a):                         p_b ← p_b + (R_b · a) · (q_j − q0_j)

as MuJoCo's ``mj_kinematics`` does (q0 is the joint's reference, ``qpos0``).  A site s of body b is at
p_b + R_b · pos_s.  Bodies whose pose no driven joint moves are computed once, at construction.

Everything is elementwise numpy over the configurations (3×3 products written out as fixed-order
sums of nine entries), so one configuration's numbers never depend on the others in the call — the
batch-independence the cost plug-ins need — and K·N configurations cost a few dozen array
operations per joint, not a MuJoCo call each.  :meth:`ForwardKinematics.velocities` gives the frames'
linear velocities ṗ = Σ_j J_j(q) q̇_j with the geometric Jacobian columns a_j × (p − o_j) (hinge)
and a_j (slide).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ForwardKinematics", "KinematicsError", "frame_names", "sincos"]

_HINGE, _SLIDE, _BALL, _FREE = 3, 2, 1, 0  # mujoco.mjtJoint values


class KinematicsError(ValueError):
    """A frame or joint that the model does not have (the message names the valid ones)."""


def _names(model, kind: str, count: int) -> list[str]:
    import mujoco

    obj = {"site": mujoco.mjtObj.mjOBJ_SITE, "body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT}[kind]
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def frame_names(model) -> list[str]:
    """The names a frame may take: the model's named sites, then its named bodies (not the world)."""
    sites = [n for n in _names(model, "site", model.nsite) if n]
    bodies = [n for n in _names(model, "body", model.nbody)[1:] if n and n not in sites]
    return sites + bodies


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# sin and cos by fdlibm's kernels (|r| ≤ π/4, error below 1 ulp there) after a Cody–Waite reduction
# x = k·π/2 + r: numpy's own float64 sin and cos cost some 50 multiplications each on this kind of CPU.
_PIO2_HI, _PIO2_LO, _TWO_OVER_PI = 1.57079632673412561417e00, 6.07710050650619224932e-11, 0.6366197723675814
_SIN = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
        2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)  # fmt: skip
_COS = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
        -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)  # fmt: skip
_SINCOS_ROWS = 5  # scratch rows sincos needs


def sincos(x: np.ndarray, sin_out: np.ndarray, cos_out: np.ndarray, scratch: np.ndarray) -> None:
    """sin x and cos x of a float64 array (|x| < 10⁶) into ``sin_out``, ``cos_out``; ``scratch``
    (5, x.size) is work space.  Elementwise: each value's result depends on that value alone."""
    k, r, z, ps, pc = scratch
    np.multiply(x, _TWO_OVER_PI, out=k)
    np.rint(k, out=k)
    np.multiply(k, _PIO2_HI, out=r)
    np.subtract(x, r, out=r)
    np.multiply(k, _PIO2_LO, out=z)
    np.subtract(r, z, out=r)  # r = x − k·π/2, |r| ≤ π/4 (plus rounding)
    np.multiply(r, r, out=z)
    np.multiply(z, _SIN[5], out=ps)
    np.multiply(z, _COS[5], out=pc)
    for cs, cc in zip(_SIN[4::-1], _COS[4::-1]):
        np.add(ps, cs, out=ps)
        np.multiply(ps, z, out=ps)
        np.add(pc, cc, out=pc)
        np.multiply(pc, z, out=pc)
    np.multiply(ps, r, out=ps)
    np.add(ps, r, out=ps)  # sin r = r + r·z·(S1 + z·(…))
    np.multiply(pc, z, out=pc)
    np.multiply(z, 0.5, out=z)
    np.subtract(pc, z, out=pc)
    np.add(pc, 1.0, out=pc)  # cos r = 1 − z/2 + z²·(C1 + z·(…))
    # quadrant n = k mod 4: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s), by arithmetic (no masks:
    # masked copies and fmod cost more than the polynomials): with odd = n mod 2 and the signs
    # σ_s = 1 − 2·⌊n/2⌋, σ_c = 1 − 2·(⌊(n+1)/2⌋ mod 2): sin = σ_s·(s + odd·(c − s)), cos = σ_c·(c + odd·(s − c))
    n, odd, half = k, r, z  # reuse the scratch rows
    np.multiply(k, 0.25, out=odd)
    np.floor(odd, out=odd)
    np.multiply(odd, 4.0, out=odd)
    np.subtract(k, odd, out=n)  # n ∈ {0, 1, 2, 3}
    np.multiply(n, 0.5, out=half)
    np.floor(half, out=half)  # ⌊n/2⌋
    np.multiply(half, 2.0, out=odd)
    np.subtract(n, odd, out=odd)  # n mod 2
    np.subtract(pc, ps, out=sin_out)
    np.multiply(sin_out, odd, out=sin_out)
    np.add(sin_out, ps, out=sin_out)  # odd ? c : s
    np.subtract(ps, pc, out=cos_out)
    np.multiply(cos_out, odd, out=cos_out)
    np.add(cos_out, pc, out=cos_out)  # odd ? s : c
    np.multiply(half, -2.0, out=half)
    np.add(half, 1.0, out=half)
    np.multiply(sin_out, half, out=sin_out)
    np.add(n, 1.0, out=n)
    np.multiply(n, 0.5, out=n)
    np.floor(n, out=n)  # ⌊(n+1)/2⌋ ∈ {0, 1, 2}: odd for n = 1, 2
    np.multiply(n, 0.5, out=half)
    np.floor(half, out=half)
    np.multiply(half, 2.0, out=half)
    np.subtract(n, half, out=n)
    np.multiply(n, -2.0, out=n)
    np.add(n, 1.0, out=n)
    np.multiply(cos_out, n, out=cos_out)


class _Var:
    """A value that depends on q (a register of a :class:`_Tape`); constants are Python floats."""

    __slots__ = ("tape", "reg")

    def __init__(self, tape: _Tape, reg: int):
        self.tape, self.reg = tape, reg


class _Tape:
    """The straight-line program of elementwise operations that computes the frames from q, recorded
    once (constants folded) and replayed on arrays into a reused workspace: no array is allocated
    per operation (allocation, not arithmetic, is what costs on K·N = 10⁴ configurations)."""

    _UFUNCS = {"mul": np.multiply, "add": np.add, "sub": np.subtract}

    def __init__(self, n_inputs: int):
        self.n_inputs = n_inputs
        self.ops: list[tuple[str, int, object, object]] = []  # (ufunc, out register, a, b)
        self._memo: dict[tuple, _Var] = {}
        self._next = n_inputs
        self.inputs = [_Var(self, r) for r in range(n_inputs)]

    def op(self, name: str, a, b=None) -> _Var:
        key = (name, a.reg if isinstance(a, _Var) else ("c", a), b.reg if isinstance(b, _Var) else ("c", b))
        if key not in self._memo:
            out = _Var(self, self._next)
            self._next += 1
            self.ops.append((name, (out.reg,), a, b))
            self._memo[key] = out
        return self._memo[key]

    def sincos(self, x: _Var) -> tuple[_Var, _Var]:
        key = ("sincos", x.reg)
        if key not in self._memo:
            s, c = _Var(self, self._next), _Var(self, self._next + 1)
            self._next += 2
            self.ops.append(("sincos", (s.reg, c.reg), x, None))
            self._memo[key] = (s, c)
        return self._memo[key]

    def compile(self, outputs: list) -> None:
        """Assign workspace rows to the registers (a row is reused once its value is dead) and fix
        the outputs (registers or constants)."""
        ref = lambda x: x.reg if isinstance(x, _Var) else None  # noqa: E731
        last: dict[int, int] = {}
        for i, (_, _, a, b) in enumerate(self.ops):
            for x in (a, b):
                if ref(x) is not None:
                    last[ref(x)] = i
        for o in outputs:
            if ref(o) is not None:
                last[ref(o)] = len(self.ops)
        row: dict[int, int] = {}
        free: list[int] = []
        n_rows = 0
        program = []

        def where(r):
            return ("in", r) if r < self.n_inputs else ("ws", row[r])

        for i, (name, outs, a, b) in enumerate(self.ops):
            args = [x if ref(x) is None else where(ref(x)) for x in (a, b) if x is not None]
            if name != "sincos":  # sincos reads x after writing: its input row is not reused for its output
                for x in {ref(a), ref(b)} - {None}:
                    if x >= self.n_inputs and last.get(x) == i:
                        free.append(row.pop(x))
            for out in outs:
                if free:
                    row[out] = free.pop()
                else:
                    row[out], n_rows = n_rows, n_rows + 1
            if name == "sincos":
                for x in {ref(a)} - {None}:
                    if x >= self.n_inputs and last.get(x) == i:
                        free.append(row.pop(x))
            program.append((name, [row[o] for o in outs], args))
        self.program, self.n_rows = program, n_rows + _SINCOS_ROWS  # the last rows: sincos's scratch
        self.outputs = [o if ref(o) is None else where(ref(o)) for o in outputs]

    def run(self, inputs: list[np.ndarray], work: np.ndarray, out: np.ndarray) -> None:
        """Replay on ``inputs`` (arrays of shape (M,)) into ``work`` (rows, M); ``out`` (O, M)."""

        def value(x):
            if isinstance(x, tuple):
                return inputs[x[1]] if x[0] == "in" else work[x[1]]
            return x

        scratch = work[self.n_rows - _SINCOS_ROWS :]
        for name, dst, args in self.program:
            if name == "sincos":
                sincos(value(args[0]), work[dst[0]], work[dst[1]], scratch)
            else:
                self._UFUNCS[name](*[value(x) for x in args], out=work[dst[0]])
        for i, o in enumerate(self.outputs):
            out[i] = value(o)


def _tape_of(*xs):
    for x in xs:
        if isinstance(x, _Var):
            return x.tape
    return None


def _mul(a, b):
    """a·b where either may be a constant (a float): 0 and 1 are folded away (exact), so that
    the products below cost only the entries a model's axes and offsets make non-trivial."""
    if isinstance(a, float):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
    if isinstance(b, float):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    return _tape_of(a, b).op("mul", a, b)


def _add(a, b):
    if isinstance(a, float) and a == 0.0:
        return b
    if isinstance(b, float) and b == 0.0:
        return a
    if isinstance(a, float) and isinstance(b, float):
        return a + b
    return _tape_of(a, b).op("add", a, b)


def _sub(a, b):
    if isinstance(b, float) and b == 0.0:
        return a
    if isinstance(a, float) and isinstance(b, float):
        return a - b
    return _tape_of(a, b).op("sub", a, b)


def _sincos(x):
    return (float(np.sin(x)), float(np.cos(x))) if isinstance(x, float) else x.tape.sincos(x)


def _sum(terms):
    """Σ of the terms, in their order (a fixed-order sum: batch-independent)."""
    acc = 0.0
    for t in terms:
        acc = _add(acc, t)
    return acc


def _const(m) -> list:
    """A constant matrix or vector as nested lists of Python floats (|x| < 1e-15 taken as 0)."""
    snap = lambda x: float(x) if abs(x) >= 1e-15 else 0.0  # noqa: E731
    return [[snap(x) for x in row] for row in m] if np.ndim(m) == 2 else [snap(x) for x in m]


def _axis_angle(axis: np.ndarray, angle):
    """Rodrigues: the nine entries of Rot(a, angle) = a·aᵀ + cos·(I − a·aᵀ) + sin·[a]×."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    s, c = _sincos(angle)
    outer = np.outer(a, a)
    cross = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return [
        [
            _sum([float(outer[i, j]), _mul(float((i == j) - outer[i, j]), c), _mul(float(cross[i, j]), s)])
            for j in range(3)
        ]
        for i in range(3)
    ]


def _matmul(a, b):
    """(a·b)[i][j] = a[i][0]·b[0][j] + a[i][1]·b[1][j] + a[i][2]·b[2][j], entry by entry."""
    return [[_sum([_mul(a[i][k], b[k][j]) for k in range(3)]) for j in range(3)] for i in range(3)]


def _matvec(a, v):
    return [_sum([_mul(a[i][k], v[k]) for k in range(3)]) for i in range(3)]


def _cross(a, b):
    return [
        _sub(_mul(a[1], b[2]), _mul(a[2], b[1])),
        _sub(_mul(a[2], b[0]), _mul(a[0], b[2])),
        _sub(_mul(a[0], b[1]), _mul(a[1], b[0])),
    ]


@dataclass(frozen=True)
class _Joint:
    kind: int
    axis: np.ndarray  # in the body's frame, unit
    anchor: np.ndarray  # in the body's frame
    column: int | None  # index in q of a driven joint; None: held
    offset: float | np.ndarray  # held: the fixed displacement (q − q0, or the ball/free qpos); driven: q0


class _Pose:
    """A body's pose: p and R = R_parent · local, the product formed only when a child needs it."""

    def __init__(self, r_parent, local, pos):
        self._r_parent, self._local, self.pos, self._rot = r_parent, local, pos, None

    @property
    def rot(self):
        if self._rot is None:
            self._rot = _matmul(self._r_parent, self._local)
        return self._rot

    def apply(self, v):
        """R·v for a constant v (without forming R when it is not formed yet)."""
        if self._rot is not None:
            return _matvec(self._rot, v)
        return _matvec(self._r_parent, _matvec(self._local, v))


class ForwardKinematics:
    """World positions (and velocities) of named frames of ``model`` as functions of the driven
    joints' positions q (..., J); the other joints are held at ``qpos`` (default ``model.qpos0``)."""

    def __init__(self, model, joint_names: Sequence[str], frames: Sequence[str], qpos: np.ndarray | None = None):
        import mujoco

        self.joint_names = tuple(joint_names)
        self.frames = tuple(frames)
        if not self.frames:
            raise KinematicsError("no frame named: name at least one site or body of the model")
        all_joints = _names(model, "joint", model.njnt)
        qpos = np.array(model.qpos0 if qpos is None else qpos, dtype=float)
        if qpos.shape != (model.nq,):
            raise KinematicsError(f"qpos must have the model's nq = {model.nq} values, got shape {qpos.shape}")
        columns: dict[int, int] = {}
        for col, name in enumerate(self.joint_names):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise KinematicsError(
                    f"joint {name!r} is not in the model; its joints are: {', '.join(n for n in all_joints if n)}"
                )
            if model.jnt_type[jid] not in (_HINGE, _SLIDE):
                raise KinematicsError(f"joint {name!r} is not a hinge or slide joint (it cannot be a task joint)")
            if jid in columns:
                raise KinematicsError(f"joint {name!r} is named twice")
            columns[jid] = col

        # each frame: (body id, offset in the body's frame)
        sites, bodies = _names(model, "site", model.nsite), _names(model, "body", model.nbody)
        self._frame_of: list[tuple[int, np.ndarray]] = []
        self._frame_rot: list[np.ndarray] = []  # the frame's rotation in its body's frame
        for name in self.frames:
            if name in sites:
                sid = sites.index(name)
                self._frame_of.append((int(model.site_bodyid[sid]), np.array(model.site_pos[sid], dtype=float)))
                self._frame_rot.append(_quat_to_mat(model.site_quat[sid]))
            elif name in bodies[1:]:
                self._frame_of.append((bodies.index(name), np.zeros(3)))
                self._frame_rot.append(np.eye(3))
            else:
                raise KinematicsError(
                    f"frame {name!r} is neither a site nor a body of the model; its frames are: "
                    f"{', '.join(frame_names(model))}"
                )

        # the bodies on the frames' paths, parents first, and which of them move with q
        needed: set[int] = set()
        for b, _ in self._frame_of:
            while b > 0 and b not in needed:
                needed.add(b)
                b = int(model.body_parentid[b])
        self._bodies = sorted(needed)
        self._parent = {b: int(model.body_parentid[b]) for b in self._bodies}
        self._pos = {b: np.array(model.body_pos[b], dtype=float) for b in self._bodies}
        self._rot = {b: _quat_to_mat(model.body_quat[b]) for b in self._bodies}
        self._joints: dict[int, list[_Joint]] = {}
        moving: set[int] = set()
        for b in self._bodies:
            js = []
            for jid in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                kind, adr = int(model.jnt_type[jid]), int(model.jnt_qposadr[jid])
                axis = np.array(model.jnt_axis[jid], dtype=float)
                anchor = np.array(model.jnt_pos[jid], dtype=float)
                if jid in columns:
                    js.append(_Joint(kind, axis, anchor, columns[jid], float(model.qpos0[adr])))
                elif kind in (_HINGE, _SLIDE):
                    js.append(_Joint(kind, axis, anchor, None, float(qpos[adr] - model.qpos0[adr])))
                elif kind == _BALL:
                    js.append(_Joint(kind, axis, anchor, None, qpos[adr : adr + 4].copy()))
                else:
                    js.append(_Joint(kind, axis, anchor, None, qpos[adr : adr + 7].copy()))
            self._joints[b] = js
            if any(j.column is not None for j in js) or self._parent[b] in moving:
                moving.add(b)
        self._moving = moving
        # the poses of the bodies no driven joint moves, once
        self._fixed: dict[int, _Pose] = {0: _Pose(_const(np.eye(3)), _const(np.eye(3)), [0.0, 0.0, 0.0])}
        for b in self._bodies:
            if b not in moving:
                self._fixed[b] = self._body_pose(b, self._fixed[self._parent[b]], None, None)

        tape = _Tape(self.n_joints)
        tape.compile(self._trace(tape, None))
        self._positions_tape = tape
        tape = _Tape(2 * self.n_joints)
        tape.compile(self._trace(tape, tape.inputs[self.n_joints :]))
        self._motion_tape = tape
        self._pose_tape: _Tape | None = None  # positions and rotations: recorded when first asked for
        self._work: dict[int, np.ndarray] = {}  # not thread-safe: one object per thread

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def _body_pose(self, b: int, parent: _Pose, q, record) -> _Pose:
        """Body b's pose from its parent's; ``q`` the columns of the driven joints (None: all held);
        ``record`` collects (column, world axis, world anchor, kind) of the driven joints."""
        r_par = parent.rot
        local = _const(self._rot[b])  # R_par⁻¹·R_b so far: constants and the joints' cos/sin
        pos = [_add(p, d) for p, d in zip(parent.pos, _matvec(r_par, _const(self._pos[b])))]
        for j in self._joints[b]:
            if j.kind == _FREE:  # a top-level body (MuJoCo's rule): its pose is the joint's qpos
                r_par, local = _const(np.eye(3)), _const(_quat_to_mat(j.offset[3:]))
                pos = _const(j.offset[:3])
                continue
            disp = _sub(q[j.column], j.offset) if j.column is not None else j.offset
            world_axis = _matvec(r_par, _matvec(local, _const(j.axis)))
            if j.kind == _SLIDE:
                if record is not None and j.column is not None:
                    record.append((j.column, world_axis, None, _SLIDE))
                pos = [_add(p, _mul(a, disp)) for p, a in zip(pos, world_axis)]
                continue
            anchor = _const(j.anchor)
            anchor_w = [_add(p, d) for p, d in zip(pos, _matvec(r_par, _matvec(local, anchor)))]
            if record is not None and j.column is not None:
                record.append((j.column, world_axis, anchor_w, _HINGE))
            turn = _axis_angle(j.axis, disp) if j.kind == _HINGE else _const(_quat_to_mat(disp))
            local = _matmul(local, turn)
            if any(x != 0.0 for x in anchor):
                pos = [_sub(a, d) for a, d in zip(anchor_w, _matvec(r_par, _matvec(local, anchor)))]
            else:
                pos = anchor_w
        return _Pose(r_par, local, pos)

    def _check(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim < 1 or q.shape[-1] != self.n_joints:
            raise ValueError(f"q must have shape (..., {self.n_joints}) (the joints {self.joint_names}), got {q.shape}")
        return q

    def _trace(self, tape: _Tape, qdot: list | None, rotations: bool = False):
        """Record the frames' positions (and, with ``qdot``, velocities; with ``rotations``, the nine
        entries of each frame's rotation matrix, row by row) on ``tape``."""
        cols = tape.inputs[: self.n_joints]
        poses = dict(self._fixed)
        records: dict[int, list] = {0: []}
        for b in self._bodies:
            if b in self._moving:
                rec = list(records.get(self._parent[b], [])) if qdot is not None else None
                poses[b] = self._body_pose(b, poses[self._parent[b]], cols, rec)
                records[b] = rec
            else:
                records[b] = []
        out = []
        for b, offset in self._frame_of:
            pose = poses[b]
            out.extend(_add(p, d) for p, d in zip(pose.pos, pose.apply(_const(offset))))
        if rotations:
            for (b, _), local in zip(self._frame_of, self._frame_rot):
                rot = poses[b].rot
                if not np.array_equal(local, np.eye(3)):
                    rot = _matmul(rot, _const(local))
                out.extend(x for row in rot for x in row)
        if qdot is None:
            return out
        for f, (b, _) in enumerate(self._frame_of):
            p, v = out[3 * f : 3 * f + 3], [0.0, 0.0, 0.0]
            for col, axis, anchor, kind in records[b]:
                column = axis if kind == _SLIDE else _cross(axis, [_sub(pi, oi) for pi, oi in zip(p, anchor)])
                v = [_add(vi, _mul(ci, qdot[col])) for vi, ci in zip(v, column)]
            out.extend(v)
        return out

    def _run(self, tape: _Tape, arrays: list[np.ndarray], shape: tuple, n_out: int) -> np.ndarray:
        m = int(np.prod(shape, dtype=np.int64))
        work = self._work.get(tape.n_rows)
        if work is None or work.shape[1] != m:  # one workspace per program, reused while M stays
            work = self._work[tape.n_rows] = np.empty((tape.n_rows, m))
        out = np.empty((n_out, m))
        tape.run([np.ascontiguousarray(x).reshape(m) for x in arrays], work, out)
        return out.T.reshape(shape + (n_out // 3, 3))

    def positions(self, q: np.ndarray) -> np.ndarray:
        """The frames' world positions, (..., F, 3) for q of shape (..., J)."""
        q = self._check(q)
        return self._run(
            self._positions_tape, [q[..., c] for c in range(self.n_joints)], q.shape[:-1], 3 * len(self.frames)
        )

    def poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frames' world positions (..., F, 3) and rotation matrices R (..., F, 3, 3) (columns: the
        frame's axes in the world, as MuJoCo's ``xmat``/``site_xmat``) for q of shape (..., J)."""
        q = self._check(q)
        if self._pose_tape is None:
            tape = _Tape(self.n_joints)
            tape.compile(self._trace(tape, None, rotations=True))
            self._pose_tape = tape
        f = len(self.frames)
        both = self._run(self._pose_tape, [q[..., c] for c in range(self.n_joints)], q.shape[:-1], 12 * f)
        return both[..., :f, :], both[..., f:, :].reshape(q.shape[:-1] + (f, 3, 3))

    def positions_and_velocities(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frames' positions and linear velocities ṗ = Σ_j J_j(q) q̇_j, each (..., F, 3), the
        sum in the order of the joints along the chain (world axis a_j, anchor o_j: J_j = a_j × (p − o_j)
        for a hinge, a_j for a slide)."""
        q, qdot = self._check(q), np.asarray(qdot, dtype=float)
        if qdot.shape != q.shape:
            raise ValueError(f"qdot must have the shape of q {q.shape}, got {qdot.shape}")
        arrays = [q[..., c] for c in range(self.n_joints)] + [qdot[..., c] for c in range(self.n_joints)]
        both = self._run(self._motion_tape, arrays, q.shape[:-1], 6 * len(self.frames))
        f = len(self.frames)
        return both[..., :f, :], both[..., f:, :]

    def velocities(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The frames' linear velocities, (..., F, 3) (see :meth:`positions_and_velocities`)."""
        return self.positions_and_velocities(q, qdot)[1]

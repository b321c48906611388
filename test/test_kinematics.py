"""Forward kinematics (robot_model.kinematics) against MuJoCo's own mj_kinematics and Jacobians, on MJCF
and URDF models with non-trivial axes, anchors, offsets, references and held joints."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from robot_model.kinematics import ForwardKinematics, KinematicsError, frame_names, sincos

MODELS = Path(__file__).resolve().parent.parent / "src" / "sim_robot" / "sim_robot" / "models"
ARM_JOINTS = [f"joint_{i}" for i in range(1, 8)]

# skewed axes, joint anchors off the body origin, a body with two joints, a slide, a reference
# (qpos0 != 0), a held ball joint, a free object, euler and quat offsets, a site with an offset
TWISTED_MJCF = """
<mujoco model="twisted">
  <compiler angle="radian"/>
  <worldbody>
    <body name="object" pos="1 1 0"><freejoint name="object_free"/><geom size="0.1"/>
      <site name="object_site" pos="0.1 0 0"/></body>
    <body name="a" pos="0.1 -0.2 0.3" quat="0.9 0.1 -0.3 0.2">
      <joint name="j1" type="hinge" axis="1 2 3" pos="0.05 0.02 -0.1" ref="0.3"/>
      <geom size="0.05"/>
      <body name="b" pos="0.4 0.1 0" euler="0.3 -0.5 1.1">
        <joint name="j2" type="slide" axis="0.3 -1 0.2" ref="-0.1"/>
        <joint name="j3" type="hinge" axis="0 1 1" pos="-0.1 0 0.2"/>
        <geom size="0.05"/>
        <body name="c" pos="0 0.3 0.1">
          <joint name="held_ball" type="ball" pos="0.02 0 0"/>
          <geom size="0.05"/>
          <body name="d" pos="0.2 0 -0.1" quat="0.5 0.5 0.5 -0.5">
            <joint name="j4" type="hinge" axis="-1 0.5 0.1"/>
            <geom size="0.05"/>
            <site name="tip" pos="0.1 -0.05 0.2" quat="0.8 0 0.6 0"/>
          </body>
        </body>
        <body name="side" pos="0 0 0.3"><geom size="0.05"/></body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

# a URDF of its own: rpy origins, skewed axes, a prismatic joint, a continuous joint, fixed links
TWISTED_URDF = """<?xml version="1.0"?>
<robot name="urdf_twisted">
  <mujoco><compiler fusestatic="false"/></mujoco>
  <link name="base">{I}</link>
  <link name="l1">{I}</link>
  <link name="l2">{I}</link>
  <link name="l3">{I}</link>
  <link name="tool">{I}</link>
  <joint name="r1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.2 -0.4 0.9"/><axis xyz="0.2 0.3 0.9"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="p1" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 -0.1" rpy="1.2 0.1 -0.3"/><axis xyz="1 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="c1" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.25 0.05" rpy="-0.7 0.5 0.2"/><axis xyz="0 -1 0.4"/></joint>
  <joint name="tool_mount" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.15 -0.05 0.2" rpy="0.3 0.3 0.3"/></joint>
</robot>
""".replace(
    "{I}", '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)


def _mujoco_positions(model, joints, frames, q, qpos=None):
    """The frames' world positions by mj_kinematics, one configuration at a time."""
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    out = np.empty(q.shape[:-1] + (len(frames), 3))
    for idx in np.ndindex(q.shape[:-1]):
        data.qpos[:] = model.qpos0 if qpos is None else qpos
        data.qpos[adr] = q[idx]
        mujoco.mj_kinematics(model, data)
        for f, name in enumerate(frames):
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            out[idx + (f,)] = data.site_xpos[sid] if sid >= 0 else data.xpos[model.body(name).id]
    return out


def _random_q(model, joints, shape, rng):
    lo, hi = [], []
    for j in joints:
        jid = model.joint(j).id
        r = model.jnt_range[jid] if model.jnt_limited[jid] else (-np.pi, np.pi)
        lo.append(r[0])
        hi.append(r[1])
    return rng.uniform(lo, hi, size=shape + (len(joints),))


CASES = {
    "mjcf_twisted": (
        lambda: mujoco.MjModel.from_xml_string(TWISTED_MJCF),
        ["j3", "j1", "j4", "j2"],
        ["tip", "c", "side", "a", "object_site"],
    ),
    "mjcf_twisted_subset": (lambda: mujoco.MjModel.from_xml_string(TWISTED_MJCF), ["j4", "j1"], ["tip", "d"]),
    "urdf_twisted": (lambda: mujoco.MjModel.from_xml_string(TWISTED_URDF), ["c1", "r1", "p1"], ["tool", "l3", "l1"]),
    "arm_7dof_mjcf": (
        lambda: mujoco.MjModel.from_xml_path(str(MODELS / "arm_7dof.xml")),
        ARM_JOINTS,
        ["hand", "link_4"],
    ),
    "arm_7dof_urdf": (
        lambda: mujoco.MjModel.from_xml_path(str(MODELS / "arm_7dof.urdf")),
        ARM_JOINTS,
        ["hand", "link_4"],
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_positions_match_mujoco(case):
    make, joints, frames = CASES[case]
    model = make()
    rng = np.random.default_rng(7)
    qpos = model.qpos0.copy()
    if model.nq > len(joints):  # hold the other joints somewhere other than qpos0
        data = mujoco.MjData(model)
        mujoco.mj_resetData(model, data)
        qpos = np.asarray(data.qpos, dtype=float) + rng.normal(scale=0.3, size=model.nq)
        data.qpos[:] = qpos
        mujoco.mj_normalizeQuat(model, data.qpos)
        qpos = data.qpos.copy()
    fk = ForwardKinematics(model, joints, frames, qpos=qpos)
    q = _random_q(model, joints, (6, 9), rng)
    got = fk.positions(q)
    assert got.shape == (6, 9, len(frames), 3)
    np.testing.assert_allclose(got, _mujoco_positions(model, joints, frames, q, qpos), rtol=0, atol=1e-9)
    # a single configuration (shape (J,)) gives (F, 3)
    np.testing.assert_allclose(fk.positions(q[2, 3]), got[2, 3], rtol=0, atol=0)


@pytest.mark.parametrize("case", ["mjcf_twisted", "urdf_twisted", "arm_7dof_mjcf"])
def test_velocities_match_mujoco_jacobian(case):
    make, joints, frames = CASES[case]
    model = make()
    rng = np.random.default_rng(3)
    fk = ForwardKinematics(model, joints, frames)
    q = _random_q(model, joints, (5,), rng)
    qdot = rng.normal(size=q.shape)
    got = fk.velocities(q, qdot)
    data = mujoco.MjData(model)
    dof = [model.jnt_dofadr[model.joint(j).id] for j in joints]
    adr = [model.jnt_qposadr[model.joint(j).id] for j in joints]
    for k in range(q.shape[0]):
        data.qpos[:] = model.qpos0
        data.qpos[adr] = q[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        for f, name in enumerate(frames):
            jacp = np.zeros((3, model.nv))
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            if sid >= 0:
                mujoco.mj_jacSite(model, data, jacp, None, sid)
            else:
                mujoco.mj_jacBody(model, data, jacp, None, model.body(name).id)
            np.testing.assert_allclose(got[k, f], jacp[:, dof] @ qdot[k], rtol=0, atol=1e-9)


def test_batch_independent_bit_for_bit():
    """A configuration's positions do not depend on the batch it is computed in."""
    make, joints, frames = CASES["arm_7dof_mjcf"]
    fk = ForwardKinematics(make(), joints, frames)
    q = _random_q(make(), joints, (40, 30), np.random.default_rng(1))
    qd = np.random.default_rng(2).normal(size=q.shape)
    whole, whole_v = fk.positions(q), fk.velocities(q, qd)
    assert np.array_equal(fk.positions(q[17:18, 5:6]), whole[17:18, 5:6])
    assert np.array_equal(fk.positions(q[3]), whole[3])
    assert np.array_equal(fk.velocities(q[3:5], qd[3:5]), whole_v[3:5])


def test_closed_form_planar_two_link():
    """p = (l1 cos q1 + l2 cos(q1 + q2), l1 sin q1 + l2 sin(q1 + q2), 0) for a planar 2-link arm."""
    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><body name="l1"><joint name="a" axis="0 0 1"/><geom size="0.1"/>
        <body name="l2" pos="0.7 0 0"><joint name="b" axis="0 0 1"/><geom size="0.1"/>
        <site name="hand" pos="0.4 0 0"/></body></body></worldbody></mujoco>"""
    )
    fk = ForwardKinematics(model, ["a", "b"], ["hand"])
    q = np.random.default_rng(0).uniform(-3, 3, size=(100, 2))
    p = fk.positions(q)[:, 0]
    q1, q12 = q[:, 0], q[:, 0] + q[:, 1]
    expect = np.stack([0.7 * np.cos(q1) + 0.4 * np.cos(q12), 0.7 * np.sin(q1) + 0.4 * np.sin(q12), 0 * q1], axis=-1)
    np.testing.assert_allclose(p, expect, rtol=0, atol=1e-12)


def test_refusals_name_the_valid_names():
    model = mujoco.MjModel.from_xml_string(TWISTED_MJCF)
    with pytest.raises(KinematicsError, match=r"frame 'hand'.*object_site, tip, object, a, b, c, d, side"):
        ForwardKinematics(model, ["j1"], ["hand"])
    with pytest.raises(KinematicsError, match=r"joint 'j9' is not in the model.*j1, j2, j3"):
        ForwardKinematics(model, ["j9"], ["tip"])
    with pytest.raises(KinematicsError, match="held_ball.*not a hinge or slide"):
        ForwardKinematics(model, ["held_ball"], ["tip"])
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 2\)"):
        ForwardKinematics(model, ["j1", "j2"], ["tip"]).positions(np.zeros((4, 3)))
    assert frame_names(model)[:2] == ["object_site", "tip"]


def test_sincos_matches_numpy_to_the_last_bits():
    x = np.concatenate([np.linspace(-40.0, 40.0, 100001), [0.0, -0.0, np.pi / 4, np.pi / 2, -np.pi, 1e-300]])
    s, c = np.empty_like(x), np.empty_like(x)
    sincos(x, s, c, np.empty((5, x.size)))
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=4.5e-16)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=4.5e-16)


def test_the_arm_s_urdf_is_its_mjcf():
    """arm_7dof.urdf is arm_7dof.xml: the same hand (a site there, a link here) and elbow for any q."""
    mjcf = mujoco.MjModel.from_xml_path(str(MODELS / "arm_7dof.xml"))
    urdf = mujoco.MjModel.from_xml_path(str(MODELS / "arm_7dof.urdf"))
    q = _random_q(mjcf, ARM_JOINTS, (200,), np.random.default_rng(5))
    a = ForwardKinematics(mjcf, ARM_JOINTS, ["hand", "link_4"]).positions(q)
    b = ForwardKinematics(urdf, ARM_JOINTS, ["hand", "link_4"]).positions(q)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mjcf.jnt_range, urdf.jnt_range[: mjcf.njnt], rtol=0, atol=0)

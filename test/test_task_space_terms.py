"""The task-space terms of the cost ``terms`` (dmp_executor.task_space_terms): closed forms on a Cartesian
gantry (three slide joints: the hand is q plus an offset) and a planar two-link arm, batch-independence
bit for bit on a 7-DOF arm, composition with the joint-space terms, and the refusals."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from dmp_executor.cost_plugins import CostError, check_cost, validated_params
from dmp_executor.cost_terms import box_distance, sphere_distance
from dmp_executor.discrete_dmp import DiscreteDmp
from dmp_executor.joint_limits import JointLimits
from dmp_executor.transformation_system import Rollouts
from dmp_executor.weighted_terms import WeightedTerms

MODELS = Path(__file__).resolve().parent.parent / "src" / "sim_robot" / "sim_robot" / "models"
GANTRY = """<mujoco><worldbody><body name="carriage" pos="0.1 -0.2 0.3">
  <joint name="x" type="slide" axis="1 0 0"/><geom size="0.05"/>
  <body name="y_stage"><joint name="y" type="slide" axis="0 1 0"/><geom size="0.05"/>
  <body name="z_stage"><joint name="z" type="slide" axis="0 0 1"/><geom size="0.05"/>
  <site name="hand" pos="0 0 -0.05"/></body></body></body></worldbody></mujoco>"""
OFFSET = np.array([0.1, -0.2, 0.25])  # the gantry's hand at q = 0
PLANAR = """<mujoco><worldbody><body name="l1"><joint name="a" axis="0 0 1"/><geom size="0.1"/>
  <body name="l2" pos="0.7 0 0"><joint name="b" axis="0 0 1"/><geom size="0.1"/>
  <site name="hand" pos="0.4 0 0"/></body></body></worldbody></mujoco>"""


def _context(model, joints, n_steps=50):
    """A cost context with a robot (as the task gives it when it names task.robot_model)."""
    j = len(joints)
    dmp = DiscreteDmp(start=np.zeros(j), goal=np.full(j, 0.3), n_kernels=5, n_steps=n_steps, duration=1.0)
    return SimpleNamespace(
        kind="discrete",
        dmp=dmp,
        joint_names=tuple(joints),
        limits=JointLimits.from_fields(j, {}),
        fields={"goal": [0.3] * j},
        n_dofs=j,
        times=dmp.times,
        robot=SimpleNamespace(model=model, joint_names=tuple(joints)),
    )


def _cost(context, **params):
    """The cost ``terms`` with only the given terms (smoothness and control off unless given)."""
    given = {"acceleration_weight": 0.0, "control_weight": 0.0, **params}
    return WeightedTerms(context, **validated_params("terms", WeightedTerms, given))


def _rollouts(k, n, j, seed=0, scale=0.5):
    rng = np.random.default_rng(seed)
    return Rollouts(*(rng.normal(scale=scale, size=(k, n, j)) for _ in range(3)))


@pytest.fixture(scope="module")
def gantry():
    return _context(mujoco.MjModel.from_xml_string(GANTRY), ["x", "y", "z"])


def test_gantry_closed_forms(gantry):
    r = _rollouts(4, 50, 3)
    hand, speed = r.positions + OFFSET, np.linalg.norm(r.velocities, axis=-1)
    theta = np.zeros((4, 1))
    goal, via, c = np.array([0.4, 0.1, 0.5]), np.array([0.0, 0.3, 0.2]), np.array([0.2, -0.1, 0.3])
    got = _cost(gantry, hand_frame="hand", hand_goal_weight=3.0, hand_goal=goal.tolist())(r, theta)
    ref = np.zeros((4, 50))
    ref[:, -1] = 3.0 * ((hand[:, -1] - goal) ** 2).sum(-1)
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)
    got = _cost(gantry, hand_frame="hand", hand_via_weight=2.0, hand_via_point=via.tolist(), hand_via_time=0.4)(
        r, theta
    )
    ref = np.zeros((4, 50))
    ref[:, 19] = 2.0 * ((hand[:, 19] - via) ** 2).sum(-1)  # t_i = (i + 1)·T/N: t = 0.4 is step 19
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)
    sphere = dict(obstacle_shape="sphere", obstacle_center=c.tolist(), obstacle_radius=0.4, obstacle_margin=0.05)
    got = _cost(gantry, hand_frame="hand", obstacle_weight=5.0, **sphere)(r, theta)
    d = np.linalg.norm(hand - c, axis=-1) - 0.4
    np.testing.assert_allclose(got, 5.0 * np.maximum(0.05 - d, 0) ** 2, rtol=1e-12, atol=1e-15)
    assert np.count_nonzero(got) > 20  # the region is met
    half = np.array([0.3, 0.2, 0.5])
    box = dict(obstacle_shape="box", obstacle_center=c.tolist(), obstacle_half_size=half.tolist())
    got = _cost(gantry, hand_frame="hand", obstacle_weight=5.0, **box)(r, theta)
    e = np.abs(hand - c) - half
    d = np.linalg.norm(np.maximum(e, 0), axis=-1) + np.minimum(e.max(-1), 0)
    np.testing.assert_allclose(got, 5.0 * np.maximum(-d, 0) ** 2, rtol=1e-12, atol=1e-15)
    assert 0 < np.count_nonzero(got) < got.size
    got = _cost(gantry, hand_frame="hand", hand_speed_weight=7.0, hand_speed_max=0.8, hand_speed_margin=0.1)(r, theta)
    np.testing.assert_allclose(got, 7.0 * np.maximum(speed - 0.7, 0) ** 2, rtol=1e-12, atol=1e-15)


def test_signed_distances_closed_forms():
    c = np.array([1.0, 2.0, 3.0])
    assert sphere_distance(np.array([1.0, 2.0, 3.5]), c, 0.2) == pytest.approx(0.3)
    assert sphere_distance(c, c, 0.2) == pytest.approx(-0.2)
    h = np.array([0.5, 1.0, 2.0])
    assert box_distance(c + [0.7, 0.0, 0.0], c, h) == pytest.approx(0.2)  # beside a face
    assert box_distance(c + [0.8, 1.4, 0.0], c, h) == pytest.approx(0.5)  # beyond an edge: (0.3, 0.4)
    assert box_distance(c + [0.1, 0.0, 0.0], c, h) == pytest.approx(-0.4)  # inside: to the nearest face


def test_planar_arm_goal_and_speed_by_its_kinematics():
    ctx = _context(mujoco.MjModel.from_xml_string(PLANAR), ["a", "b"], n_steps=20)
    r = _rollouts(3, 20, 2, seed=4, scale=1.0)
    q1, q12 = r.positions[..., 0], r.positions.sum(-1)
    hand = np.stack([0.7 * np.cos(q1) + 0.4 * np.cos(q12), 0.7 * np.sin(q1) + 0.4 * np.sin(q12)], -1)
    qd1, qd12 = r.velocities[..., 0], r.velocities.sum(-1)
    vel = np.stack(
        [-0.7 * np.sin(q1) * qd1 - 0.4 * np.sin(q12) * qd12, 0.7 * np.cos(q1) * qd1 + 0.4 * np.cos(q12) * qd12], -1
    )
    cost = _cost(
        ctx,
        hand_frame="hand",
        hand_goal_weight=1.0,
        hand_goal=[0.5, 0.5, 0.0],
        hand_speed_weight=2.0,
        hand_speed_max=0.5,
    )
    ref = 2.0 * np.maximum(np.linalg.norm(vel, axis=-1) - 0.5, 0) ** 2
    ref[:, -1] += ((hand[:, -1] - 0.5) ** 2).sum(-1)
    np.testing.assert_allclose(cost(r, np.zeros((3, 1))), ref, rtol=1e-11, atol=1e-13)


@pytest.fixture(scope="module")
def arm():
    return _context(mujoco.MjModel.from_xml_path(str(MODELS / "arm_7dof.xml")), [f"joint_{i}" for i in range(1, 8)])


ALL_TERMS = dict(
    acceleration_weight=10.0,
    control_weight=1.0,
    goal_weight=100.0,
    hand_frame="hand",
    hand_goal_weight=1e4,
    hand_goal=[0.4, 0.2, 0.6],
    hand_via_weight=1e4,
    hand_via_point=[0.3, -0.2, 0.8],
    hand_via_time=0.5,
    obstacle_weight=1e6,
    obstacle_shape="sphere",
    obstacle_center=[0.2, 0.0, 0.9],
    obstacle_radius=0.25,
    obstacle_margin=0.05,
    obstacle_frames="link_4, link_6",
    obstacle_link_points=3,
    hand_speed_weight=10.0,
    hand_speed_max=1.0,
)


def test_batch_independent_bit_for_bit_and_composes(arm):
    cost = _cost(arm, **ALL_TERMS)
    r = _rollouts(12, 50, 7, seed=9)
    theta = np.random.default_rng(1).normal(size=(12, 35))
    whole = cost(r, theta)
    assert np.all(np.isfinite(whole)) and np.count_nonzero(cost.task_space(r)) > 0
    for k in (0, 5, 11):
        one = Rollouts(*(x[k : k + 1] for x in (r.positions, r.velocities, r.accelerations)))
        assert np.array_equal(cost(one, theta[k : k + 1])[0], whole[k])
    # the whole cost = the joint-space terms + the task-space terms, each as they are alone
    joint_only = {k: v for k, v in ALL_TERMS.items() if not k.startswith(("hand", "obstacle"))}
    task_only = {k: v for k, v in ALL_TERMS.items() if k.startswith(("hand", "obstacle"))}
    np.testing.assert_allclose(
        whole, _cost(arm, **joint_only)(r, theta) + _cost(arm, **task_only)(r, theta), rtol=1e-13, atol=1e-9
    )
    check_cost("terms", cost, arm.dmp)  # the start-up dry run passes
    report = cost.constraint_report(r.positions[0])
    assert {"hand_goal_distance", "hand_via_distance", "obstacle_clearance", "hand_peak_speed"} <= set(report)
    hand = cost.task_space.hand_path(r.positions[0])
    assert report["hand_goal_distance"] == pytest.approx(np.linalg.norm(hand[-1] - [0.4, 0.2, 0.6]))


def test_link_points_lie_between_the_frames(arm):
    cost = _cost(arm, **ALL_TERMS).task_space
    q = _rollouts(2, 5, 7).positions
    frames = cost.kinematics.positions(q)  # hand, link_4, link_6
    points = cost._points(frames)
    assert points.shape == (2, 5, 3 + 2 * 3, 3)
    np.testing.assert_allclose(points[..., 3, :], 0.75 * frames[..., 1, :] + 0.25 * frames[..., 2, :], atol=1e-15)
    np.testing.assert_allclose(points[..., 8, :], 0.25 * frames[..., 2, :] + 0.75 * frames[..., 0, :], atol=1e-15)


@pytest.mark.parametrize(
    "params, pattern",
    [
        (dict(hand_frame="gripper"), r"hand_frame: frame 'gripper' is neither.*: hand, link_1, link_2, link_3"),
        (dict(obstacle_frames="link_4, elbow"), r"obstacle_frames: frame 'elbow' is neither.*hand, "),
        (dict(hand_frame=""), r"need task\.cost_params\.hand_frame"),
        (dict(hand_goal=None), r"hand_goal_weight > 0 needs task\.cost_params\.hand_goal"),
        (dict(hand_via_point=[0.1, 0.2]), r"hand_via_point must have 3 values"),
        (dict(hand_via_time=2.0), r"hand_via_time must lie within the sample times"),
        (dict(obstacle_shape="cone"), r"obstacle_shape must be one of sphere, box, got 'cone'"),
        (dict(obstacle_shape="box"), r"obstacle_weight > 0 needs task\.cost_params\.obstacle_half_size"),
        (dict(obstacle_radius=0.0), r"a sphere needs task\.cost_params\.obstacle_radius > 0"),
        (dict(hand_speed_max=0.0), r"hand_speed_weight > 0 needs task\.cost_params\.hand_speed_max > 0"),
    ],
)
def test_refused_at_construction_naming_the_parameter(arm, params, pattern):
    given = {k: v for k, v in {**ALL_TERMS, **params}.items() if v is not None}
    with pytest.raises(CostError, match=pattern):
        _cost(arm, **given)


def test_refused_without_a_robot_model(arm):
    ctx = SimpleNamespace(**{**vars(arm), "robot": None})
    with pytest.raises(CostError, match=r"hand_goal_weight.*need the robot's model: set task\.robot_model"):
        _cost(ctx, hand_frame="hand", hand_goal_weight=1.0, hand_goal=[0, 0, 0])
    _cost(ctx, goal_weight=1.0)  # the joint-space terms need no model


# -- the example task (the 7-DOF arm) ----------------------------------------------------------
def test_reach_around_7d_learns_in_process(tmp_path):
    """config/reach_around_7d.yaml, the robot tutorial's command (block arm7-in-process) as written, in a
    temporary copy of the workspace: θ = 0 takes the hand through the sphere and 0.13 m from its
    via-point; 100 PI^BB-CMA updates bring the hand out of the sphere, within 1 cm of the via-point and
    at its goal, the cost falling by more than 20x."""
    import json
    import os

    from doc_commands import run, workspace

    from dmp_executor.task import load_task

    root = Path(__file__).resolve().parent.parent
    task = load_task(root / "config" / "reach_around_7d.yaml")
    assert task.robot is not None and task.cost.task_space is not None
    before = task.constraint_report(task.dmp.rollouts(np.zeros(task.n_params)).positions[0])
    assert before["obstacle_clearance"] < -0.03 and before["hand_via_distance"] > 0.1
    cwd = workspace(tmp_path / "ws")
    p = run("arm7-in-process", cwd, {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    learned = json.loads((cwd / "runs" / "arm7_in_process.json").read_text())["runs"][0]
    assert learned["costs"][-1] < learned["costs"][0] / 20
    after = task.constraint_report(task.dmp.rollouts(np.array(learned["final_theta"])).positions[0])
    assert after["obstacle_clearance"] > 0.02 and after["hand_via_distance"] < 0.01
    assert after["hand_goal_distance"] < 0.005 and after["limit_violation"] == 0.0


def test_reach_around_7d_on_the_urdf_costs_the_same():
    """The same task on the arm's URDF (the hand a link there): the same costs to 1e-9."""
    from dmp_executor.task import Task, read_params_file

    config = Path(__file__).resolve().parent.parent / "config"
    params = read_params_file(config / "reach_around_7d.yaml")
    mjcf = Task.from_params(params, base_dir=config)
    params["task.robot_model"] = str(MODELS / "arm_7dof.urdf")
    urdf = Task.from_params(params, base_dir=config)
    theta = np.random.default_rng(2).normal(scale=30.0, size=(5, mjcf.n_params))
    np.testing.assert_allclose(urdf.evaluate(theta)[1], mjcf.evaluate(theta)[1], rtol=1e-9)

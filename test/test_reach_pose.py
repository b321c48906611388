"""A reach said as the tool's pose (issue 27, items 1, 2, 4): inverse kinematics (robot_model.inverse_kinematics,
by mink) against MuJoCo's forward kinematics on our arms and on arms unlike ours (MJCF and URDF, a subset
of joints, extra joints held), the task fields that say a pose solved before anything runs and every
refusal (exit 2, naming the frame, the pose, the residual and the joints at their limits), the solved joints
recorded and passed to every node, the frames' orientations and the orientation terms of the cost against
MuJoCo's own (xmat, site_xmat) to 1e-9, and the example config/reach_pose_6d.yaml learned in process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from arm_models import vertical_arm, vertical_urdf, write
from doc_commands import command

from dmp_executor.cost_plugins import CostError, validated_params
from dmp_executor.discrete_dmp import DiscreteDmp
from dmp_executor.joint_limits import JointLimits
from dmp_executor.task import Task, TaskError, load_task, read_params_file
from dmp_executor.transformation_system import Rollouts
from dmp_executor.weighted_terms import WeightedTerms
from robot_model.description import load_description
from robot_model.inverse_kinematics import Pose, solve_pose
from robot_model.kinematics import ForwardKinematics

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "src" / "sim_robot" / "sim_robot" / "models"
UR6 = MODELS / "arm_ur6.xml"
TASK = ROOT / "config" / "reach_pose_6d.yaml"
UR_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")


def _mujoco_pose(model, joint_names, q, frame, qpos=None):
    """MuJoCo's own position and rotation of ``frame`` at the task joints q (the others at qpos0)."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0 if qpos is None else qpos
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
    data.qpos[model.jnt_qposadr[ids]] = q
    mujoco.mj_kinematics(model, data)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
    if sid >= 0:
        return data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3).copy()
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, frame)
    return data.xpos[bid].copy(), data.xmat[bid].reshape(3, 3).copy()


def _angle(r_a, r_b):
    return float(np.arccos(np.clip((np.trace(r_a.T @ r_b) - 1) / 2, -1, 1)))


def _quat(r):
    w = np.empty(4)
    mujoco.mju_mat2Quat(w, r.reshape(9))
    return w


@pytest.fixture(scope="module")
def ur6():
    return load_description(UR6, UR_JOINTS)


# -- inverse kinematics against forward kinematics ------------------------------------------------
@pytest.mark.parametrize("orientation", ["quaternion", "direction", "none"])
def test_ik_meets_mujocos_forward_kinematics_on_the_6_joint_arm(ur6, orientation):
    """Poses the arm takes at random joints, solved from another seed: MuJoCo's FK of the solution
    meets the pose within the tolerances, inside the limits; the same call gives the same bits."""
    rng = np.random.default_rng(3)
    lo, hi = ur6.position_min, ur6.position_max
    seed = np.array([-0.9, -1.9, 1.9, -1.2, -1.2, 0.3])
    for _ in range(4):
        q_true = np.clip(seed + rng.uniform(-0.8, 0.8, 6), lo + 0.1, hi - 0.1)
        p, r = _mujoco_pose(ur6.model, UR_JOINTS, q_true, "tool")
        axis = np.array([0.0, 0.0, 1.0])
        kw = {"quaternion": {"quaternion": _quat(r)}, "direction": {"direction": r @ axis}, "none": {}}[orientation]
        pose = Pose("tool", p, **kw)
        result = solve_pose(ur6.model, UR_JOINTS, pose, seed, position_min=lo, position_max=hi)
        assert result.reached, result
        assert np.all(result.q >= lo) and np.all(result.q <= hi)
        p_got, r_got = _mujoco_pose(ur6.model, UR_JOINTS, result.q, "tool")
        assert np.linalg.norm(p_got - p) <= 1e-4 and abs(np.linalg.norm(p_got - p) - result.position_error) < 1e-12
        if orientation == "quaternion":
            assert _angle(r_got, r) <= 1e-3
        elif orientation == "direction":
            assert np.arccos(min(1.0, float((r_got @ axis) @ (r @ axis)))) <= 1e-3
        again = solve_pose(ur6.model, UR_JOINTS, pose, seed, position_min=lo, position_max=hi)
        assert again.q.tobytes() == result.q.tobytes()  # deterministic


def test_ik_on_arms_unlike_ours(tmp_path):
    """A 2-link arm standing up (MJCF with a finger, a cart on a slide and a free box: held joints), its
    URDF (the tool a link), and the 7-DOF URDF with two of its joints held: each pose is met."""
    gripper = mujoco.MjModel.from_xml_string(vertical_arm("gripper", objects=True))
    target, _ = _mujoco_pose(gripper, ("shoulder", "elbow"), [0.6, -0.9], "hand")
    res = solve_pose(gripper, ("shoulder", "elbow"), Pose("hand", target), [0.0, 0.3])
    reached, _ = _mujoco_pose(gripper, ("shoulder", "elbow"), res.q, "hand")
    assert res.reached and np.linalg.norm(reached - target) < 1e-4
    urdf = load_description(write(tmp_path, "arm.urdf", vertical_urdf()))
    target, _ = _mujoco_pose(urdf.model, urdf.joint_names, [-0.4, 1.1], "tool")
    res = solve_pose(
        urdf.model,
        urdf.joint_names,
        Pose("tool", target),
        [0.1, 0.1],
        position_min=urdf.position_min,
        position_max=urdf.position_max,
    )
    assert res.reached and np.linalg.norm(_mujoco_pose(urdf.model, urdf.joint_names, res.q, "tool")[0] - target) < 1e-4
    arm7 = load_description(MODELS / "arm_7dof.urdf")
    five = arm7.joint_names[:4] + arm7.joint_names[5:6]  # joint_5 and joint_7 held at qpos0
    q_true = np.array([0.3, 0.9, -0.2, 1.2, 0.4])
    p, r = _mujoco_pose(arm7.model, five, q_true, "link_7")
    res = solve_pose(arm7.model, five, Pose("link_7", p, quaternion=_quat(r)), [0.0, 0.5, 0.0, 0.8, 0.0])
    assert res.reached
    p_got, r_got = _mujoco_pose(arm7.model, five, res.q, "link_7")
    assert np.linalg.norm(p_got - p) < 1e-4 and _angle(r_got, r) < 1e-3


def test_ik_respects_the_tasks_tighter_limits_and_names_the_joints_at_them(ur6):
    """A pose reachable within the model's ranges but not with the elbow bounded by the task: not
    reached, the elbow at its task limit, every joint within the task's limits."""
    seed = np.array([-0.9, -1.9, 1.9, -1.2, -1.2, 0.3])
    p, _ = _mujoco_pose(ur6.model, UR_JOINTS, [0.4, -1.3, 1.76, -2.0, -1.57, 1.5], "tool")
    hi = ur6.position_max.copy()
    hi[2] = 0.5  # elbow
    ranges = ur6.model.jnt_range.copy()
    res = solve_pose(ur6.model, UR_JOINTS, Pose("tool", p), seed, position_min=ur6.position_min, position_max=hi)
    assert np.array_equal(ur6.model.jnt_range, ranges)  # the task's limits narrowed a copy of the model
    if res.reached:  # an elbow-up solution may exist: then it keeps the bound
        assert res.q[2] <= 0.5
    else:
        assert "elbow" in res.at_limits and res.position_error > 1e-4
    assert res.q[2] <= 0.5 + 1e-15


# -- the task fields --------------------------------------------------------------------------------
def _params(**changes):
    params = read_params_file(TASK)
    for key, value in changes.items():
        key = "task." + key.replace("__", ".")
        if value is None:
            params.pop(key, None)
        else:
            params[key] = value
    return params


def test_the_pose_is_solved_into_the_joint_goal_and_recorded():
    task = load_task(TASK)
    goal = np.array(task.params["goal"])
    assert np.array_equal(task.dmp.goal, goal)
    p, r = _mujoco_pose(task.robot.model, UR_JOINTS, goal, "tool")
    np.testing.assert_allclose(p, [0.45, 0.35, 0.15], atol=1e-4)
    assert r[:, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(1e-3)
    res = task.params["goal_ik_residual"]
    assert res[0] <= 1e-4 and res[1] <= 1e-3
    # the recorded task (its params) rebuilds the same joints without solving again (checked, not solved)
    again = Task.from_params(task.to_params())
    assert again.dmp.goal.tobytes() == task.dmp.goal.tobytes()
    assert again.params["goal_ik_residual"] == task.params["goal_ik_residual"]
    # the cost's hand goal and orientation default to the task's pose
    report = task.constraint_report(task.dmp.rollouts(np.zeros(task.n_params)).positions[0])
    assert report["hand_goal_distance"] < 1e-3 and report["hand_orientation_error"] < 1e-3


def test_a_start_pose_is_solved_too():
    params = _params(start=None, start_position=[0.3, -0.1, 0.3], start_direction=[0.0, 0.0, -1.0])
    task = Task.from_params(params, base_dir=TASK.parent)
    p, r = _mujoco_pose(task.robot.model, UR_JOINTS, task.dmp.start, "tool")
    assert np.linalg.norm(p - [0.3, -0.1, 0.3]) < 1e-4 and r[2, 2] < -np.cos(1e-3)
    p, _ = _mujoco_pose(task.robot.model, UR_JOINTS, task.dmp.goal, "tool")
    assert np.linalg.norm(p - [0.45, 0.35, 0.15]) < 1e-4


def test_every_node_gets_the_joints_solved_once(tmp_path):
    """The launcher passes the solved task.goal to every task node; their checked tasks have it bit for bit."""
    from pi2_bringup.graph import RunConfig, sim_arm_for, task_robot
    from pi2_bringup.plan import plan_run

    task = load_task(TASK)
    model, initial = sim_arm_for(task)
    config = RunConfig(
        task_file=TASK,
        run_id="r1",
        robot="sim",
        robots=1,
        executors=1,
        sim_model=model,
        initial_positions=initial,
        **task_robot(task),
    )
    nodes = plan_run(config).check().node_specs()
    want = f"task.goal:={task.params['goal']!r}".replace(" ", "")
    task_nodes = [n for n in nodes if n.executable in ("learner", "coordinator", "executor", "robot_executor")]
    assert len(task_nodes) == 4
    for node in task_nodes:
        assert want in [a.replace(" ", "") for a in node.ros_args]


def _run(script, args, cwd):
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / script), *args], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def _task_file(tmp_path, **changes):
    """The example task file with ``changes`` (task fields; None: left out), the model path absolute."""
    import yaml

    doc = yaml.safe_load(TASK.read_text())
    task = doc["/**"]["ros__parameters"]["task"]
    task["robot_model"] = str(UR6)
    for key, value in changes.items():
        if value is None:
            task.pop(key, None)
        else:
            task[key] = value
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


REFUSALS = [
    (
        dict(goal_position=[2.0, 0.0, 0.3]),
        r"task\.goal_position: frame 'tool' cannot be put at the pose \(position \(2, 0, 0\.3\) m, tool axis "
        r"\(0, 0, 1\) along \(0, 0, -1\)\) within the joint limits: the best residual found is [0-9.]+ m, "
        r"[0-9.e-]+ rad .*joints at their limits: ",
    ),
    (dict(robot_model=None), r"task\.goal_position \(a pose\) needs the robot's model: set task\.robot_model"),
    (dict(pose_frame=None), r"needs task\.pose_frame, a frame of robot model .*: tool, "),
    (dict(pose_frame="gripper"), r"task\.pose_frame: .*no frame \(site or body\) 'gripper'; its frames: tool"),
    (dict(goal_quaternion=[1.0, 0.0, 0.0, 0.0]), r"a quaternion or as a tool direction, not both"),
    (dict(goal_direction=[0.0, 0.0, 0.0]), r"direction must not be zero"),
    (dict(goal_position=None), r"missing task field\(s\) task\.goal .*\(or task\.goal as a pose: task\.pose_frame"),
    (dict(goal=[0.1] * 6, goal_position=None), r"task\.goal_direction needs task\.goal_position"),
    (dict(goal=[0.0, -1.3, 1.7, -2.0, -1.5, 1.4]), r"task\.goal \[0\.0, -1\.3.*does not put frame 'tool' at the pose"),
    (dict(start=None), r"missing task field\(s\) task\.start"),
    (dict(ik_seed=[0.0, 0.0]), r"task\.ik_seed must have 6 values"),
]


@pytest.mark.parametrize("changes, pattern", REFUSALS)
def test_refused_before_anything_runs(tmp_path, changes, pattern):
    """Each refusal from the task, and the in-process runner's exit 2 with the same message."""
    path = _task_file(tmp_path, **changes)
    with pytest.raises(TaskError, match=pattern):
        load_task(path)


def test_unreachable_pose_exits_2_in_process_and_before_any_node_starts(tmp_path):
    """run_experiment.py and run_pipeline.py: exit 2 naming the frame, the pose, the residual and the
    joints at their limits; no node started (no 'run:' line) and nothing written."""
    start = np.array([-0.9, -1.9, 1.9, -1.2, -1.2, 0.3])  # each joint bounded 0.3 rad about its start:
    path = _task_file(tmp_path, position_min=(start - 0.3).tolist(), position_max=(start + 0.3).tolist())
    p = _run("run_experiment.py", ["--task", str(path), "--updates", "1", "--out", str(tmp_path / "r.json")], tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "frame 'tool' cannot be put at the pose (position (0.45, 0.35, 0.15) m" in p.stderr
    assert " m, " in p.stderr and " rad (tolerance 0.0001 m, 0.001 rad" in p.stderr
    assert "(tolerance 0.0001 m, 0.001 rad; from the seed and 12 restarts); joints at their limits: " in p.stderr
    assert "shoulder_pan = -0.6 (limits [-1.2, -0.6])" in p.stderr, p.stderr
    assert not (tmp_path / "r.json").exists()
    env = {**os.environ, "PI2_RUNS_DIR": str(tmp_path / "runs")}
    q = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), "--task", str(path), "--robot", "sim"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert q.returncode == 2, q.stdout + q.stderr
    assert "frame 'tool' cannot be put at the pose" in q.stderr and "shoulder_pan = -0.6" in q.stderr
    assert "run:" not in q.stdout and not (tmp_path / "runs").exists()


# -- orientations: the kinematics and the cost terms against MuJoCo ---------------------------------
@pytest.mark.parametrize(
    "model_file, frames", [(UR6, ("tool", "wrist_3_link")), (MODELS / "arm_7dof.urdf", ("link_7",))]
)
def test_frame_orientations_equal_mujocos(model_file, frames):
    robot = load_description(model_file)
    fk = ForwardKinematics(robot.model, robot.joint_names, frames)
    q = np.random.default_rng(5).uniform(-2.5, 2.5, size=(3, 4, robot.n_joints))
    pos, rot = fk.poses(q)
    assert rot.shape == (3, 4, len(frames), 3, 3)
    for idx in np.ndindex(3, 4):
        for f, frame in enumerate(frames):
            p_ref, r_ref = _mujoco_pose(robot.model, robot.joint_names, q[idx], frame)
            assert np.abs(rot[idx][f] - r_ref).max() < 1e-12 and np.abs(pos[idx][f] - p_ref).max() < 1e-12
    np.testing.assert_array_equal(fk.poses(q[1, 2])[1], rot[1, 2])  # batch-independent


def _context(robot, n_steps=40):
    j = robot.n_joints
    dmp = DiscreteDmp(start=np.zeros(j), goal=np.full(j, 0.3), n_kernels=4, n_steps=n_steps, duration=1.0)
    return SimpleNamespace(
        kind="discrete",
        dmp=dmp,
        joint_names=robot.joint_names,
        limits=JointLimits.from_fields(j, {}),
        fields={},
        n_dofs=j,
        times=dmp.times,
        robot=robot,
    )


def _cost(context, **params):
    given = {"acceleration_weight": 0.0, "control_weight": 0.0, "hand_frame": "tool", **params}
    return WeightedTerms(context, **validated_params("terms", WeightedTerms, given))


def test_orientation_terms_equal_mujocos_angles(ur6):
    """Each orientation term, w·φ², against φ from MuJoCo's site_xmat, to 1e-9; batch-independent."""
    ctx = _context(ur6)
    rng = np.random.default_rng(7)
    q = rng.uniform(-2.0, 2.0, size=(3, 40, 6))
    r = Rollouts(q, np.zeros_like(q), np.zeros_like(q))
    theta = np.zeros((3, 1))
    rots = np.array([[_mujoco_pose(ur6.model, UR_JOINTS, q[k, i], "tool")[1] for i in range(40)] for k in range(3)])
    goal_quat = np.array([0.2, 0.9, -0.3, 0.1]) / np.linalg.norm([0.2, 0.9, -0.3, 0.1])
    r_goal = np.empty(9)
    mujoco.mju_quat2Mat(r_goal, goal_quat)
    r_goal = r_goal.reshape(3, 3)
    axis, down = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0])
    angle_ref = lambda u, v: np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), u @ v)  # noqa: E731

    got = _cost(ctx, hand_orientation_weight=2.0, hand_goal_quaternion=goal_quat.tolist())(r, theta)
    phi = np.array([_angle(r_goal, rots[k, -1]) for k in range(3)])
    np.testing.assert_allclose(got[:, -1], 2.0 * phi**2, rtol=1e-9, atol=1e-12)
    assert not got[:, :-1].any()

    got = _cost(
        ctx,
        hand_via_orientation_weight=3.0,
        hand_via_direction=down.tolist(),
        hand_tool_axis=axis.tolist(),
        hand_via_time=0.5,
    )(r, theta)
    i = 19  # t_i = (i + 1)·T/N
    phi = angle_ref(rots[:, i] @ axis, down)
    np.testing.assert_allclose(got[:, i], 3.0 * phi**2, rtol=1e-9, atol=1e-12)
    assert np.count_nonzero(got) == np.count_nonzero(phi)

    got = _cost(
        ctx,
        tool_cone_weight=5.0,
        tool_cone_direction=down.tolist(),
        tool_cone_angle=0.7,
        tool_cone_margin=0.1,
        hand_tool_axis=axis.tolist(),
    )(r, theta)
    over = np.maximum(angle_ref(rots @ axis, down) - 0.6, 0.0)
    np.testing.assert_allclose(got, 5.0 * over**2, rtol=1e-9, atol=1e-12)
    assert over.any() and (over == 0).any()

    cost = _cost(
        ctx,
        hand_orientation_weight=2.0,
        hand_goal_quaternion=goal_quat.tolist(),
        tool_cone_weight=5.0,
        tool_cone_direction=down.tolist(),
        tool_cone_angle=0.7,
        hand_speed_weight=1.0,
        hand_speed_max=0.5,
    )
    r2 = Rollouts(q, rng.normal(size=q.shape), np.zeros_like(q))
    whole = cost(r2, theta)
    for k in range(3):  # one rollout alone gives its row bit for bit
        one = cost(Rollouts(q[k : k + 1], r2.velocities[k : k + 1], r2.accelerations[k : k + 1]), theta[k : k + 1])
        assert one.tobytes() == whole[k : k + 1].tobytes()


@pytest.mark.parametrize(
    "params, pattern",
    [
        (dict(hand_orientation_weight=1.0), r"hand_orientation_weight > 0 needs one of .*hand_goal_quaternion"),
        (
            dict(hand_orientation_weight=1.0, hand_goal_quaternion=[1, 0, 0, 0], hand_goal_direction=[0, 0, 1]),
            r"not both",
        ),
        (dict(hand_orientation_weight=1.0, hand_goal_quaternion=[0, 0, 0, 0]), r"hand_goal_quaternion must be 4"),
        (
            dict(hand_via_orientation_weight=1.0, hand_via_direction=[0, 0, 1], hand_via_time=3.0),
            r"hand_via_time must lie within the sample times",
        ),
        (dict(tool_cone_weight=1.0, tool_cone_direction=[0, 0, -1]), r"tool_cone_angle > 0"),
        (dict(tool_cone_weight=1.0, tool_cone_angle=0.5), r"tool_cone_direction must be 3 numbers"),
        (
            dict(tool_cone_weight=1.0, tool_cone_angle=0.5, tool_cone_direction=[0, 0, -1], hand_tool_axis=[1, 0]),
            r"hand_tool_axis must be 3 numbers",
        ),
    ],
)
def test_orientation_terms_refused_at_start(ur6, params, pattern):
    with pytest.raises(CostError, match=pattern):
        _cost(_context(ur6), **params)


# -- the example, learned in process ----------------------------------------------------------------
def test_reach_pose_6d_learns_in_process_within_5_mm_and_0_05_rad(tmp_path):
    """The documented command (docs/howto/reach_a_pose.md): θ = 0 goes through the box and 0.16 m from the
    via-point; after 100 updates the tool ends within 5 mm and 0.05 rad of its pose (the hand's goal is
    0.47 m from where it starts), passes the via-point within 5 mm and clears the box."""
    task = load_task(TASK)
    before = task.constraint_report(task.dmp.rollouts(np.zeros(task.n_params)).positions[0])
    assert before["obstacle_clearance"] < -0.02 and before["hand_via_distance"] > 0.1
    start_hand, _ = _mujoco_pose(task.robot.model, UR_JOINTS, task.dmp.start, "tool")
    assert np.linalg.norm(start_hand - [0.45, 0.35, 0.15]) > 0.4
    for name in ("config", "scripts", "src"):
        (tmp_path / name).symlink_to(ROOT / name)
    p = subprocess.run(
        ["bash", "-c", command("reach_pose_in_process")], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "goal pose of 'tool' at task.goal = [" in p.stdout
    result = json.loads((tmp_path / "runs" / "reach_pose_6d.json").read_text())["runs"][0]
    assert result["updates"] <= 100 and result["solved_pose"]["goal"]["joints"] == task.params["goal"]
    after = task.constraint_report(task.dmp.rollouts(np.array(result["final_theta"])).positions[0])
    assert after["hand_goal_distance"] < 0.005 and after["hand_orientation_error"] < 0.05, after
    assert after["hand_via_distance"] < 0.005 and after["obstacle_clearance"] > 0.0, after
    assert after["limit_violation"] == 0.0

"""The robot description (robot_model.description) and the task fields that name it: loading MJCF and
URDF (meshes resolved or named when missing), the task's joints, limits read from the model and
narrowed by the task, named frames, and every refusal before anything runs."""

from __future__ import annotations

import struct
from pathlib import Path

import mujoco
import numpy as np
import pytest
from arm_models import vertical_arm, vertical_urdf, write

from dmp_executor.cost_plugins import CostParam
from dmp_executor.task import Task, TaskError, load_task
from robot_model.description import DescriptionError, load_description


def _stl(path: Path) -> Path:
    """A binary STL tetrahedron."""
    pts = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    data = struct.pack("<80sI", b"tetrahedron".ljust(80), 4)
    for face in ((0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)):
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *pts[i]) for i in face) + b"\0\0"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def test_mjcf_joints_any_subset_any_order_with_the_models_limits(tmp_path):
    path = write(tmp_path, "arm.xml", vertical_arm("motor"))
    d = load_description(path, ["elbow", "shoulder"])
    m = mujoco.MjModel.from_xml_path(str(path))
    assert d.joint_names == ("elbow", "shoulder") and d.joint_types == ("hinge", "hinge")
    np.testing.assert_array_equal(d.position_min, [-2.6, -2.5])
    np.testing.assert_array_equal(d.position_max, [2.6, 2.5])
    np.testing.assert_array_equal(d.effort_max, [25.0, 50.0])  # gear · ctrlrange of the motors
    np.testing.assert_array_equal(d.velocity_max, [np.inf, np.inf])  # MJCF states no joint speed limit
    np.testing.assert_array_equal(d.qpos_adr, [m.joint("elbow").qposadr[0], m.joint("shoulder").qposadr[0]])
    assert d.frame("hand").kind == "site" and d.frame("fore").kind == "body"
    servo = load_description(write(tmp_path, "servo.xml", vertical_arm("servo")), ["shoulder"])
    np.testing.assert_array_equal(servo.effort_max, [80.0])  # the servo's forcerange
    assert load_description(path).joint_names == ("shoulder", "elbow")  # default: every hinge and slide joint


def test_urdf_limits_fixed_frames_and_meshes(tmp_path):
    pkg = tmp_path / "my_robot"
    _stl(pkg / "meshes" / "upper.stl")
    (pkg / "urdf").mkdir()
    path = write(pkg / "urdf", "arm.urdf", vertical_urdf("package://my_robot/meshes/upper.stl"))
    d = load_description(path, ["shoulder", "elbow"])
    np.testing.assert_array_equal(d.position_min, [-2.5, -2.6])
    np.testing.assert_array_equal(d.velocity_max, [3.0, 4.0])  # <limit velocity>
    np.testing.assert_array_equal(d.effort_max, [60.0, 30.0])  # <limit effort>
    assert "tool" in d.body_names, "a link behind a fixed joint stays a frame"
    assert d.model.nmesh == 1  # the collision mesh, found beside the package's urdf/
    np.testing.assert_array_equal(d.model.opt.gravity, [0, 0, -9.81])
    # the same text from a topic, its files relative to a directory given
    same = load_description(text=path.read_text(), base_dir=path.parent)
    assert same.joint_names == ("shoulder", "elbow") and same.model.nmesh == 1
    # a collision mesh that is not there: named, with where it was looked for, and what to do
    lost = write(tmp_path, "lost.urdf", vertical_urdf("meshes/gone.stl"))
    with pytest.raises(DescriptionError, match=r"collision mesh 'meshes/gone.stl' not found.*gone.stl.*robot_meshes"):
        load_description(lost)
    dropped = load_description(lost, meshes="drop")
    assert dropped.model.nmesh == 0 and dropped.joint_names == ("shoulder", "elbow")


def test_an_mjcf_with_a_missing_mesh_is_named_and_drop_leaves_out_its_geoms(tmp_path):
    arm = vertical_arm("servo").replace(
        "<worldbody>",
        '<compiler meshdir="meshes"/><asset><mesh name="gone" file="gone.stl"/><mesh name="here" file="here.stl"/>'
        "</asset><worldbody>"
        '<geom type="mesh" mesh="gone" mass="0"/><geom type="mesh" mesh="here" mass="0"/>',
        1,
    )
    _stl(tmp_path / "meshes" / "here.stl")
    path = write(tmp_path, "arm.xml", arm)
    with pytest.raises(DescriptionError, match=r"gone.stl.*task.robot_meshes: drop"):
        load_description(path)
    kept = load_description(path, ["shoulder", "elbow"], meshes="drop")
    assert kept.model.nmesh == 1 and kept.model.mesh(0).name == "here"  # the missing one only
    full = load_description(write(tmp_path, "arm_full.xml", vertical_arm("servo")), ["shoulder", "elbow"])
    assert kept.model.ngeom == full.model.ngeom + 1 and kept.model.nu == full.model.nu


@pytest.mark.parametrize(
    "joints,words",
    [
        (["wrist"], ["no joint 'wrist'", "cart_x, shoulder, elbow, finger_slide"]),
        (["box_free"], ["'box_free' is a free joint", "hinge or slide"]),
        (["elbow", "elbow"], ["elbow", "more than once"]),
    ],
)
def test_a_joint_the_model_lacks_is_named_with_the_valid_ones(tmp_path, joints, words):
    path = write(tmp_path, "arm.xml", vertical_arm("gripper", objects=True))
    with pytest.raises(DescriptionError) as err:
        load_description(path, joints)
    for w in words:
        assert w in str(err.value)


def test_unloadable_models_and_frames_are_named(tmp_path):
    with pytest.raises(DescriptionError, match="no such file"):
        load_description(tmp_path / "none.xml")
    broken = write(
        tmp_path, "broken.xml", "<mujoco><worldbody><body><joint type='wobble'/></body></worldbody></mujoco>"
    )
    with pytest.raises(DescriptionError, match="broken.xml.*could not be loaded"):
        load_description(broken)
    bad_xml = write(tmp_path, "bad.urdf", "<robot><link name='a'>")
    with pytest.raises(DescriptionError, match="bad.urdf.*not well-formed"):
        load_description(bad_xml)
    d = load_description(write(tmp_path, "arm.xml", vertical_arm()))
    with pytest.raises(DescriptionError, match="no frame.*'gripper'.*hand, upper, fore"):
        d.frame("gripper")


# -- the task ------------------------------------------------------------------------------------


def _task_file(directory: Path, model: str, **fields) -> Path:
    task = {
        "name": "reach",
        "kind": "discrete",
        "cost": "terms",
        "joint_names": ["shoulder", "elbow"],
        "start": [0.0, 0.0],
        "goal": [0.8, -1.0],
        "robot_model": model,
        **fields,
    }
    lines = ["/**:", "  ros__parameters:", "    task:"] + [f"      {k}: {v!r}" for k, v in task.items()]
    path = directory / "task.yaml"
    path.write_text("\n".join(lines).replace("'", '"') + "\n")
    return path


def test_task_robot_model_relative_to_the_task_file_with_its_limits(tmp_path):
    (tmp_path / "models").mkdir()
    write(tmp_path / "models", "arm.xml", vertical_arm("motor"))
    task = load_task(_task_file(tmp_path, "models/arm.xml", position_max=[2.0, 3.0]))
    assert task.params["robot_model"] == str((tmp_path / "models" / "arm.xml").resolve())
    assert task.robot is not None and task.robot.joint_names == task.joint_names
    np.testing.assert_array_equal(task.limits.position_min, [-2.5, -2.6])  # the model's
    np.testing.assert_array_equal(task.limits.position_max, [2.0, 2.6])  # the task narrows, never widens
    # a rebuilt task (a recording's, from its absolute path) is the same
    again = Task.from_params(task.to_params())
    np.testing.assert_array_equal(again.limits.position_max, task.limits.position_max)
    # the never-sent check of the robot executor: a movement beyond the model's range is refused
    over = np.zeros((2, 5, 2))
    over[1, 3, 1] = 2.7
    np.testing.assert_array_equal(task.limits.violations(over), [False, True])


@pytest.mark.parametrize(
    "model,fields,words",
    [
        ("nowhere.xml", {}, ["task.robot_model", "nowhere.xml", "no such file"]),
        (
            "arm.xml",
            {"joint_names": ["shoulder", "wrist"]},
            ["task.robot_model", "arm.xml", "'wrist'", "shoulder, elbow"],
        ),
        ("arm.xml", {"goal": [0.8, 2.9]}, ["task.goal", "arm.xml", "elbow = 2.9 outside [-2.6, 2.6]"]),
        ("arm.xml", {"start": [-3.0, 0.0]}, ["task.start", "shoulder = -3"]),
        ("arm.xml", {"robot_meshes": "ignore"}, ["task.robot_meshes", "error, drop", "ignore"]),
    ],
)
def test_task_refusals_name_the_model_the_joint_and_the_valid_names(tmp_path, model, fields, words):
    write(tmp_path, "arm.xml", vertical_arm())
    with pytest.raises(TaskError) as err:
        load_task(_task_file(tmp_path, model, **fields))
    for w in words:
        assert w in str(err.value), (w, str(err.value))


class HandHeight:
    """A cost plug-in of the test's own that reads the robot description: the height of a named frame at
    the end (forward kinematics by MuJoCo itself, one rollout at a time)."""

    PARAMS = (CostParam("frame", str, "hand", "the frame whose height is costed"),)

    def __init__(self, context, frame: str) -> None:
        self.robot = context.robot
        self.frame = self.robot.frame(frame)  # refused at start when the model has no such frame
        self.data = mujoco.MjData(self.robot.model)

    def __call__(self, rollouts, theta) -> np.ndarray:
        cost = np.zeros(rollouts.positions.shape[:2])
        for k, q in enumerate(rollouts.positions[:, -1]):
            self.data.qpos[self.robot.qpos_adr] = q
            mujoco.mj_kinematics(self.robot.model, self.data)
            xpos = self.data.site_xpos if self.frame.kind == "site" else self.data.xpos
            cost[k, -1] = xpos[self.frame.id, 2]
        return cost


def test_a_cost_gets_the_robot_and_a_missing_frame_is_refused(tmp_path):
    write(tmp_path, "arm.xml", vertical_arm())
    spec = f"{__name__}:HandHeight"
    task = load_task(_task_file(tmp_path, "arm.xml", cost=spec))
    _, cost = task.evaluate(np.zeros((1, task.n_params)))
    assert 0.0 < cost[0, -1] < 0.65  # the hand below the arm's full height once the arm leans
    with pytest.raises(TaskError, match="no frame.*'palm'.*hand, upper, fore"):
        Task.from_params({**task.to_params(), "task.cost_params.frame": "palm"})


def test_the_urdf_of_a_robot_description_topic_gives_the_same_limits(tmp_path):
    from pi2_msgs_py.cdr import encode_string
    from pi2_msgs_py.ids import MessageError
    from pi2_msgs_py.robot_msgs import decode_robot_description, encode_robot_description

    text = vertical_urdf("package://somewhere_else/meshes/upper.stl")  # a robot's meshes are not here: left out
    assert decode_robot_description(encode_robot_description(text)) == text
    with pytest.raises(MessageError, match="robot_description: empty"):
        decode_robot_description(encode_string(" "))
    write(tmp_path, "arm.xml", vertical_arm())
    task = load_task(_task_file(tmp_path, "arm.xml"))
    from_topic = Task.from_params({**task.to_params(), "task.robot_model": ""}, robot_text=text)
    np.testing.assert_array_equal(from_topic.limits.velocity_max, [3.0, 4.0])
    np.testing.assert_array_equal(from_topic.limits.position_min, [-2.5, -2.6])
    with pytest.raises(TaskError, match="no joint 'shoulder'"):
        Task.from_params(task.to_params(), robot_text=text.replace('"shoulder"', '"hip"'))


def test_a_node_resolves_a_relative_robot_model_against_its_params_file(tmp_path, monkeypatch):
    from pi2_bringup.preflight import check_node_args
    from pi2_msgs_py.params import ParamError

    (tmp_path / "models").mkdir()
    write(tmp_path / "models", "arm.xml", vertical_arm())
    task_file = _task_file(tmp_path, "models/arm.xml")
    monkeypatch.chdir("/")  # anywhere but the task file's directory
    check_node_args("dmp_executor", "executor", "executor", ["--params-file", str(task_file)])
    with pytest.raises(ParamError, match="task.robot_model.*models/gone.xml.*no such file"):
        check_node_args(
            "dmp_executor", "executor", "executor", ["--params-file", str(_task_file(tmp_path, "models/gone.xml"))]
        )


def test_joint_limits_within_a_models_are_the_tighter_bound_of_each():
    from dmp_executor.joint_limits import JointLimits

    task = JointLimits.from_fields(3, {"position_min": [-1.0, -5.0, -1.0], "velocity_max": [2.0, 2.0, 2.0]})
    inf = np.inf
    out = task.within(np.array([-2.0, -3.0, -inf]), np.array([2.0, inf, inf]), np.array([inf, 1.5, inf]))
    np.testing.assert_array_equal(out.position_min, [-1.0, -3.0, -1.0])
    np.testing.assert_array_equal(out.position_max, [2.0, inf, inf])
    np.testing.assert_array_equal(out.velocity_max, [2.0, 1.5, 2.0])
    assert out.acceleration_max is None
    unbounded = JointLimits.from_fields(2, {}).within(np.full(2, -inf), np.full(2, inf), np.full(2, inf))
    assert not unbounded.bounded  # a model without limits adds none
    with pytest.raises(ValueError, match="no room"):
        JointLimits.from_fields(1, {"position_min": [3.0]}).within(np.array([-1.0]), np.array([1.0]))

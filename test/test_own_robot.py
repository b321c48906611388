"""A task that names its own robot model (task.robot_model), through the launcher and ROS 2: every
mistake of the description is refused before any node starts (exit 2, naming the model, the joint and
the valid names), and learning on simulated arms of that model gives the same costs on 1 and 2 arms."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from arm_models import vertical_arm, vertical_urdf, write
from conftest import run_launcher

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]


def _task(directory: Path, model: str = "models/arm.xml", **fields) -> Path:
    """A discrete reach of the vertical arm's two joints through a via-point (eq. 1), its model beside it."""
    (directory / "models").mkdir(exist_ok=True)
    write(directory / "models", "arm.xml", vertical_arm("motor"))
    write(directory / "models", "servo.xml", vertical_arm("servo"))
    task = {
        "name": "vertical_reach",
        "kind": "discrete",
        "robot_model": model,
        "joint_names": ["shoulder", "elbow"],
        "start": [0.0, 0.0],
        "goal": [0.8, -1.0],
        "via_point": [0.5, -0.2],
        "via_time": 0.3,
        **fields,
    }
    lines = ["/**:", "  ros__parameters:", "    lambda_init: 100.0", "    task:"]
    lines += [f"      {k}: {json.dumps(v)}" for k, v in task.items()]
    path = directory / "task.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    "fields,extra,words",
    [
        ({"model": "models/gone.xml"}, [], ["task.robot_model", "gone.xml", "no such file"]),
        ({"joint_names": ["shoulder", "wrist"]}, [], ["arm.xml", "no joint 'wrist'", "shoulder, elbow"]),
        ({"goal": [0.8, -2.9]}, [], ["task.goal", "arm.xml", "elbow = -2.9 outside [-2.6, 2.6]"]),
        ({}, ["--sim-param", "command_interface:=torque"], ["command_interface", "torque", "auto, effort, position"]),
        ({}, ["--sim-param", "gains_frequency:=0.0"], ["gains_frequency", "0.0", "[0.1, 100]"]),
        (
            {"model": "models/servo.xml"},
            ["--sim-param", "command_interface:=effort"],
            ["servo.xml", "'shoulder'", "command_interface: position"],
        ),
    ],
)
def test_the_launcher_refuses_a_bad_robot_description_before_any_node_starts(fields, extra, words, ros_env, tmp_path):
    task = _task(tmp_path, **fields)
    p = subprocess.run(
        RUN + ["--task", str(task), "--robot", "sim", "--no-record", "--updates", "2"] + extra,
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)
    assert "[learner]" not in p.stdout and "[sim_arm" not in p.stdout  # nothing was started


@pytest.mark.slow
def test_learning_on_arms_of_the_tasks_own_model_one_and_two_arms(ros_env, tmp_path):
    task = _task(tmp_path)
    costs = {}
    for robots in ("1", "2"):
        res = tmp_path / f"r{robots}.json"
        p = run_launcher(
            RUN
            + ["--task", str(task), "--robot", "sim", "--robots", robots, "--no-record", "--updates", "20"]
            + ["-p", "n_rollouts:=10", "--seed", "3", "--result", str(res)]
            + ["--robot-param", "command_path:=topic"],  # not about the action (test_trajectory_action.py)
            ros_env,
            240,
        )
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
        assert "effort interface on shoulder, elbow" in p.stdout
        costs[robots] = json.loads(res.read_text())["runs"][0]["costs"]
    assert costs["1"] == costs["2"]  # bit for bit, however many arms
    assert costs["1"][-1] < costs["1"][0] / 3, costs["1"]  # the measured cost falls


PUBLISHER = """
import sys, time, rclpy
from pi2_msgs_py import topics as t
from pi2_msgs_py.robot_msgs import encode_robot_description
from pi2_msgs_py.ros_io import message_class
from pi2_msgs_py.qos import qos_for
rclpy.init()
node = rclpy.create_node("robot_state_publisher_stand_in")
kind = message_class(t.ROBOT_DESCRIPTION.type_name)
pub = node.create_publisher(kind, "robot_description", qos_for(t.ROBOT_DESCRIPTION))
pub.publish(encode_robot_description(open(sys.argv[1]).read()))
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def test_a_robot_executor_reads_the_urdf_from_robot_description_and_keeps_its_limits(ros_env, tmp_path):
    """No task.robot_model: the URDF comes from a latched robot_description topic (as robot_state_publisher
    offers it); its speed limit (0.5 rad/s at the shoulder, the movement needs more) bounds what is sent."""
    urdf = write(tmp_path, "arm.urdf", vertical_urdf().replace('velocity="3.0"', 'velocity="0.5"'))
    task = _task(tmp_path)
    text = task.read_text().replace('      robot_model: "models/arm.xml"\n', "")
    task.write_text(text)
    ns = f"/rd_{uuid.uuid4().hex[:8]}"
    pub = subprocess.Popen(
        [sys.executable, "-c", PUBLISHER, str(urdf), "120", "--ros-args", "-r", f"__ns:={ns}"],
        env=ros_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        res = tmp_path / "res.json"
        p = run_launcher(
            RUN
            + ["--task", str(task), "--robot", "sim", "--sim-model", str(urdf), "--no-record", "--updates", "1"]
            + ["-p", "n_rollouts:=4", "--robot-param", f"robot_description_topic:={ns}/robot_description"]
            + ["--result", str(res)],
            ros_env,
            120,
        )
    finally:
        pub.terminate()
        pub.wait(10)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert f"robot description on {ns}/robot_description: joints shoulder, elbow" in p.stdout
    # every rollout and the final mean are not sent; the first 3 lines are said, then one per 10 s
    assert 3 <= p.stdout.count("leaves the task's joint limits: not sent") <= 4 + 1


def test_a_node_started_by_hand_finds_the_model_beside_its_task_file(ros_env, tmp_path):
    from pi2_bringup.launcher import find_executable

    task = _task(tmp_path)
    node = subprocess.Popen(
        [str(find_executable("dmp_executor", "executor")), "--ros-args", "--params-file", str(task)],
        env=ros_env,
        cwd="/",  # not the task file's directory
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        for line in node.stdout:
            lines.append(line)
            if "ready: task vertical_reach" in line or len(lines) > 50:
                break
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(30)
    assert any("ready: task vertical_reach" in line for line in lines), "".join(lines)

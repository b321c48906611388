"""The robot's FollowJointTrajectory action: the workspace's control_msgs (its type hashes are the real
package's), the simulated arm's goal handling without ROS (accept/reject, tolerances, abort codes) and
through ROS (a goal round trip, a path tolerance violation, preemption, rejection), and the robot
executor on it (the same costs as through the topic; an aborted or rejected goal is a fault that names
the controller's error)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pi2_bringup.launcher import find_executable
from pi2_msgs_py import trajectory_action as ta
from sim_robot.simulator import ArmSimulator, TrajectoryCommand
from sim_robot.trajectory_goal import GoalRejected, GoalTracker, JointToleranceSpec, check_goal, goal_tolerances

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
needs_action = pytest.mark.skipif(ta.action_type() is None, reason=ta.UNAVAILABLE)

# RIHS01 type hashes of the real control_msgs 5.8.0 (ROS 2 Jazzy's release), computed with
# rosidl_generator_type_description from that release's own .action/.msg files.
REFERENCE_HASHES = {
    "control_msgs/action/FollowJointTrajectory": "738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "control_msgs/action/FollowJointTrajectory_Goal": (
        "8a9060704b269608f5a340934cc26e66869dd14bdac29e2e7fd9ec8b9882d205"
    ),
    "control_msgs/action/FollowJointTrajectory_Result": (
        "8002e99ed2c14c6faa522f2a93c26d744c5982f254f9e98ff9c6f19789bdb220"
    ),
    "control_msgs/action/FollowJointTrajectory_Feedback": (
        "3fd0aaecf71725121ae1ff7f01098a5e0da581e672be18a6b2c286cb43d96b49"
    ),
    "control_msgs/action/FollowJointTrajectory_FeedbackMessage": (
        "80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71"
    ),
    "control_msgs/action/FollowJointTrajectory_SendGoal_Request": (
        "179c93691f1f6d1d115881ff88c3917b7cc6eac2ba4bf56766cc7c4389e19ef1"
    ),
    "control_msgs/action/FollowJointTrajectory_GetResult_Response": (
        "08eefbaa146ce02ba45898d5e99160afd6c4c54a30d159aee0f2ca6035b1580f"
    ),
    "control_msgs/msg/JointTolerance": "c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
    "control_msgs/msg/JointComponentTolerance": "739ea7566931944d33830fa10f1bf5e7a7fbdc3172bce7a7eaac642bd6e3ffa4",
}


# -- the interface package --------------------------------------------------------------------------------------
@needs_action
def test_control_msgs_type_hashes_are_the_real_packages():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("control_msgs"))
    got = {}
    for f in ("action/FollowJointTrajectory.json", "msg/JointTolerance.json", "msg/JointComponentTolerance.json"):
        for h in json.loads((share / f).read_text())["type_hashes"]:
            got[h["type_name"]] = h["hash_string"]
    for name, want in REFERENCE_HASHES.items():
        assert got[name] == "RIHS01_" + want, name
    action = ta.action_type()
    assert action.Result.PATH_TOLERANCE_VIOLATED == ta.ERROR_CODES["PATH_TOLERANCE_VIOLATED"] == -4
    assert {k: getattr(action.Result, k) for k in ta.ERROR_CODES} == ta.ERROR_CODES


def test_the_interface_package_states_its_licence():
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "src" / "control_msgs" / "package.xml").getroot()
    assert root.findtext("name") == "control_msgs" and root.findtext("license") == "BSD-3-Clause"
    assert root.findtext("export/build_type") == "ament_cmake"
    text = (ROOT / "src" / "control_msgs" / "LICENSE").read_text()
    assert "ros2_control Development Team" in text and "BSD 3-Clause" in text


# -- the goal handling, pure ----------------------------------------------------------------------------------
ARM = ("joint_x", "joint_y")


def test_goals_are_rejected_as_joint_trajectory_controller_does():
    times = np.array([0.5, 1.0])
    check_goal(ARM, ["joint_y"], times, 0, 10**9)  # a subset, start now: accepted
    cases = [
        (dict(joint_names=["joint_x", "elbow"]), "INVALID_JOINTS", "elbow"),
        (dict(joint_names=["joint_x", "joint_x"]), "INVALID_JOINTS", "once"),
        (dict(times=np.array([])), "INVALID_GOAL", "empty trajectory"),
        (dict(stamp_ns=10**9), "OLD_HEADER_TIMESTAMP", "before now"),  # starts 2 s ago, ends 1 s ago
        (dict(tolerances=[JointToleranceSpec("joint_z", 0.1)]), "INVALID_GOAL", "joint_z"),
        (dict(tolerances=[JointToleranceSpec("joint_x", -2.0)]), "INVALID_GOAL", "below -1"),
    ]
    for change, code, words in cases:
        args = dict(joint_names=list(ARM), times=times, stamp_ns=0, tolerances=())
        args.update(change)
        with pytest.raises(GoalRejected, match=words) as err:
            check_goal(ARM, args["joint_names"], args["times"], args["stamp_ns"], 3 * 10**9, args["tolerances"])
        assert err.value.code == code
    check_goal(ARM, list(ARM), times, int(2.5e9), 3 * 10**9)  # started 0.5 s ago, ends in 0.5 s: accepted


def test_tolerances_the_goals_over_the_defaults():
    tol = goal_tolerances(
        ARM,
        [JointToleranceSpec("joint_x", 0.2), JointToleranceSpec("joint_y", -1.0, 0.5)],
        [JointToleranceSpec("joint_y", 0.0, 0.03)],
        0.0,
        default_path=0.1,
        default_goal=0.05,
        stopped_velocity=0.01,
        default_goal_time=2.0,
    )
    np.testing.assert_array_equal(tol.path, [[0.2, 0.0], [0.0, 0.5]])  # given; -1: none; velocity default 0
    np.testing.assert_array_equal(tol.goal, [[0.05, 0.01], [0.05, 0.03]])  # 0: the default
    assert tol.goal_time == 2.0


def _follow(sim, tracker, cmd, steps, every=5):
    start, end = sim.command(cmd)
    for _ in range(steps // every):
        sim.advance(every)
        q_r, v_r = sim.reference(sim.step)
        out = tracker.check(sim.step, (q_r, v_r), (sim.positions, sim.velocities))
        if out is not None:
            return out
    return None


def test_a_movement_the_torque_limits_cannot_follow_violates_the_path_tolerance():
    sim = ArmSimulator("arm_2dof")
    times = np.array([0.1, 0.6])
    pos = np.array([[1.5, -1.0], [1.5, -1.0]])  # 1.5 rad in 0.1 s: beyond what 40 N·m can do
    tol = goal_tolerances(ARM, [JointToleranceSpec("joint_x", 0.05), JointToleranceSpec("joint_y", 0.05)], [], 0.0)
    tracker = GoalTracker(ARM, tol, sim.step, sim.step + 300, sim.h, pos[-1])
    out = _follow(sim, tracker, TrajectoryCommand(ARM, times, pos), 300)
    assert out.code == "PATH_TOLERANCE_VIOLATED" and "beyond tolerance 0.05" in out.text, out
    assert tracker.check(sim.step + 1, (np.zeros(2), np.zeros(2)), (np.zeros(2), np.zeros(2))) is out  # final


def test_a_slow_movement_succeeds_and_an_unreachable_rest_times_out():
    sim = ArmSimulator("arm_2dof")
    n = 200
    s = np.arange(1, n + 1) / n
    times = 2.0 * s
    pos = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, [0.4, -0.3])
    tol = goal_tolerances(ARM, [JointToleranceSpec("joint_x", 0.05), JointToleranceSpec("joint_y", 0.05)], [], 0.0)
    start = sim.step
    tracker = GoalTracker(ARM, tol, start, start + 1000, sim.h, pos[-1])
    out = _follow(sim, tracker, TrajectoryCommand(ARM, times, pos), 3000)
    assert out.code == "SUCCESSFUL" and sim.step >= start + 1000
    # at rest below 1e-12 rad/s within 0.02 s of the end: never (the arm still settles)
    sim.reset()
    tol = goal_tolerances(ARM, [], [JointToleranceSpec("joint_x", 0.0, 1e-12)], 0.02)
    start = sim.step
    tracker = GoalTracker(ARM, tol, start, start + 1000, sim.h, pos[-1])
    out = _follow(sim, tracker, TrajectoryCommand(ARM, times, pos), 3000)
    assert out.code == "GOAL_TOLERANCE_VIOLATED" and "joint_x velocity" in out.text, out


# -- through ROS ------------------------------------------------------------------------------------------------
class _Ros:
    """An rclpy context and node of the test's own, spun in a thread."""

    def __init__(self, ros_env, name):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
        self.node = Node(name, context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.05)

    def wait(self, future, timeout=30.0):
        end = time.monotonic() + timeout
        while not future.done():
            assert time.monotonic() < end, "no answer"
            time.sleep(0.01)
        return future.result()

    def close(self):
        self._stop = True
        self._thread.join(timeout=5)
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _sim_arm(ros_env, ns, *params):
    args = [str(find_executable("sim_robot", "sim_arm")), "--ros-args", "-r", f"__ns:=/{ns}", "-p", "model:=arm_2dof"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(
        args, env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.communicate()


def _goal(names, times, pos, path_tolerance=(), stamp_ns=0):
    from pi2_msgs_py import cdr

    data = cdr.encode_joint_trajectory(
        stamp_ns=stamp_ns,
        frame_id="",
        joint_names=list(names),
        times=times,
        positions=pos,
        velocities=None,
        accelerations=None,
    )
    return ta.make_goal(data, path_tolerance=path_tolerance)


@pytest.mark.ros
@needs_action
def test_the_simulated_arm_serves_goals_as_a_joint_trajectory_controller(ros_env):
    from rclpy.action import ActionClient

    arm = _sim_arm(ros_env, "jtc", "path_tolerance:=0.05")
    ros = _Ros(ros_env, "goal_probe")
    try:
        action = ta.action_type()
        name = "/jtc/joint_trajectory_controller/follow_joint_trajectory"
        client = ActionClient(ros.node, action, name)
        assert client.wait_for_server(timeout_sec=30), "no action server"
        # the server's feedback topic carries the real control_msgs' type hash
        end = time.monotonic() + 10
        while not (infos := ros.node.get_publishers_info_by_topic(name + "/_action/feedback")):
            assert time.monotonic() < end
            time.sleep(0.05)
        fb_hash = str(infos[0].topic_type_hash)
        assert REFERENCE_HASHES["control_msgs/action/FollowJointTrajectory_FeedbackMessage"] in fb_hash, fb_hash
        # a round trip: accepted, feedback (desired, actual, error), SUCCEEDED with SUCCESSFUL
        feedback = []
        times = np.array([0.5, 1.0])
        pos = np.array([[0.1, -0.1], [0.2, -0.2]])
        handle = ros.wait(client.send_goal_async(_goal(ARM, times, pos), feedback_callback=feedback.append))
        assert handle.accepted
        res = ros.wait(handle.get_result_async())
        assert res.status == 4 and res.result.error_code == 0, (res.status, res.result.error_string)
        assert feedback and list(feedback[-1].feedback.joint_names) == list(ARM)
        f = feedback[-1].feedback
        np.testing.assert_allclose(
            np.array(f.error.positions), np.array(f.desired.positions) - np.array(f.actual.positions), atol=1e-12
        )
        # a movement beyond the torque limits: ABORTED with PATH_TOLERANCE_VIOLATED (the server's default 0.05)
        fast = np.array([[1.5, -1.0], [1.5, -1.0]])
        handle = ros.wait(client.send_goal_async(_goal(ARM, np.array([0.1, 0.6]), fast)))
        res = ros.wait(handle.get_result_async())
        assert res.status == 6 and res.result.error_code == action.Result.PATH_TOLERANCE_VIOLATED
        assert "path tolerance violation" in res.result.error_string
        # preemption: a new goal aborts the running one
        slow = np.array([[0.0, 0.0], [0.0, 0.0]])
        # (600 s of simulated time: as fast as it can, the arm cannot finish it before the next goal arrives)
        first = ros.wait(client.send_goal_async(_goal(ARM, np.array([300.0, 600.0]), slow)))
        second = ros.wait(client.send_goal_async(_goal(ARM, np.array([0.5, 1.0]), pos)))
        r1, r2 = ros.wait(first.get_result_async()), ros.wait(second.get_result_async())
        assert r1.status == 6 and r1.result.error_code == action.Result.INVALID_GOAL
        assert "new incoming action" in r1.result.error_string
        assert r2.status == 4
        # rejected: unknown joints, an empty trajectory
        assert not ros.wait(client.send_goal_async(_goal(["joint_x", "elbow"], times, pos))).accepted
        assert not ros.wait(client.send_goal_async(_goal(ARM, np.zeros(0), np.zeros((0, 2))))).accepted
    finally:
        ros.close()
        _, err = _stop(arm)
    assert "rejected (INVALID_JOINTS)" in err and "rejected (INVALID_GOAL): empty trajectory" in err, err[-2000:]


def _costs(path):
    return json.loads(Path(path).read_text())["runs"][0]["costs"]


def _run_until(cmd, env, pattern, timeout=120):
    """Start a launcher, read its output until a line matches ``pattern``, then stop it (SIGINT)."""
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, found = [], None
    timer = threading.Timer(timeout, lambda: p.send_signal(signal.SIGINT))
    timer.start()
    try:
        for line in p.stdout:
            lines.append(line)
            if re.search(pattern, line):
                found = line
                break
    finally:
        timer.cancel()
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=60)
    return found, "".join(lines) + out


@pytest.mark.ros
@needs_action
def test_the_same_seed_through_the_action_and_the_topic_gives_the_same_costs(ros_env, tmp_path):
    res, out = {}, {}
    for path in ("action", "topic"):
        res[path] = tmp_path / f"{path}.json"
        cmd = RUN + ["--task", "discrete_2d", "--robot", "sim", "-p", "n_rollouts:=5", "--seed", "3"]
        cmd += ["--updates", "2", "--no-record", "--result", str(res[path]), "--robot-param", f"command_path:={path}"]
        p = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=240)
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
        out[path] = p.stdout + p.stderr
    assert (
        "trajectories go as goals of /arm0/joint_trajectory_controller/follow_joint_trajectory (action)"
        in out["action"]
    )
    assert "trajectories go to /arm0/joint_trajectory_controller/joint_trajectory (topic)" in out["topic"]
    assert _costs(res["action"]) == _costs(res["topic"])


@pytest.mark.ros
@needs_action
def test_a_goal_beyond_the_path_tolerance_is_aborted_and_a_fault(ros_env, tmp_path):
    cmd = RUN + ["--task", "discrete_2d", "--robot", "sim", "-p", "n_rollouts:=3", "--updates", "1", "--no-record"]
    cmd += ["--robot-param", "command_path:=action", "--robot-param", "path_tolerance:=0.0001"]
    found, text = _run_until(cmd, ros_env, r"the controller aborted the movement")
    assert found, text[-4000:]
    assert "PATH_TOLERANCE_VIOLATED (-4): Aborted due to path tolerance violation" in found, found
    assert "beyond tolerance 0.0001" in found and "no cost, executing it again" in found


class _Rejecting:
    """A stand-in FollowJointTrajectory server that rejects every goal."""

    def __init__(self, ros, name):
        from rclpy.action import ActionServer, GoalResponse

        self.goals = 0

        def on_goal(_goal):
            self.goals += 1
            return GoalResponse.REJECT

        self.server = ActionServer(
            ros.node, ta.action_type(), name, execute_callback=lambda h: None, goal_callback=on_goal
        )


@pytest.mark.ros
@needs_action
def test_a_server_that_rejects_every_goal_gives_a_clear_error(ros_env, tmp_path):
    arm = _sim_arm(ros_env, "ext")  # joint states and the reset; its own controller is not the one used
    ros = _Ros(ros_env, "standin")
    try:
        standin = _Rejecting(ros, "/ext/standin/follow_joint_trajectory")
        speed = tmp_path / "speed.yaml"  # --robot external needs a velocity limit
        speed.write_text("/**:\n  ros__parameters:\n    task:\n      velocity_max: [1000.0, 1000.0]\n")
        cmd = RUN + ["--task", "discrete_2d", "--robot", "external", "--params-file", str(speed)]
        cmd += ["-p", "n_rollouts:=3", "--updates", "1"]
        cmd += ["--no-record", "--controller", "ext/standin", "--joint-states-topic", "ext/joint_states"]
        cmd += ["--reset-service", "ext/reset_simulation", "--robot-param", "command_path:=action"]
        found, text = _run_until(cmd, ros_env, r"giving up rollouts")
    finally:
        ros.close()
        _stop(arm)
    assert found, text[-4000:]
    assert "the controller rejected the movement: goal rejected by /ext/standin/follow_joint_trajectory" in text
    assert standin.goals >= 2  # executed again once (max_attempts 2), then given up


@pytest.mark.ros
@pytest.mark.slow
@needs_action
def test_a_weak_arm_through_the_action_gets_an_answer_for_every_goal(ros_env, tmp_path):
    """The 7-DOF arm with weak motors, no gravity and a puck on slide joints (test/arm_models): its goals
    end (GOAL_TOLERANCE_VIOLATED, the default goal_time_tolerance) instead of waiting for an arm that creeps
    to rest, each rollout is measured and costed where the arm was, and the run ends with measured figures."""
    from arm_models import weak_arm_7dof, write

    model = write(tmp_path, "weak7.xml", weak_arm_7dof())
    task = tmp_path / "weak7.yaml"
    task.write_text(
        "/**:\n  ros__parameters:\n    task:\n      name: weak_7d\n      kind: discrete\n      cost: terms\n"
        f"      robot_model: {model}\n"
        "      joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]\n"
        "      start: [-0.6, 0.9, 0.4, 1.6, 0.4, 0.5, 0.4]\n      goal: [0.6, 1.4, -0.4, 1.0, -0.4, 1.0, -0.4]\n"
        "      n_kernels: 5\n      n_steps: 100\n"
        "      cost_params:\n        goal_weight: 1.0e+4\n        acceleration_weight: 1.0e-3\n"
        "    lambda_init: 1.0\n"
    )
    res = tmp_path / "weak7.json"
    cmd = RUN + ["--task", str(task), "--robot", "sim", "-p", "n_rollouts:=2", "--updates", "1", "--no-record"]
    cmd += ["--result", str(res), "--robot-param", "command_path:=action", "--robot-param", "settle_time:=1.0"]
    cmd += ["--robot-param", "goal_time_tolerance:=1.0"]
    p = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=300)
    text = p.stdout + p.stderr
    assert p.returncode == 0, text[-4000:]
    assert "gave no result" not in text and "GOAL_TOLERANCE_VIOLATED" in text, text[-4000:]
    assert "measured as it is" in text and "not at rest" in text
    run = json.loads(res.read_text())["runs"][0]
    assert run["measured_constraints"]["goal_distance"] > 0.01  # the weak arm did not get there
    assert run["not_sent"] == []

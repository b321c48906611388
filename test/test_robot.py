"""Learning on simulated arms through ROS 2 (run_pipeline.py --robot sim): the measured cost falls,
executed trajectories follow the planned ones, 1 and 2 arms give the same costs bit for bit, also
with one arm SIGKILLed mid-run; joint_states in another order with an extra joint; an arm that
never publishes; a rollout beyond the joint limits is not sent."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher
from doc_commands import command

from dmp_executor.joint_limits import LIMIT_PENALTY
from dmp_executor.task import load_task
from pi2_analysis import load_run, summary
from pi2_bringup.launcher import find_executable
from pi2_msgs_py.trajectories import decode_trajectory
from pi2_recording.reader import iter_raw

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
# rad: the stated tolerance of executed against planned positions (docs/results/robot.md)
TRACKING_TOLERANCE = float(command("robot-tracking-tolerance").split()[0])


def _no_speed_bound(tmp_path):
    """A params file stating a velocity limit far above any rollout's: --robot external needs one."""
    path = tmp_path / "speed.yaml"
    path.write_text("/**:\n  ros__parameters:\n    task:\n      velocity_max: [1000.0, 1000.0]\n")
    return path


QUICK = ["--task", "discrete_2d", "--robot", "sim", "-p", "n_rollouts:=20", "--seed", "2"]
TOPIC = [
    "--robot-param",
    "command_path:=topic",
]  # for runs not about the action (test_trajectory_action.py is): 3x faster


def _alive(marker):
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line]


def _costs(path):
    return json.loads(Path(path).read_text())["runs"][0]["costs"]


@pytest.mark.slow
def test_learning_on_sim_arms_one_two_and_one_killed(ros_env, tmp_path):
    # one arm, 30 updates, recorded with every planned trajectory
    rec, res = tmp_path / "one.mcap", tmp_path / "one.json"
    p = run_launcher(
        RUN + QUICK + TOPIC + ["--updates", "30", "--record", str(rec), "--record-trajectories", "--result", str(res)],
        ros_env,
        240,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    one = _costs(res)
    assert one[-1] < one[0] / 5, (one[0], one[-1])
    planned, executed = {}, {}
    for topic, _, _, data in iter_raw(rec, topics=["/rollout_trajectories", "/executed_trajectories"]):
        tr = decode_trajectory(data)
        (planned if topic == "/rollout_trajectories" else executed)[(tr.iteration, tr.rollout)] = tr
    assert len(executed) == 30 * 20 + 1 and executed.keys() == planned.keys()
    task = load_task(ROOT / "config" / "discrete_2d.yaml")
    last = executed[(30, 0)]  # the movement on the step times, then its settle phase on the same grid
    n = task.n_steps
    np.testing.assert_array_equal(last.times[:n], np.rint(task.dmp.times * 1e9) / 1e9)
    np.testing.assert_allclose(np.diff(last.times), task.dmp.times[0], atol=1e-9)
    worst = max(np.abs(executed[k].positions[:n] - planned[k].positions).max() for k in executed if k[0] >= 20)
    assert worst < TRACKING_TOLERANCE, worst
    # the measured cost is the task's cost of the executed motion, not of the plan
    kinematic = float(task.evaluate(np.zeros((1, task.n_params)))[1].sum())
    assert one[0] != kinematic and abs(one[0] / kinematic - 1) < 0.1
    row = summary([load_run(rec)])[0]  # the analysis says where the costs come from, beside the kinematic J*
    assert row["costs_from"] == "robot (measured)" and row["final_cost"] == one[-1] and row["optimum"] < one[-1]

    # two arms: the same costs, bit for bit (the first 10 updates)
    res2 = tmp_path / "two.json"
    p = run_launcher(
        RUN + QUICK + TOPIC + ["--updates", "10", "--robots", "2", "--no-record", "--result", str(res2)], ros_env, 240
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert _costs(res2) == one[:11]
    assert "robot_executor_0" in p.stdout and "robot_executor_1" in p.stdout

    # two arms, one SIGKILLed mid-run: the other finishes the run, with the same costs
    ns = f"robokill_{uuid.uuid4().hex[:8]}"
    res3 = tmp_path / "killed.json"
    run = subprocess.Popen(
        RUN
        + QUICK
        + TOPIC
        + [
            "--updates",
            "10",
            "--robots",
            "2",
            "--no-record",
            "--result",
            str(res3),
            "--namespace",
            ns,
            "--progress-every",
            "1",
            "--coordinator-param",
            "retry_timeout:=0.5",
            "--robot-param",
            "joint_state_timeout:=0.5",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    for line in run.stdout:
        lines.append(line)
        if "update 2/" in line:
            # the learner is held while the arm dies, so updates are left for its executor to find it gone
            alive = _alive(ns)
            learner = [x for x in alive if "__node:=learner" in x]
            victim = [x for x in alive if "__node:=sim_arm_1" in x]
            assert learner and victim, alive
            os.kill(int(learner[0].split()[0]), signal.SIGSTOP)
            try:
                os.kill(int(victim[0].split()[0]), signal.SIGKILL)
            finally:
                os.kill(int(learner[0].split()[0]), signal.SIGCONT)
            break
    out, _ = run.communicate(timeout=240)
    text = "".join(lines) + out
    assert run.returncode == 0, text[-4000:]
    assert "'sim_arm_1' exited with code -9" in text
    assert "no JointState on /" + ns + "/arm1/joint_states" in text, text[-4000:]
    assert _costs(res3) == one[:11]


def test_external_robot_mode_drives_a_running_arm(ros_env, tmp_path):
    """--robot external: robot executors only, for an arm started on its own (here a sim_arm in /ext);
    the same seed gives the costs of --robot sim."""
    arm = subprocess.Popen(
        [str(find_executable("sim_robot", "sim_arm")), "--ros-args", "-r", "__ns:=/ext", "-p", "model:=arm_2dof"],
        env=ros_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        res, ref = tmp_path / "ext.json", tmp_path / "sim.json"
        p = run_launcher(
            RUN
            + QUICK[:2]
            + TOPIC
            + [
                "--robot",
                "external",
                "--params-file",
                str(_no_speed_bound(tmp_path)),
                "-p",
                "n_rollouts:=20",
                "--seed",
                "2",
                "--updates",
                "2",
                "--controller",
                "ext/joint_trajectory_controller",
                "--joint-states-topic",
                "ext/joint_states",
                "--reset-service",
                "ext/reset_simulation",
                "--no-record",
                "--result",
                str(res),
            ],
            ros_env,
            120,
        )
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
        assert "[sim_arm]" not in p.stdout
    finally:
        os.killpg(arm.pid, signal.SIGINT)
        arm.wait(timeout=20)
    # the reference, with progress every 0.3 s of wall time: costs unchanged
    more = ["--updates", "2", "--no-record", "--result", str(ref), "-p", "progress_seconds:=0.3"]
    p = run_launcher(RUN + QUICK + TOPIC + more, ros_env, 120)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert _costs(res) == _costs(ref)
    assert re.search(r"rollouts handed out: robot_executor \d+ \(100%, [0-9.e+]+/s over the run\)", p.stdout)
    # progress mid-iteration: the simulated arm paced at 10x real time keeps an iteration open for
    # seconds, across the learner's 1 s checks (its costs are not compared: with the arm's clock running
    # on while the executor waits, a loaded machine changed them, seen once in a full run)
    paced = ["--updates", "1", "--no-record", "--result", str(tmp_path / "paced.json"), "-p", "progress_seconds:=0.3"]
    p = run_launcher(RUN + QUICK + TOPIC + paced + ["--real-time-factor", "10"], ros_env, 120)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "iteration 0 open: " in p.stdout and " execution(s) on the robot(s) so far" in p.stdout


def test_joint_states_in_another_order_with_an_extra_joint(ros_env, tmp_path):
    """The 2-D task on the 3-DOF arm whose joint_states list joint_z, a gripper, joint_y, joint_x."""
    res = tmp_path / "r.json"
    p = run_launcher(
        RUN
        + QUICK
        + TOPIC
        + [
            "--updates",
            "2",
            "--sim-model",
            "arm_3dof",
            "--no-record",
            "--result",
            str(res),
            "--sim-param",
            "joint_state_order:=[joint_z, gripper, joint_y, joint_x]",
        ],
        ros_env,
        120,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    costs = _costs(res)
    task = load_task(ROOT / "config" / "discrete_2d.yaml")
    kinematic = float(task.evaluate(np.zeros((1, task.n_params)))[1].sum())
    assert abs(costs[0] / kinematic - 1) < 0.1  # joint_x and joint_y were measured as themselves


def test_an_arm_that_never_publishes_is_named_within_the_timeout(ros_env):
    exe = str(find_executable("dmp_executor", "robot_executor"))
    p = subprocess.run(
        [
            exe,
            "--ros-args",
            "--params-file",
            str(ROOT / "config" / "discrete_2d.yaml"),
            "-p",
            "joint_states_topic:=nowhere/joint_states",
            "-p",
            "controller:=nowhere/jtc",
            "-p",
            "startup_timeout:=1.5",
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert p.returncode == 1, p.stdout + p.stderr
    err = p.stdout + p.stderr
    assert "no JointState on /nowhere/joint_states within 1.5 s" in err and "/nowhere/jtc/joint_trajectory" in err


def test_a_rollout_beyond_the_limits_is_not_sent(ros_env, tmp_path):
    """position_max below the goal: no rollout may go to the arm; each gets the penalty cost."""
    task_file = tmp_path / "limited.yaml"
    text = (ROOT / "config" / "discrete_2d.yaml").read_text()
    task_file.write_text(text.replace("      n_kernels: 10", "      position_max: [0.5, 0.5]\n      n_kernels: 10"))
    res = tmp_path / "r.json"
    p = run_launcher(
        RUN
        + [
            "--task",
            str(task_file),
            "--robot",
            "sim",
            "-p",
            "n_rollouts:=4",
            "--updates",
            "1",
            "--no-record",
            "--result",
            str(res),
        ],
        ros_env,
        120,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    task = load_task(task_file)
    plan, planned = task.evaluate(np.zeros((1, task.n_params)))
    penalty = task.limits.penalty(plan, task.dmp.dt, LIMIT_PENALTY)  # w·Δt·Σ_j (q_j − 0.5)⁺ at each step
    assert penalty.sum() > 0 and _costs(res)[0] == pytest.approx(float((planned + penalty).sum()), rel=1e-12)
    assert p.stdout.count("leaves the task's joint limits: not sent") >= 1
    assert "rollouts handed out: robot_executor 5 " in p.stdout


@pytest.mark.parametrize(
    "cmd,words",
    [
        (["sim_robot", "sim_arm", "-p", "model:=arm_9dof"], ("'model'", "arm_9dof", "arm_2dof, arm_3dof")),
        (["sim_robot", "sim_arm", "-p", "rate:=7.0"], ("'rate'", "7.0")),
        (["sim_robot", "sim_arm", "-p", "joint_state_order:=[joint_x]"], ("'joint_state_order'", "joint_y")),
        (
            ["dmp_executor", "robot_executor", "-p", "joint_states_reliability:=sometimes"],
            ("'joint_states_reliability'", "reliable, best_effort", "sometimes"),
        ),
    ],
)
def test_robot_nodes_refuse_bad_parameters(cmd, words, ros_env):
    exe = str(find_executable(cmd[0], cmd[1]))
    p = subprocess.run([exe, "--ros-args"] + cmd[2:], env=ros_env, capture_output=True, text=True, timeout=30)
    assert p.returncode == 2, p.stdout + p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


@pytest.mark.parametrize(
    "args,words",
    [
        (["--robot", "sim", "--robots", "0"], ("--robots", "0")),
        (["--robot", "sim", "--real-time-factor", "-1"], ("--real-time-factor", "-1")),
        (["--robot", "sim", "--task", "discrete_3d", "--sim-model", "arm_2dof"], ("arm_2dof", "joint_z")),
    ],
)
def test_launcher_refuses_bad_robot_options_before_starting(args, words, ros_env):
    p = subprocess.run(RUN + args + ["--no-record"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    for w in words:
        assert w in p.stderr, p.stderr
    assert "[learner]" not in p.stdout


@pytest.mark.slow
def test_real_time_gives_the_costs_of_as_fast_as_it_can(ros_env, tmp_path):
    """real_time_factor 1 (the arm's clock runs on while the executor waits; start_delay 0.1 s) and 0
    (time stands still): the same costs bit for bit."""
    res = {}
    for rtf in ("1", "0"):
        res[rtf] = tmp_path / f"rtf{rtf}.json"
        p = run_launcher(
            RUN
            + [
                "--task",
                "discrete_2d",
                "--robot",
                "sim",
                "--real-time-factor",
                rtf,
                "--updates",
                "1",
                "-p",
                "n_rollouts:=3",
                "--seed",
                "2",
                "--no-record",
                "--result",
                str(res[rtf]),
                "--coordinator-param",
                "retry_timeout:=5.0",
            ],
            ros_env,
            120,
        )
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert _costs(res["1"]) == _costs(res["0"])

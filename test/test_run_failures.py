"""A run that can no longer finish ends (issue: never hang): the rules as pure bookkeeping
(coordination.FailRun, start_gate.StartGate) and the whole pipeline, over DDS, for each way a run
gets stuck: no executor left, a watcher that never comes, a cost that raises on some rollouts.
Each ends with exit 1, one line saying why, and a recording finalized and marked failed."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher
from test_coordination import costs, matrix, ready, rollouts

from pi2_learner.coordination import CoordinatorProtocol, FailRun, RequestRollouts, RetryNotice
from pi2_learner.start_gate import WATCHED_TOPICS, StartGate
from pi2_recording.reader import read_metadata

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]


def of(kind, actions):
    return [a for a in actions if isinstance(a, kind)]


# -- the rules, without DDS -------------------------------------------------------------------------


def test_an_open_iteration_with_no_executor_for_executor_timeout_fails_the_run_once():
    connected = [0]
    p = CoordinatorProtocol(run_id="r1", n_connected=lambda: connected[0], executor_timeout=10.0)
    p.on_rollouts(rollouts(0), now=0.0)
    assert of(FailRun, p.on_timer(now=1.0, retry_timeout=2.0)) == []  # alone since 1.0
    connected[0] = 1  # an executor comes: the clock starts again when it goes
    assert of(FailRun, p.on_timer(now=8.0, retry_timeout=100.0)) == []
    connected[0] = 0
    assert of(FailRun, p.on_timer(now=9.0, retry_timeout=100.0)) == []
    assert of(FailRun, p.on_timer(now=18.5, retry_timeout=100.0)) == []  # 9.5 s alone
    fail = of(FailRun, p.on_timer(now=19.5, retry_timeout=100.0))
    assert len(fail) == 1 and fail[0].run == "r1" and fail[0].iteration == 0
    assert "no executor left" in fail[0].reason and "executor_timeout 10 s" in fail[0].reason
    assert "4 rollout(s)" in fail[0].reason
    assert of(FailRun, p.on_timer(now=30.0, retry_timeout=100.0)) == []  # once
    assert p.failed == fail[0]


def test_no_executor_between_iterations_is_no_failure():
    p = CoordinatorProtocol(run_id="r1", n_connected=lambda: 0, executor_timeout=1.0)
    assert p.on_timer(now=100.0, retry_timeout=2.0) == []  # nothing open: a coordinator waiting for a learner
    p.on_rollouts(rollouts(0), now=100.0)
    p.on_costs(costs(0, 0, matrix()), now=100.5)  # closed
    assert of(FailRun, p.on_timer(now=200.0, retry_timeout=2.0)) == []


def test_rollouts_without_a_new_cost_for_stall_timeout_fail_the_run_though_they_are_retried():
    """An executor that is there but gives no cost (its cost raises on these rollouts): the
    rollouts are handed out again every retry_timeout, and after stall_timeout the run fails."""
    p = CoordinatorProtocol(run_id="r1", n_connected=lambda: 1, stall_timeout=30.0)
    p.on_rollouts(rollouts(0), now=0.0)
    assert of(RequestRollouts, p.on_ready(ready(0), now=0.0))[0].rollouts == [0, 1, 2, 3]
    p.on_costs(costs(0, 0, matrix()[:2]), now=1.0)  # 0 and 1 come; 2 and 3 never do
    retries = 0
    for now in np.arange(2.0, 31.0, 1.0):
        p.on_ready(ready(0), now=now)
        actions = p.on_timer(now=float(now), retry_timeout=2.0)
        retries += len(of(RetryNotice, actions))
        assert of(FailRun, actions) == []
    assert retries >= 10  # handed out again all along
    fail = of(FailRun, p.on_timer(now=31.5, retry_timeout=2.0))
    assert len(fail) == 1 and "no new cost for 30 s (stall_timeout 30 s), 2 rollout(s) missing" in fail[0].reason


def test_timeouts_of_0_never_fail_the_run():
    p = CoordinatorProtocol(run_id="r1", n_connected=lambda: 0)
    p.on_rollouts(rollouts(0), now=0.0)
    assert of(FailRun, p.on_timer(now=1e7, retry_timeout=2.0)) == []


def test_a_watcher_that_never_comes_fails_the_start_after_watcher_timeout():
    gate = StartGate(expected=3, watchers=2, start_timeout=5.0, watcher_timeout=20.0, now=0.0)
    d = gate.check(subscribers=3, coordinators=1, watchers=1, now=19.0)
    assert not d.start and not d.failure
    d = gate.check(subscribers=3, coordinators=1, watchers=1, now=21.0)
    assert not d.start
    assert d.failure.startswith("the run cannot start: 1/2 watcher(s) (nodes that subscribe to ")
    assert all(name in d.failure for name in WATCHED_TOPICS) and "watcher_timeout 20 s" in d.failure
    late = StartGate(expected=3, watchers=0, start_timeout=0.0, watcher_timeout=20.0, now=0.0)
    assert "no coordinator" in late.check(subscribers=3, coordinators=0, watchers=0, now=25.0).failure
    ok = StartGate(expected=3, watchers=1, start_timeout=5.0, watcher_timeout=20.0, now=0.0)
    assert ok.check(subscribers=3, coordinators=1, watchers=1, now=100.0).start  # they came: no failure


# -- the pipeline, over DDS --------------------------------------------------------------------------


def _failed_run(args, env, tmp_path, timeout=90):
    rec = tmp_path / "run.mcap"
    p = run_launcher(RUN + ["--task", "discrete_2d", "--record", str(rec), *args], env, timeout)
    assert p.returncode == 1, p.stdout[-3000:] + p.stderr
    errors = p.stderr.strip().splitlines()
    assert len(errors) == 1 and errors[0].startswith("error: node 'learner': run "), p.stderr  # one line: why
    meta = read_metadata(rec)["pi2_run"]  # finalized: a seeking reader needs the summary
    assert meta["end"] == "failed" and meta["failure"], meta
    assert meta["failure"] in errors[0]
    return errors[0], p.stdout


@pytest.mark.ros
def test_a_run_with_no_executor_left_fails_after_executor_timeout(ros_env, tmp_path):
    error, _ = _failed_run(
        [
            "--executors",
            "0",
            "--remote-executors",
            "1",  # one that never comes
            "--updates",
            "3",
            "-p",
            "start_timeout:=1.0",
            "--coordinator-param",
            "executor_timeout:=2.0",
        ],
        ros_env,
        tmp_path,
    )
    assert "coordinator: no executor left: none connected for" in error and "executor_timeout 2 s" in error


@pytest.mark.ros
def test_a_watcher_that_never_comes_fails_the_run_after_watcher_timeout(ros_env, tmp_path):
    error, _ = _failed_run(
        ["--updates", "3", "--extra-subscribers", "1", "-p", "watcher_timeout:=3.0"], ros_env, tmp_path
    )
    assert "the run cannot start: 1/2 watcher(s)" in error and "watcher_timeout 3 s" in error


@pytest.mark.ros
def test_a_cost_that_raises_on_some_rollouts_gives_them_no_cost_and_the_run_fails_after_stall_timeout(
    ros_env, tmp_path
):
    """The executor lives on (it logs the cost's error, naming the cost, and gives those rollouts
    no cost); the coordinator hands them out again and fails the run after stall_timeout."""
    (tmp_path / "fragile_cost.py").write_text(
        textwrap.dedent(
            '''
            import numpy as np
            from dmp_executor.via_point_cost import ViaPointCost

            class Fragile(ViaPointCost):
                """The paper's cost, but it raises on any batch holding a rollout far from the mean."""

                def __call__(self, rollouts, theta):
                    if theta.shape[0] > 1 and np.abs(theta).max() > 30.0:
                        raise RuntimeError("cannot cost this one")
                    return super().__call__(rollouts, theta)
            '''
        )
    )
    task = tmp_path / "fragile.yaml"
    task.write_text(
        (ROOT / "config" / "discrete_2d.yaml").read_text().replace("cost: via_point", "cost: fragile_cost:Fragile", 1)
    )
    env = {**ros_env, "PYTHONPATH": f"{tmp_path}:{ros_env.get('PYTHONPATH', '')}"}
    rec = tmp_path / "run.mcap"
    p = run_launcher(
        RUN
        + [
            "--task",
            str(task),
            "--updates",
            "3",
            "--record",
            str(rec),
            "--coordinator-param",
            "retry_timeout:=0.5",
            "--coordinator-param",
            "stall_timeout:=4.0",
        ],
        env,
        120,
    )
    assert p.returncode == 1, p.stdout[-3000:] + p.stderr
    assert "cost 'fragile_cost:Fragile' raised RuntimeError: cannot cost this one while costing rollout(s)" in p.stdout
    assert "Traceback" not in p.stdout and "exited with code" not in p.stdout  # the executor lives on
    error = p.stderr.strip().splitlines()
    assert len(error) == 1 and "no new cost for" in error[0] and "stall_timeout 4 s" in error[0], p.stderr
    meta = read_metadata(rec)["pi2_run"]
    assert meta["end"] == "failed" and "stall_timeout" in meta["failure"]
    assert json.loads(meta["config"])["variant"] == "pibb-cma"


def _speed_limited_task(tmp_path, velocity_max):
    """discrete_2d with task.velocity_max (its θ = 0 peaks at 4.60 / 4.60 rad/s)."""
    task = tmp_path / "limited.yaml"
    text = (ROOT / "config" / "discrete_2d.yaml").read_text()
    task.write_text(text.replace("      n_kernels: 10", f"      velocity_max: {velocity_max}\n      n_kernels: 10"))
    return task


@pytest.mark.ros
def test_a_silent_robot_ends_the_run_at_once_naming_its_topic(ros_env, tmp_path):
    """The one robot executor exits after startup_timeout (no joint state on its topic): with no
    executor left and none remote the run fails then, not after executor_timeout; the initial θ beyond
    the speed limit was said once, before the start, with the remedy."""
    import time

    rec = tmp_path / "run.mcap"
    cmd = RUN + ["--task", str(_speed_limited_task(tmp_path, "[1.0, 1.0]")), "--robot", "external"]
    cmd += ["--joint-states-topic", "nowhere/joint_states", "--controller", "nowhere/jtc", "--updates", "1"]
    cmd += ["--robot-param", "startup_timeout:=1.5", "--coordinator-param", "executor_timeout:=300.0"]
    cmd += ["--record", str(rec)]
    t0 = time.monotonic()
    p = run_launcher(cmd, ros_env, 120)
    elapsed = time.monotonic() - t0
    assert p.returncode == 1, p.stdout[-3000:] + p.stderr
    assert elapsed < 1.5 + 25, elapsed  # start-up of the nodes, 1.5 s, the stop: not 300 s
    last = p.stderr.strip().splitlines()[-1]
    assert (
        last.startswith("error: no executor left") and "node 'robot_executor' (exit code 1): no JointState" in last
    ), p.stderr
    assert "no JointState on /nowhere/joint_states within 1.5 s" in last, p.stderr
    said = [line for line in p.stdout.splitlines() if "the initial θ leaves the task's joint limits" in line]
    assert (
        len(said) == 1
        and "joint_x |q̇| = 4.598 beyond velocity_max 1 by 3.6 (360 %) at t = 0.08 s" in said[0]
        and "a longer task.duration" in said[0]
    ), p.stdout
    assert read_metadata(rec)["pi2_run"]["end"] in ("interrupted", "failed")  # finalized: a reader finds its summary


def test_an_external_robot_without_speed_limits_is_refused_before_start(tmp_path):
    """docs/explanation/joint_limits.md's command, as written: exit 2 before anything starts."""
    import subprocess

    from doc_commands import command

    p = subprocess.run(
        ["bash", "-c", f"source scripts/env.sh && exec {command('limits_external_without_velocity_max').strip()}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "joint(s) joint_x, joint_y of task discrete_2d have no velocity limit" in p.stderr
    assert p.stderr.strip().endswith(
        "state task.velocity_max (J values, e.g. the datasheet's joint speeds, in rad/s or m/s)"
    )
    # a params file for every node that states them is enough
    extra = tmp_path / "speed.yaml"
    extra.write_text("/**:\n  ros__parameters:\n    task:\n      velocity_max: [5.0, 5.0]\n")
    p = subprocess.run(
        RUN + ["--task", "discrete_2d", "--robot", "external", "--params-file", str(extra), "--updates", "0"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "parameter 'updates'" in p.stderr and "velocity limit" not in p.stderr, p.stderr

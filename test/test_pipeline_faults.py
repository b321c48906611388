"""The ROS 2 pipeline, run for real (separate processes over DDS, localhost only, a domain id per
test): stops, kills, resumes and floods.  Behaviour checked: a signal to the launcher stops every
node within 5 s; a killed executor is replaced by retries and a killed node leaves the graph within
the project's DDS lease; a flood of bad messages on every topic is dropped, counted and logged at
most every 5 s, never in an update; a killed learner or coordinator resumes from its checkpoint
(mode 0600) with an undisturbed run's costs."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest
from pipeline_helpers import ROOT, RUN
from pipeline_helpers import alive as _alive
from pipeline_helpers import run as _run

from dmp_executor.task import load_task
from pi2_bringup.launcher import find_executable
from pi2_learner.experiment import run_experiment

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_to_the_launcher_stops_every_node_within_5_s(sig, ros_env):
    ns = f"stop_{uuid.uuid4().hex[:8]}"
    run = subprocess.Popen(
        RUN + ["--task", "discrete_2d", "--updates", "100000", "--namespace", ns, "--no-record"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    for line in run.stdout:
        if "update 50/" in line:
            break
    assert len(_alive(ns)) >= 3  # learner, coordinator, executor
    t0 = time.monotonic()
    run.send_signal(sig)
    rc = run.wait(timeout=10)
    took = time.monotonic() - t0
    print(f"stopped {took:.2f} s after the signal")  # measured 2.6-3.0 s
    assert took < 5.0  # the launcher SIGKILLs what is left after its 4 s stop_timeout: holds under load
    assert rc == 128 + sig
    assert _alive(ns) == []


def test_a_killed_executor_is_replaced_by_retries_and_the_costs_stay_the_same(ros_env, tmp_path):
    """SIGKILL one of two executors mid-run: after retry_timeout the coordinator hands the rollouts
    it held to the other executor, and the costs are an undisturbed run's.  A dead executor asks
    for no more work, so the later iterations all go to the live one."""
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=1,
        updates=40,
        lambda_init=100.0,
        with_optimum=False,
    )
    ns = f"kill_{uuid.uuid4().hex[:8]}"
    res = tmp_path / "r.json"
    run = subprocess.Popen(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            "40",
            "--executors",
            "2",
            "--no-record",
            "--namespace",
            ns,
            "--result",
            str(res),
            "--progress-every",
            "10",
            "--executor-param",
            "latency:=0.0005",
            "--coordinator-param",
            "retry_timeout:=0.2",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    for line in run.stdout:
        lines.append(line)
        if "update 10/" in line:
            victim = [x for x in _alive(ns) if "__node:=executor_1" in x]
            assert victim, _alive(ns)
            os.kill(int(victim[0].split()[0]), signal.SIGKILL)
            break
    out, _ = run.communicate(timeout=120)
    lines.append(out)
    assert run.returncode == 0, "".join(lines)
    text = "".join(lines)
    assert "'executor_1' exited with code -9" in text and "handing them out again" in text
    shares = dict(re.findall(r"(executor_\d)-\w+ (\d+) \(", text.split("rollouts handed out:")[1].splitlines()[0]))
    print(f"rollouts per executor: {shares}")
    assert int(shares["executor_0"]) > 2 * int(shares["executor_1"]), shares  # killed after 10 of 41 iterations
    assert json.loads(res.read_text())["runs"][0]["costs"] == ref.costs


def test_a_killed_node_leaves_the_graph_within_the_project_lease(ros_env):
    """Nodes run with pi2_msgs_py's Fast DDS profile (a 6 s lease instead of 20 s), so that a node
    killed with SIGKILL stops holding up reliable writers soon: its subscription to rollouts is
    gone from the graph well before Fast DDS's default lease would end."""
    import rclpy
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    probe = Node("lease_probe", context=ctx)
    ex = subprocess.Popen(
        [str(find_executable("dmp_executor", "executor"))],
        env=ros_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        end = time.monotonic() + 30
        while probe.count_subscribers("rollouts") < 1:
            assert time.monotonic() < end, "the executor never appeared in the graph"
            time.sleep(0.05)
        os.killpg(ex.pid, signal.SIGKILL)
        killed = time.monotonic()
        while probe.count_subscribers("rollouts") > 0 and time.monotonic() - killed < 30:
            time.sleep(0.05)
        gone = time.monotonic() - killed
    finally:
        if ex.poll() is None:
            os.killpg(ex.pid, signal.SIGKILL)
        ex.wait(timeout=10)
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
    print(f"the killed executor left the graph after {gone:.1f} s")
    # lease 6 s (measured: gone after ~6-7 s); 15 s leaves 2.5x under load and still fails with
    # Fast DDS's default lease (20 s, measured ~20 s)
    assert gone < 15.0, gone


def test_a_flood_of_bad_messages_on_every_topic_changes_nothing(ros_env, tmp_path):
    """Garbage, truncated, wrong-size, NaN/inf, unknown-run, stale and duplicate messages on every
    topic of a run, from another process: dropped and counted, never a crash, never in an update."""
    # 30 updates of K = 100 at 2 ms per rollout: at least 6 s however fast the machine, so more than
    # one drop-log period (5 s) per node
    updates, latency = 30, 0.002
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=2,
        updates=updates,
        lambda_init=100.0,
        with_optimum=False,
    )
    flood = subprocess.Popen(
        [sys.executable, str(ROOT / "test" / "tools" / "flooder.py")],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(1.0)
        res = tmp_path / "r.json"
        p = _run(
            [
                "--task",
                "discrete_2d",
                "--updates",
                str(updates),
                "--seed",
                "2",
                "--no-record",
                "--result",
                str(res),
                "--executor-param",
                f"latency:={latency}",
            ],
            ros_env,
            timeout=180,
        )
    finally:
        flood.send_signal(signal.SIGINT)
        out, err = flood.communicate(timeout=20)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr
    lines = out.strip().splitlines()
    assert lines and json.loads(lines[-1])["sent"] > 1000, (out, err[-3000:])
    result = json.loads(res.read_text())["runs"][0]
    assert result["costs"] == ref.costs
    log = p.stdout
    assert "Traceback" not in log
    # counted: the learner's counts (in its result) name the topics it reads and both kinds of bad
    # message the flooder sends it (garbage/truncated/wrong-size/NaN; unknown-run/stale/duplicate)
    dropped = result["dropped"]
    print(f"the learner dropped {dropped}")
    kinds = ("malformed", "unknown run")
    read = ("iteration_costs", "robot_time", "executed_trajectories")
    assert set(dropped) == {f"{topic}:{kind}" for topic in read for kind in kinds}, dropped
    # every kind at least 10 times; executed_trajectories' counts vary more from run to run (6 to 105
    # seen), so there only that both kinds are counted
    assert min(v for k, v in dropped.items() if not k.startswith("executed_trajectories")) >= 10, dropped
    _assert_rate_limited_drop_logs(log, dropped)
    # the flooder's other run is counted, and said once per node, not per message
    for node in ("executor", "coordinator", "learner"):
        said = re.findall(rf"^\[{node}\] .*another run \((\S+)\) shares this ROS domain", log, re.M)
        assert len(said) == len(set(said)), (node, said)
        assert said or node == "executor", node  # the executor hears the other run only in malformed messages


DROP_LOG_PERIOD = 5.0  # s: ros_io.DropCounter's throttle, one line per node at most this often


def _assert_rate_limited_drop_logs(log: str, learner_dropped: dict[str, int]) -> None:
    """Every node logs its drops, at most one line per DROP_LOG_PERIOD (by the log's own ROS
    timestamps), each saying how many were dropped so far: far more than were logged."""
    pattern = re.compile(
        r"^\[(\w+)\] \[WARN\] \[(\d+\.\d+)\] \[\w+\]: dropped a message on '(\w+)' "
        r"\(([^:)]+)[:)].*; (\d+) so far$"
    )
    seen: dict[str, list[tuple[float, str, int]]] = {}
    for line in log.splitlines():
        m = pattern.match(line)
        if m:
            seen.setdefault(m.group(1), []).append((float(m.group(2)), f"{m.group(3)}:{m.group(4)}", int(m.group(5))))
    assert set(seen) == {"executor", "coordinator", "learner"}, sorted(seen)
    for node, entries in seen.items():
        stamps = [s for s, _, _ in entries]
        gaps = np.diff(stamps)
        print(
            f"{node}: {len(entries)} drop line(s), gaps {np.round(gaps, 2).tolist()} s, "
            f"most so far {max(n for _, _, n in entries)}"
        )
        assert np.all(gaps >= DROP_LOG_PERIOD - 0.05), (node, gaps)
        so_far: dict[str, int] = {}
        for _, key, n in entries:  # per topic and reason, the count only grows
            assert n > so_far.get(key, 0), (node, key, n, so_far)
            so_far[key] = n
            if node == "learner":
                assert n <= learner_dropped[key]
    for node in ("executor", "coordinator"):  # they heard most of the flood: thousands, a few lines
        entries = seen[node]
        assert len(entries) >= 2, (node, entries)  # the run outlasts one period: the throttle was exercised
        assert max(n for _, _, n in entries) > 20 * len(entries), (node, entries)


@pytest.mark.parametrize(
    "variant,victim",
    [
        ("pibb-cma", "learner"),
        ("cma-es", "learner"),
        pytest.param("pi2-cma", "learner", marks=pytest.mark.slow),
        ("pi2-cma", "coordinator"),
    ],
)
def test_a_killed_learner_resumes_from_its_checkpoint_with_the_same_costs(variant, victim, ros_env, tmp_path):
    """kill -9 of the learner (or the coordinator) mid-run, then the run again with --resume: it
    continues after the last completed iteration and gives the costs of an undisturbed run.  The
    checkpoint (a pickle) is the user's only: mode 0600."""
    updates = 30  # killed after 10: a third of the run done, two thirds resumed
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        variant,
        seed=4,
        updates=updates,
        lambda_init=100.0,
        with_optimum=False,
    )
    ns = f"resume_{uuid.uuid4().hex[:8]}"
    ck = tmp_path / "learner.ckpt"
    common = [
        "--task",
        "discrete_2d",
        "--variant",
        variant,
        "--updates",
        str(updates),
        "--seed",
        "4",
        "--no-record",
        "--checkpoint",
        str(ck),
        "--progress-every",
        "5",
        "--namespace",
        ns,
    ]
    run = subprocess.Popen(
        RUN + common + ["--executor-param", "latency:=0.0005"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    for line in run.stdout:
        if "update 10/" in line:
            node = [x for x in _alive(ns) if f"__node:={victim}" in x]
            os.kill(int(node[0].split()[0]), signal.SIGKILL)
            break
    run.communicate(timeout=30)
    assert run.returncode == 1  # the launcher reports the dead node and stops the others
    assert _alive(ns) == []
    done = json.loads(ck.read_text())["completed_updates"]  # the checkpoint is one JSON file
    assert 10 <= done < updates
    assert ck.stat().st_mode & 0o777 == 0o600
    res = tmp_path / "r.json"
    p = _run(common + ["--resume", "--result", str(res)], ros_env)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    assert "resuming run" in p.stdout
    out = json.loads(res.read_text())["runs"][0]
    assert out["costs"] == ref.costs and out["exploration"] == ref.exploration

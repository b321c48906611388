"""The ROS 2 pipeline, run for real: separate processes over DDS (localhost only, a domain id per
test).  Behaviour checked: the same seed gives the in-process runner's costs bit for bit, no
message is lost, the learned trajectory is latched for late subscribers, bad parameters fail at
start with a message that names them, and the launcher stops every node."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher

from dmp_executor.task import load_task
from pi2_analysis import load_run
from pi2_bringup.launcher import find_executable
from pi2_learner.experiment import run_experiment
from pi2_msgs_py.work_msgs import decode_rollout_request
from pi2_recording.reader import iter_raw

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
SPY = [sys.executable, str(ROOT / "test" / "tools" / "ros_spy.py")]


def _alive(marker: str) -> list[str]:
    """Processes whose command line contains ``marker`` (a namespace unique to the test)."""
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line and str(os.getpid()) != line.split()[0]]


def _run(args, env, timeout=120):
    if "--record" not in args and "--no-record" not in args:  # the default is runs/…: tests write to tmp only
        args = [*args, "--no-record"]
    return run_launcher(RUN + args, env, timeout)


@pytest.mark.parametrize(
    "variant,task", [("pibb-cma", "discrete_2d"), ("pi2", "rhythmic_2d"), ("cma-es", "discrete_3d")]
)
def test_pipeline_costs_equal_the_in_process_runner(variant, task, ros_env, tmp_path):
    res = tmp_path / "result.json"
    p = _run(["--task", task, "--variant", variant, "--updates", "8", "--seed", "3", "--result", str(res)], ros_env)
    assert p.returncode == 0, p.stdout + p.stderr
    ros = json.loads(res.read_text())["runs"][0]
    ref = run_experiment(
        load_task(ROOT / "config" / f"{task}.yaml"), variant, seed=3, updates=8, lambda_init=100.0, with_optimum=False
    )
    assert len(ros["costs"]) == 9
    assert ros["costs"] == ref.costs  # bit for bit
    assert ros["exploration"] == ref.exploration
    assert ros["final_theta"] == ref.final_theta


def test_every_iteration_gets_exactly_k_costs(ros_env, tmp_path):
    seen = tmp_path / "spy.json"
    spy = subprocess.Popen(
        SPY + [str(seen), "120"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        # the learner waits for executor + coordinator + the spy before it starts
        p = _run(
            ["--task", "discrete_3d", "--updates", "50", "--publish-trajectories", "all", "--extra-subscribers", "1"],
            ros_env,
        )
        assert p.returncode == 0, p.stdout + p.stderr
        assert spy.wait(timeout=30) == 0, spy.stdout.read()
    finally:
        spy.kill()
    data = json.loads(seen.read_text())
    rows = {int(k): v for k, v in data["iteration_rows"].items()}
    assert sorted(rows) == list(range(51))  # 50 updates + the final evaluation
    assert all(rows[i] == [100] for i in range(50)), {i: r for i, r in rows.items() if r != [100]}
    assert rows[50] == [1]
    costs = {int(k): v for k, v in data["cost_rows"].items()}
    assert all(sorted(costs[i]) == list(range(100)) for i in range(50))  # each rollout once, none missing
    assert "done" in data["status"]


def test_learned_trajectory_is_latched_for_a_late_subscriber(ros_env, tmp_path):
    ns = f"late_{uuid.uuid4().hex[:8]}"
    run = subprocess.Popen(
        RUN
        + ["--task", "discrete_2d", "--updates", "100000", "--namespace", ns, "--progress-every", "20", "--no-record"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        for line in run.stdout:  # wait until the run is well under way
            if "update 40/" in line:
                break
        env = dict(ros_env, ROS_NAMESPACE=ns)
        late = subprocess.run(
            SPY + ["--late", "30", "--ros-args", "-r", f"__ns:=/{ns}"],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert late.returncode == 0, late.stdout + late.stderr
        got = json.loads(late.stdout.strip().splitlines()[-1])
    finally:
        run.send_signal(signal.SIGINT)
        run.wait(timeout=10)
    traj, cost = got["trajectory"], got["cost"]
    run_id, iteration, rollout = traj["frame_id"].split("/")
    assert int(iteration) >= 40 and int(rollout) == 0  # the latest one, not the first
    assert traj["joint_names"] == ["joint_x", "joint_y"] and traj["points"] == 100
    assert traj["last_time"] == pytest.approx(1.0)
    assert cost["label"].split("/")[0] == run_id and len(cost["data"]) == 1 and cost["data"][0] > 0


def test_ros2_run_layout_starts_the_learner_and_refuses_an_unknown_variant(ros_env):
    exe = find_executable("pi2_learner", "learner")
    assert exe.parent.name == "pi2_learner" and exe.parent.parent.name == "lib"
    bad = subprocess.run(
        [str(exe), "--ros-args", "-p", "variant:=foo"], env=ros_env, capture_output=True, text=True, timeout=60
    )
    assert bad.returncode != 0
    for name in ("variant", "foo", "pi2", "pi2-cma", "pibb", "pibb-cma", "cma-es"):
        assert name in bad.stderr, bad.stderr
    good = subprocess.Popen(
        [str(exe), "--ros-args", "-p", "variant:=pi2-cma"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    lines = []
    for line in good.stdout:
        lines.append(line)
        if "waiting for" in line:
            break
    assert any("pi2-cma" in line for line in lines), lines
    good.send_signal(signal.SIGINT)
    assert good.wait(timeout=5) == 128 + signal.SIGINT


@pytest.mark.parametrize(
    "param,needle",
    [("n_rollouts:=1", "n_rollouts"), ("lambda_init:=-1.0", "lambda_init"), ("theta_init:=[1.0,2.0]", "theta_init")],
)
def test_launcher_refuses_a_bad_learner_parameter_before_starting_anything(param, needle, ros_env):
    ns = f"fail_{uuid.uuid4().hex[:8]}"
    p = _run(
        ["--task", "discrete_2d", "--updates", "5", "--no-record", "--namespace", ns, "-p", param], ros_env, timeout=60
    )
    assert p.returncode == 2
    assert needle in p.stderr and "[learner]" not in p.stdout, p.stdout + p.stderr
    assert _alive(ns) == []


def test_a_bad_parameter_of_one_executor_is_refused_before_starting_anything(ros_env):
    ns = f"fail_{uuid.uuid4().hex[:8]}"
    p = _run(
        [
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--no-record",
            "--namespace",
            ns,
            "--executors",
            "2",
            "--executor-param",
            "1:batch:=-1",
        ],
        ros_env,
        timeout=60,
    )
    assert p.returncode == 2
    assert "parameter 'batch' must be an integer in [0, 1000000]; got -1" in p.stderr, p.stderr
    assert _alive(ns) == []


def test_a_run_starts_without_an_executor_that_never_comes_after_start_timeout(ros_env, tmp_path):
    """The learner waits for the executors it was told of, but not forever: after start_timeout
    it starts with the ones there (they pull their work), and the costs are the usual ones."""
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=1,
        updates=5,
        lambda_init=100.0,
        with_optimum=False,
    )
    res = tmp_path / "r.json"
    p = _run(
        [
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--no-record",
            "--remote-executors",
            "1",
            "-p",
            "start_timeout:=2.0",
            "--result",
            str(res),
        ],
        ros_env,
        timeout=60,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "starting with 2/3 subscriber(s) of 'rollouts' after 2 s (start_timeout)" in p.stdout, p.stdout
    assert json.loads(res.read_text())["runs"][0]["costs"] == ref.costs


def test_unknown_variant_is_refused_by_the_launcher_with_the_allowed_values(ros_env):
    p = _run(["--variant", "foo"], ros_env, timeout=60)
    assert p.returncode == 2
    assert "pibb-cma" in p.stderr and "cma-es" in p.stderr and "'foo'" in p.stderr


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


def test_costs_are_bit_identical_for_1_2_and_4_executors(ros_env, tmp_path):
    """The same seed gives the same costs however many executors share the work; with 4, every
    iteration's rollouts are handed out exactly once (no duplicate, no gap), to all of them.  No
    executor dies here, so retries are switched off (retry_timeout 60 s): a slow share under load
    must not turn into a second hand-out that would excuse a duplicate."""
    results = []
    for n in (1, 2, 4):
        res, bag = tmp_path / f"r{n}.json", tmp_path / f"r{n}.mcap"
        record = ["--record", str(bag)] if n == 4 else ["--no-record"]
        p = _run(
            [
                "--task",
                "discrete_3d",
                "--updates",
                "6",
                "--executors",
                str(n),
                *record,
                "--coordinator-param",
                "retry_timeout:=60.0",
                "--result",
                str(res),
            ],
            ros_env,
        )
        assert p.returncode == 0, p.stdout + p.stderr
        results.append(json.loads(res.read_text())["runs"][0]["costs"])
    assert results[0] == results[1] == results[2]
    handed: dict[int, list[int]] = {}
    who = set()
    for _topic, _type, _t, data in iter_raw(bag, topics=["/rollout_requests"]):
        req = decode_rollout_request(data)
        handed.setdefault(req.iteration, []).extend(req.rollouts)
        who.add(req.executor.rsplit("-", 1)[0])
    assert sorted(handed) == list(range(7))
    assert "handing them out again" not in p.stdout + p.stderr
    for it, rollouts in handed.items():
        assert sorted(rollouts) == list(range(100 if it < 6 else 1)), it
    assert who == {f"executor_{i}" for i in range(4)}


def test_work_goes_to_whoever_is_free_a_faster_executor_does_more(ros_env, tmp_path):
    """Two executors, one 10x slower per rollout: the coordinator's shares follow their measured
    speed, so the fast one computes most rollouts; the costs are the in-process runner's."""
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=1,
        updates=5,
        lambda_init=100.0,
        with_optimum=False,
    )
    res, bag = tmp_path / "r.json", tmp_path / "run.mcap"
    p = _run(
        [
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--executors",
            "2",
            "--record",
            str(bag),
            "--publish-trajectories",
            "none",
            "--result",
            str(res),
            "--executor-param",
            "0:latency:=0.002",
            "--executor-param",
            "1:latency:=0.02",
        ],
        ros_env,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert json.loads(res.read_text())["runs"][0]["costs"] == ref.costs
    shares = {e.rsplit("-", 1)[0]: n for e, n in load_run(bag).rollouts_per_executor().items()}
    assert sum(shares.values()) >= 5 * 100 + 1  # every rollout handed out (retries would add more)
    # equal speeds would give about 50:50; measured speeds 10:1 give about 90:10 after the first
    # iteration (measured 423:78 with 1 ms / 10 ms); 2:1 leaves room for load and still excludes 50:50
    print(f"rollouts per executor: {shares}")
    assert shares["executor_0"] > 2 * shares["executor_1"] > 0, shares
    table = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "analyse_runs.py"),
            str(bag),
            "--no-plots",
            "--out",
            str(tmp_path / "analysis"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert table.returncode == 0, table.stderr
    line = table.stdout.split("Rollouts handed to each executor:")[1]
    assert re.search(
        rf"run.mcap: executor_0-\w+ {shares['executor_0']} \(\d+%\), executor_1-\w+ "
        rf"{shares['executor_1']} \(\d+%\)",
        line,
    ), line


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


@pytest.mark.parametrize("separation", ["domain", "namespace"])
def test_two_runs_at_once_never_see_each_other(separation, ros_env, tmp_path):
    """Two runs on one machine, in two domains or two namespaces of one domain, finish with the
    costs each would have alone."""
    from conftest import next_domain_id

    jobs = [("discrete_2d", "pibb-cma", 7), ("rhythmic_2d", "pi2-cma", 8)]
    procs = []
    for i, (task, variant, seed) in enumerate(jobs):
        env = dict(ros_env)
        args = [
            "--task",
            task,
            "--variant",
            variant,
            "--seed",
            str(seed),
            "--updates",
            "40",
            "--no-record",
            "--result",
            str(tmp_path / f"r{i}.json"),
        ]
        if separation == "domain":
            env["ROS_DOMAIN_ID"] = str(next_domain_id())
        else:
            args += ["--namespace", f"iso{i}_{uuid.uuid4().hex[:6]}"]
        procs.append(subprocess.Popen(RUN + args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    for p in procs:
        out, _ = p.communicate(timeout=180)
        assert p.returncode == 0, out[-2000:]
    for i, (task, variant, seed) in enumerate(jobs):
        ref = run_experiment(
            load_task(ROOT / "config" / f"{task}.yaml"),
            variant,
            seed=seed,
            updates=40,
            lambda_init=100.0,
            with_optimum=False,
        )
        got = json.loads((tmp_path / f"r{i}.json").read_text())["runs"][0]
        assert got["costs"] == ref.costs and got["dropped"] == {}


def test_without_an_executor_the_learner_waits_says_so_and_does_not_spin(ros_env):
    learner = subprocess.Popen(
        [str(find_executable("pi2_learner", "learner"))],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    coord = subprocess.Popen(
        [str(find_executable("pi2_learner", "coordinator"))],
        env=ros_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        time.sleep(2.0)  # start-up
        cpu0 = _cpu_seconds(learner.pid)
        time.sleep(6.0)
        cpu = _cpu_seconds(learner.pid) - cpu0
        assert learner.poll() is None  # still there
    finally:
        for p in (learner, coord):
            p.send_signal(signal.SIGINT)
        out, _ = learner.communicate(timeout=10)
        coord.wait(timeout=10)
    assert "waiting: 1/2 subscriber(s) of 'rollouts'" in out, out
    print(f"the waiting learner used {cpu:.2f} s of CPU in 6 s")
    assert cpu < 1.0  # a busy loop would use about 6 s of CPU in these 6 s (measured idle: ~0.1 s)
    assert learner.returncode == 130


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

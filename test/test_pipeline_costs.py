"""The ROS 2 pipeline, run for real: separate processes over DDS (localhost only, a domain id per
test), its complete runs.  Behaviour checked: the same seed gives the in-process runner's costs bit
for bit (for 1, 2 and 4 executors too, and with another run beside it in another domain or
namespace), no message is lost (exactly K costs in every iteration, every rollout handed out once),
the work goes to whoever is free, and the learned trajectory is latched for late subscribers.

Start-up and its refusals: test_pipeline_startup.py; stops, kills, resumes and floods:
test_pipeline_faults.py."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import uuid

import pytest
from pipeline_helpers import ROOT, RUN, SPY
from pipeline_helpers import run as _run

from dmp_executor.task import load_task
from pi2_analysis import load_run
from pi2_learner.experiment import run_experiment
from pi2_msgs_py.work_msgs import decode_rollout_request
from pi2_recording.reader import iter_raw

pytestmark = pytest.mark.ros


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

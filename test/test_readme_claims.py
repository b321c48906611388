"""The documented reliability claims (docs/howto/run_beside_other_nodes.md, resume_after_a_crash.md)
that no other test covered, run for real over DDS (localhost, a domain id per test): an idle executor
repeats its ready message every second; an executor that joins a running run pulls its share; the
recorder finalizes its file on its own SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from dmp_executor.task import load_task
from pi2_bringup.launcher import find_executable
from pi2_learner.experiment import run_experiment
from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import encode_rollouts
from pi2_msgs_py.report_msgs import decode_progress
from pi2_msgs_py.work_msgs import decode_executor_ready, decode_rollout_request
from pi2_recording.reader import iter_raw, read_metadata

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
READY_REPEAT = 1.0  # s: executor_protocol.py's period, as docs/howto/resume_after_a_crash.md states it ("every second")


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait()


def test_an_idle_executor_repeats_its_ready_message_every_second(ros_env):
    """This test plays learner and coordinator: it latches one iteration's rollouts and never hands
    out work.  The executor must say it is free at once and then again every second (so a lost
    message or a restarted coordinator costs a second), never more often, and compute nothing
    it was not asked for."""
    import rclpy
    from rclpy.node import Node

    from pi2_msgs_py.ros_io import publisher, subscription

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = Node("fake_learner_and_coordinator", context=ctx)
    ready, costs = [], []
    subscription(node, t.EXECUTOR_READY, lambda b: ready.append((time.monotonic(), decode_executor_ready(b))))
    subscription(node, t.ROLLOUT_COSTS, lambda b: costs.append(b))
    rollouts = publisher(node, t.ROLLOUTS)
    publisher(node, t.ROLLOUT_REQUESTS)  # the executor waits for a coordinator's publisher
    rollouts.publish(encode_rollouts(run="idle", iteration=3, samples=np.zeros((5, 30))))  # discrete_3d: P = 30
    ex = subprocess.Popen(
        [str(find_executable("dmp_executor", "executor")), "--ros-args", "-p", "executor_id:=idler"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    from rclpy.executors import SingleThreadedExecutor

    spin = SingleThreadedExecutor(context=ctx)
    spin.add_node(node)
    try:
        end = time.monotonic() + 30.0  # start-up included
        while len(ready) < 5 and time.monotonic() < end and ex.poll() is None:
            spin.spin_once(timeout_sec=0.05)
    finally:
        rc = _stop(ex)
        out = ex.stdout.read()
        spin.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert rc == 130, out
    assert len(ready) >= 5, f"{len(ready)} ready message(s) in 30 s: {out}"
    assert {(m.run, m.iteration, m.executor) for _, m in ready} == {("idle", 3, "idler")}
    gaps = np.diff([s for s, _ in ready])
    print(f"gaps between ready messages: {np.round(gaps, 3).tolist()} s")
    # never more often than the period (the executor's own clock; our receive times add jitter)
    assert gaps.min() > 0.9 * READY_REPEAT, gaps
    assert np.median(gaps) < 3 * READY_REPEAT, gaps  # and it does repeat (measured ~1.05 s)
    assert costs == []  # no work was handed out, so none was done


@pytest.mark.slow  # ~16 s: the run must last long enough for a late start
def test_an_executor_joins_a_running_run_and_pulls_its_share(ros_env, tmp_path):
    """The launcher starts one slow executor; once the run is under way a second one is started by
    hand (same task file, the run id): it gets work from the next iterations on, every rollout is
    still handed out exactly once, and the costs are an undisturbed run's."""
    updates, seed, run_id = 40, 6, f"join{uuid.uuid4().hex[:6]}"
    ref = run_experiment(
        load_task(ROOT / "config" / "discrete_2d.yaml"),
        "pibb-cma",
        seed=seed,
        updates=updates,
        lambda_init=100.0,
        with_optimum=False,
    )
    res, bag = tmp_path / "r.json", tmp_path / "run.mcap"
    # 3 ms per rollout: 0.3 s per iteration alone, so the run lasts long enough for a late start;
    # no retries (retry_timeout 60 s), so "exactly once" is checked on every run
    run = subprocess.Popen(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            str(updates),
            "--seed",
            str(seed),
            "--run-id",
            run_id,
            "--record",
            str(bag),
            "--result",
            str(res),
            "--progress-every",
            "5",
            "--executor-param",
            "latency:=0.003",
            "--coordinator-param",
            "retry_timeout:=60.0",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    late = None
    lines = []
    try:
        for line in run.stdout:
            lines.append(line)
            if "update 5/" in line:
                late = subprocess.Popen(
                    [
                        str(find_executable("dmp_executor", "executor")),
                        "--ros-args",
                        "--params-file",
                        str(ROOT / "config" / "discrete_2d.yaml"),
                        "-p",
                        f"run_id:={run_id}",
                        "-p",
                        "executor_id:=latecomer",
                        "-p",
                        "latency:=0.003",
                        "-p",
                        "publish_trajectories:=none",
                    ],
                    env=ros_env,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                    text=True,
                    start_new_session=True,
                )
                break
        out, _ = run.communicate(timeout=120)
        lines.append(out)
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            run.wait(timeout=15)
        late_rc = _stop(late) if late is not None else None
    text = "".join(lines)
    assert late is not None, text
    assert run.returncode == 0, text[-3000:]
    assert late_rc == 130  # executors keep serving after a run, until Ctrl-C
    assert json.loads(res.read_text())["runs"][0]["costs"] == ref.costs
    handed: dict[int, list[int]] = {}
    by: dict[str, set[int]] = {}
    for _topic, _type, _t, data in iter_raw(bag, topics=["/rollout_requests"]):
        req = decode_rollout_request(data)
        handed.setdefault(req.iteration, []).extend(req.rollouts)
        by.setdefault(req.executor.rsplit("-", 1)[0], set()).add(req.iteration)  # executor-<suffix>
    assert sorted(handed) == list(range(updates + 1))
    for it, rollouts in handed.items():
        assert sorted(rollouts) == list(range(100 if it < updates else 1)), it
    assert set(by) == {"executor", "latecomer"}, by
    first = min(by["latecomer"])
    print(f"the latecomer got work in {len(by['latecomer'])} iterations, the first {first}")
    assert first >= 5, by  # it joined a running run ...
    assert len(by["latecomer"]) >= 5, by  # ... and kept pulling work once there
    assert min(by["executor"]) == 0


def test_the_recorder_finalizes_its_file_on_its_own_sigterm(ros_env, tmp_path):
    """SIGTERM to the recorder alone (not the launcher), mid-run: it writes what it has, the final
    metadata (end: interrupted) and the summary, and exits 143; the launcher then reports the node
    and stops the others."""
    from mcap.reader import make_reader

    ns = f"recterm_{uuid.uuid4().hex[:8]}"
    path = tmp_path / "terminated.mcap"
    run = subprocess.Popen(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            "100000",
            "--record",
            str(path),
            "--namespace",
            ns,
            "--progress-every",
            "10",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    try:
        for line in run.stdout:
            lines.append(line)
            if "update 50/" in line:
                break
        pid = [
            p
            for p in subprocess.run(["pgrep", "-f", f"path:={path}"], capture_output=True, text=True).stdout.split()
            if int(p) != os.getpid()
        ]
        assert len(pid) == 1, pid
        os.kill(int(pid[0]), signal.SIGTERM)
        out, _ = run.communicate(timeout=30)
        lines.append(out)
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            run.wait(timeout=15)
    text = "".join(lines)
    assert "node 'recorder' exited with code 143" in text, text[-3000:]
    assert run.returncode == 1  # a node failed: the recorder is essential
    assert "[recorder]" in text and "recorded " in text  # its own closing line
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()  # a seeking reader: needs the summary and footer
    assert summary is not None and summary.statistics.message_count > 200
    run_md = read_metadata(path)["pi2_run"]
    assert run_md["end"] == "interrupted" and "ended_at" in run_md
    progress = [decode_progress(d) for _, _, _, d in iter_raw(path, topics=[f"/{ns}/progress"])]
    assert len(progress) >= 50 and [p.iteration for p in progress] == list(range(len(progress)))

"""Recordings of real runs: the MCAP file a run leaves, read by other libraries, after every kind of
stop (normal end, SIGINT/SIGTERM to the launcher, SIGKILL of the recorder)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from dmp_executor.task import Task
from pi2_msgs_py.report_msgs import decode_progress
from pi2_msgs_py.trajectories import decode_trajectory
from pi2_recording import iter_raw, message_definition, read_metadata

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
RECOVER = [sys.executable, str(ROOT / "scripts" / "recover_mcap.py")]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One completed 20-update run on rhythmic_3d, recorded with every rollout's trajectory."""
    env = dict(os.environ)
    from conftest import next_domain_id

    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    d = tmp_path_factory.mktemp("rec")
    p = subprocess.run(
        RUN
        + [
            "--task",
            "rhythmic_3d",
            "--updates",
            "20",
            "--seed",
            "5",
            "--record",
            str(d / "run.mcap"),
            "--record-trajectories",
            "--result",
            str(d / "result.json"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    # the recorder holds the start until every topic it records has a publisher, but not for the
    # topics only robot executors publish (it once waited 10 s for executed_trajectories in every run)
    assert "no publisher of" not in p.stdout, p.stdout
    return d / "run.mcap", json.loads((d / "result.json").read_text())["runs"][0]


def test_the_file_is_a_ros2_bag_with_the_installed_schemas_and_qos(recorded):
    from mcap.reader import make_reader

    path, _ = recorded
    with open(path, "rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == "ros2"
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {
        "std_msgs/msg/Float64MultiArray",
        "trajectory_msgs/msg/JointTrajectory",
        "std_msgs/msg/String",
    }
    for name, s in schemas.items():
        assert s.encoding == "ros2msg" and s.data.decode() == message_definition(name)
    assert "MSG: trajectory_msgs/JointTrajectoryPoint" in schemas["trajectory_msgs/msg/JointTrajectory"].data.decode()
    channels = {ch.topic: ch for ch in summary.channels.values()}
    # pibb-cma: the K totals of each closed iteration instead of its K x N costs (pi2_recording.format)
    assert {
        "/rollouts",
        "/iteration_total_costs",
        "/learned_trajectory",
        "/learned_cost",
        "/progress",
        "/run_status",
        "/rollout_trajectories",
    } <= set(channels)
    for topic, ch in channels.items():
        assert ch.message_encoding == "cdr"
        qos = yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]
        assert qos["reliability"] == "reliable"
        latched = topic in ("/rollouts", "/learned_trajectory", "/learned_cost", "/run_status")
        assert qos["durability"] == ("transient_local" if latched else "volatile"), topic
    assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)


def test_metadata_holds_the_run_parameters_task_seed_versions_and_end(recorded):
    path, result = recorded
    md = read_metadata(path)
    run = md["pi2_run"]
    config = json.loads(run["config"])
    assert run["end"] == "completed" and run["run_id"] == result["run_id"]
    assert run["started_at"] < run["ended_at"]
    assert config["seed"] == 5 and config["variant"] == "pibb-cma" and config["updates"] == 20
    task = Task.from_params(config["task"])
    assert task.name == "rhythmic_3d" and task.kind == "rhythmic"
    assert "numpy" in json.loads(run["versions"]) and "pi2_learner" in json.loads(run["versions"])
    for node in ("/learner", "/coordinator", "/executor"):
        assert f"parameters:{node}" in md, sorted(md)
    learner = {k: json.loads(v) for k, v in md["parameters:/learner"].items()}
    assert learner["variant"] == "pibb-cma" and learner["seed"] == 5 and learner["task.kind"] == "rhythmic"
    assert learner["theta_init"] is None  # declared, not set


def test_decoded_values_equal_what_was_published(recorded):
    """mcap-ros2-support's decoder and rosbags' AnyReader read the same values the learner saw."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    path, result = recorded
    with open(path, "rb") as f:
        progress = [
            m
            for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/progress"]
            )
        ]
    costs = [m.data[0] for m in progress]
    assert costs == result["costs"]  # iteration 0 … U, bit for bit
    assert [m.data[1] for m in progress] == result["exploration"]
    with AnyReader([path]) as reader:
        conns = [x for x in reader.connections if x.topic == "/iteration_total_costs"]
        closed = [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(connections=conns)]
        conns = [x for x in reader.connections if x.topic == "/rollout_trajectories"]
        trajs = [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages(connections=conns)]
    assert len(closed) == 21
    for u, msg in enumerate(closed):  # the noiseless rollout's total is the recorded cost
        k, n = msg.layout.dim[0].size, msg.layout.dim[1].size
        assert msg.layout.dim[0].label.split("/")[1] == str(u)
        assert np.asarray(msg.data).reshape(k, n)[0].sum() == pytest.approx(result["costs"][u], rel=1e-15)
    assert len(trajs) == 20 * 100 + 1  # every rollout of every iteration, and the final mean
    final = trajs[-1]
    assert final.header.frame_id.endswith("/20/0") and list(final.joint_names) == ["joint_x", "joint_y", "joint_z"]


def test_every_learned_trajectory_replays_from_the_file(recorded):
    path, result = recorded
    task = Task.from_params(json.loads(read_metadata(path)["pi2_run"]["config"])["task"])
    learned = [decode_trajectory(d) for _, _, _, d in iter_raw(path, topics=["/learned_trajectory"])]
    assert [t.iteration for t in learned] == list(range(21))
    final, _ = task.evaluate(np.asarray(result["final_theta"])[None])
    np.testing.assert_array_equal(learned[-1].positions, final.positions[0])
    np.testing.assert_array_equal(learned[-1].accelerations, final.accelerations[0])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stopped_run_leaves_a_finalized_file_that_says_interrupted(sig, ros_env, tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "stopped.mcap"
    run = subprocess.Popen(
        RUN + ["--task", "discrete_2d", "--updates", "100000", "--record", str(path)],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    for line in run.stdout:
        if "update 100/" in line:
            break
    run.send_signal(sig)
    assert run.wait(timeout=10) == 128 + sig
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()  # a seeking reader: needs the summary and footer
    assert summary is not None and summary.statistics.message_count > 400
    run_md = read_metadata(path)["pi2_run"]
    assert run_md["end"] == "interrupted" and "ended_at" in run_md
    progress = [decode_progress(d) for _, _, _, d in iter_raw(path, topics=["/progress"])]
    assert [p.iteration for p in progress] == list(range(len(progress))) and len(progress) >= 100


def test_sigkill_of_the_recorder_leaves_recoverable_chunks(ros_env, tmp_path):
    path = tmp_path / "killed.mcap"
    run = subprocess.Popen(
        RUN + ["--task", "discrete_3d", "--updates", "100000", "--record", str(path)],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        for line in run.stdout:
            if "update 150/" in line:  # ~15 MB written: about 15 chunks of 1 MiB
                break
        pid = subprocess.run(["pgrep", "-f", f"path:={path}"], capture_output=True, text=True).stdout.split()
        assert pid, "recorder not found"
        for p in pid:
            os.kill(int(p), signal.SIGKILL)
        time.sleep(0.5)
    finally:
        run.send_signal(signal.SIGINT)
        run.wait(timeout=10)
    out = tmp_path / "recovered.mcap"
    rec = subprocess.run(RECOVER + [str(path), "-o", str(out)], capture_output=True, text=True, timeout=60)
    assert rec.returncode == 0, rec.stdout + rec.stderr
    assert "truncated" in rec.stdout.lower() or "recovered" in rec.stdout.lower()
    progress = [decode_progress(d) for _, _, _, d in iter_raw(out, topics=["/progress"])]
    # every finished chunk is back: with 1 MiB chunks of ~100 KB iterations, all but the last few
    assert len(progress) >= 100 and [p.iteration for p in progress] == list(range(len(progress)))


def test_recordings_are_written_with_the_users_permissions_only(recorded):
    path, _ = recorded
    assert path.stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize("stage", ["launch", "recording"])
def test_a_stop_during_start_up_ends_every_process_and_leaves_a_readable_file(stage, ros_env, tmp_path):
    """SIGINT during start-up, before the run starts.  "launch": 0.3 s after the launcher announced
    the run and began starting its nodes, while they are still importing (no file to speak of yet:
    this case is about the processes).  "recording": as soon as the recorder says it records (the
    learner is still waiting for its subscribers or just starting): the file must be there,
    finalized, and say it was interrupted.  (A signal in the launcher's own first few hundred ms,
    before it announces the run, can still end it with an import traceback: not covered here.)"""
    import uuid

    from mcap.reader import make_reader

    ns = f"early_{uuid.uuid4().hex[:8]}"
    path = tmp_path / "early.mcap"
    run = subprocess.Popen(
        RUN + ["--task", "discrete_2d", "--updates", "1000", "--record", str(path), "--namespace", ns],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    for line in run.stdout:
        if stage == "launch" and line.startswith("run: "):
            time.sleep(0.3)
            break
        if stage == "recording" and line.startswith("[recorder]") and " topics to " in line:
            break
    t0 = time.monotonic()
    run.send_signal(signal.SIGINT)
    rc = run.wait(timeout=10)
    took = time.monotonic() - t0
    print(f"stopped {took:.2f} s after the signal")
    # the launcher SIGKILLs what is left after its 4 s stop_timeout, so 5 s holds under load too
    assert took < 5.0 and rc == 128 + signal.SIGINT
    assert subprocess.run(["pgrep", "-f", ns], capture_output=True, text=True).stdout.split() == []
    if stage == "recording":
        with open(path, "rb") as f:
            assert make_reader(f).get_summary() is not None  # a seeking reader: summary and footer
        run_md = read_metadata(path)["pi2_run"]
        assert run_md["end"] == "interrupted" and "ended_at" in run_md

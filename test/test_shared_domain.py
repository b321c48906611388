"""Runs that share one ROS domain (and namespace): each recording keeps only its own run's messages
(the others counted, once per run in the log), and the nodes say once, not per message, that
another run shares the domain.  The pure pieces: run_status.run_of and recorder's RunFilter."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import encode_costs, encode_iteration_costs, encode_rollouts
from pi2_msgs_py.report_msgs import encode_learned_cost, encode_progress, encode_reused_rollouts, encode_robot_time
from pi2_msgs_py.run_status import encode_status, run_of
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_msgs_py.work_msgs import encode_executor_ready, encode_rollout_request
from pi2_recording.reader import iter_raw, read_metadata
from pi2_recording.run_filter import RunFilter

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]


def _every_message(run: str) -> dict[str, bytes]:
    traj = dict(
        stamp_ns=1,
        joint_names=["a"],
        times=np.array([0.5, 1.0]),
        positions=np.zeros((2, 1)),
        velocities=np.zeros((2, 1)),
        accelerations=np.zeros((2, 1)),
    )
    return {
        "rollouts": encode_rollouts(run=run, iteration=3, samples=np.zeros((4, 2))),
        "rollout_costs": encode_costs(run=run, iteration=3, first=1, costs=np.ones((2, 5))),
        "iteration_costs": encode_iteration_costs(run=run, iteration=3, costs=np.ones((4, 5))),
        "rollout_requests": encode_rollout_request(run=run, iteration=3, executor="e", rollouts=[1, 2]),
        "executor_ready": encode_executor_ready(run=run, iteration=3, executor="e"),
        "learned_cost": encode_learned_cost(run=run, iteration=3, cost=1.0),
        "progress": encode_progress(run=run, iteration=3, cost=1.0, exploration=1.0, best_cost=1.0),
        "reused_rollouts": encode_reused_rollouts(run=run, iteration=3, origins=[[1, 4]], costs=[2.0]),
        "run_status": encode_status({"run": run, "state": "running"}),
        "learned_trajectory": encode_trajectory(run=run, iteration=3, rollout=0, **traj),
        "executed_trajectories": encode_trajectory(run=run, iteration=3, rollout=2, **traj),
        "robot_time": encode_robot_time(
            run=run, iteration=3, rollout=2, executor="arm0", reset=0.5, movement=1.01, measured=True
        ),
    }


def test_run_of_reads_the_run_of_every_message_of_the_contract():
    msgs = _every_message("other-run_7")
    covered = {tp.name for tp in t.ALL_TOPICS} - {"rollout_trajectories", "noiseless_trajectory"}  # trajectories too
    assert covered <= set(msgs)
    for name, data in msgs.items():
        assert run_of(t.TOPICS_BY_NAME[name].type_name, data) == "other-run_7", name
    assert run_of(t.ROLLOUTS.type_name, b"\x00\x01\x00\x00garbage") is None
    assert run_of(t.RUN_STATUS.type_name, encode_status({"run": "x", "state": "done"})[:-3]) is None


def test_the_run_filter_keeps_one_run_and_names_each_other_run_once():
    f = RunFilter("mine")
    assert f.offer("mine", 1) == [1] and f.offer(None, 2) == [2]  # malformed: recorded as it came
    assert f.offer("theirs", 3) == [] and f.new_other == "theirs"
    f.new_other = None
    assert f.offer("theirs", 4) == [] and f.new_other is None  # said once
    assert f.offer("third", 5) == [] and f.new_other == "third"
    assert dict(f.others) == {"theirs": 2, "third": 1}


def test_the_run_filter_without_a_run_id_waits_for_a_message_that_starts_a_run():
    f = RunFilter()
    assert f.offer("old", "latched leftover") == []  # a learned trajectory of a finished run
    assert f.offer("new", "status", adopt=False) == []
    assert f.offer("new", "rollouts", adopt=True) == ["status", "rollouts"]
    assert f.run_id == "new" and dict(f.others) == {"old": 1}
    assert f.offer("old", "more") == [] and f.offer("new", "x") == ["x"]
    never = RunFilter()
    never.offer("a", 1)
    assert never.flush() == [1]  # no run ever started: what came is kept


@pytest.mark.ros
def test_two_runs_on_one_domain_record_only_their_own_messages_and_say_so_once(ros_env, tmp_path):
    procs = []
    for i, (variant, seed) in enumerate([("pibb-cma", 7), ("pi2", 8)]):
        args = ["--task", "discrete_2d", "--variant", variant, "--seed", str(seed), "--updates", "15"]
        args += ["--run-id", f"run{i}", "--record", str(tmp_path / f"r{i}.mcap"), "--record-intermediate"]
        procs.append(
            subprocess.Popen(RUN + args, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        )
    outs = [p.communicate(timeout=240)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], "\n".join(o[-2000:] for o in outs)
    saw_other = False
    for i, out in enumerate(outs):
        path = tmp_path / f"r{i}.mcap"
        runs = {}
        for _topic, type_name, _, data in iter_raw(path):
            run = run_of(type_name, data)
            runs[run] = runs.get(run, 0) + 1
        assert set(runs) == {f"run{i}"}, runs  # nothing of the other run
        other = json.loads(read_metadata(path)["pi2_run"]["other_runs"])
        assert set(other) <= {f"run{1 - i}"}
        saw_other |= bool(other)
        assert "dropped a message" not in out or "(unknown run" not in out, out[-3000:]
        for node in ("learner", "coordinator", "executor", "recorder"):  # once per node, not per message
            said = re.findall(rf"\[{node}\] .*another run \(run{1 - i}\) shares this ROS domain", out)
            assert len(said) <= 1, (node, said)
    assert saw_other  # they did overlap on the domain

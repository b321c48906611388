"""The recording format (pi2_recording.format) and the one QoS serializer (pi2_recording.qos_yaml), no DDS."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import core_helpers as H
import numpy as np
import pytest
import yaml

import pi2_analysis as an
from pi2_learner.experiment import learner_for_task
from pi2_learner.variants import VARIANTS
from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import decode_iteration_costs, encode_iteration_costs
from pi2_msgs_py.run_status import PER_STEP_COSTS
from pi2_recording import format as fmt
from pi2_recording import iter_raw, read_metadata
from pi2_recording.qos_yaml import normalize_qos, qos_profiles_yaml


def test_recorded_topics_follow_the_options():
    default = {tp.name for tp in fmt.recorded_topics()}
    assert default == {tp.name for tp in t.ALL_TOPICS} - {
        "rollout_costs",
        "noiseless_trajectory",
        "executor_ready",
        "rollout_trajectories",
    }
    assert {tp.name for tp in fmt.recorded_topics(trajectories=True, intermediate=True)} == {
        tp.name for tp in t.ALL_TOPICS
    }
    assert fmt.end_of("done") == "completed" and fmt.end_of("failed") == "failed"
    assert fmt.end_of("running") == fmt.end_of(None) == "interrupted"
    assert set(fmt.ENDS) == {"completed", "interrupted", "failed"}


def test_offered_qos_is_the_contracts_in_rosbag2s_words():
    for tp in t.ALL_TOPICS:
        (entry,) = yaml.safe_load(qos_profiles_yaml([fmt.offered_qos(tp)]))
        assert entry["reliability"] == "reliable" and entry["liveliness"] == "automatic"
        assert entry["durability"] == ("transient_local" if tp.latched else "volatile")
        assert (entry["history"], entry["depth"]) == (("keep_last", 1) if tp.latched else ("keep_all", 0))


@pytest.mark.parametrize("value, name", [(0, "system_default"), (1, "automatic"), (3, "manual_by_topic")])
def test_liveliness_names_are_rmws(value, name):
    assert normalize_qos({"liveliness": value})["liveliness"] == name


def test_liveliness_manual_by_node_is_refused():
    """rmw (qos_string_conversions.c) has no string for the deprecated MANUAL_BY_NODE (2): rosbag2 could not
    read such an entry back, so it is an error rather than a name of our own."""
    with pytest.raises(ValueError, match="liveliness"):
        normalize_qos({"liveliness": 2})
    with pytest.raises(ValueError, match="liveliness"):
        normalize_qos({"liveliness": "manual_by_node"})


def test_total_costs_are_the_learners_own_sums():
    rng = np.random.default_rng(3)
    costs = rng.random((100, 100)) * 10.0 ** rng.integers(-3, 8, size=(100, 100))
    data = encode_iteration_costs(run="r", iteration=7, costs=costs)
    totals = decode_iteration_costs(fmt.encode_total_costs(data), n_steps=1)
    assert (totals.run, totals.iteration, totals.costs.shape) == ("r", 7, (100, 1))
    received = decode_iteration_costs(data).costs  # what the learner node gets
    assert np.array_equal(totals.costs[:, 0], received.sum(axis=1))  # bit for bit
    assert np.array_equal(totals.costs.sum(axis=1), received.sum(axis=1))  # a replay sums one column: the same
    with pytest.raises(MessageError):
        fmt.encode_total_costs(b"\x00\x01\x00\x00garbage")


def test_a_run_status_without_the_fact_keeps_the_per_step_costs():
    assert fmt.uses_step_costs({"run": "r", "state": "running"})
    assert fmt.uses_step_costs({"run": "r", "state": "running", PER_STEP_COSTS: True})
    assert not fmt.uses_step_costs({"run": "r", "state": "running", PER_STEP_COSTS: False})


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_the_black_box_variants_need_only_the_totals(variant):
    """Against the learners themselves: an update replayed from the K totals (each in the first column
    of an otherwise zero K x N matrix, whose row sums are the totals exactly) leaves the learner in the
    same state, bit for bit, exactly for the variants whose recordings hold only the totals."""
    task = H.cached_task("discrete_2d")
    learner = learner_for_task(task, variant, n_rollouts=12, lambda_init=100.0, seed=4)
    samples = learner.ask()
    _, costs = task.evaluate(samples)
    twin = copy.deepcopy(learner)
    replay = np.zeros_like(costs)
    replay[:, 0] = costs.sum(axis=1)
    assert np.array_equal(replay.sum(axis=1), costs.sum(axis=1))
    learner.tell(samples, costs)
    twin.tell(samples, replay)
    same = np.array_equal(learner.mean, twin.mean) and np.array_equal(learner.covariance, twin.covariance)
    assert same == (not VARIANTS[variant].per_step_costs), variant
    status = {"run": "r", "state": "running", PER_STEP_COSTS: VARIANTS[variant].per_step_costs}
    assert fmt.uses_step_costs(status) == VARIANTS[variant].per_step_costs  # what the learner says, the recorder reads
    if same:
        assert np.array_equal(learner.ask(), twin.ask())


# -- through ROS 2: what the recorder writes for each kind of variant ---------------------------------------

RUN = [sys.executable, str(Path(__file__).resolve().parent.parent / "scripts" / "run_pipeline.py")]


@pytest.mark.ros
@pytest.mark.parametrize(
    "variant, options, per_step, totals",
    [
        ("pi2-cma", [], True, False),  # its update uses the per-step costs: the K x N matrix
        ("cma-es", [], False, True),  # totals only
        ("pibb", ["--record-intermediate"], True, False),  # the matrix on request (the totals would repeat it)
    ],
)
def test_the_recorder_keeps_what_the_variant_needs(variant, options, per_step, totals, ros_env, tmp_path):
    path, result = tmp_path / "run.mcap", tmp_path / "result.json"
    p = subprocess.run(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--variant",
            variant,
            "--updates",
            "4",
            "-p",
            "n_rollouts:=6",
            "--record",
            str(path),
            "--result",
            str(result),
            *options,
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    res = json.loads(result.read_text())["runs"][0]
    full = [decode_iteration_costs(d) for _, _, _, d in iter_raw(path, topics=["iteration_costs"])]
    sums = [decode_iteration_costs(d, n_steps=1) for _, _, _, d in iter_raw(path, topics=["iteration_total_costs"])]
    assert bool(full) == per_step and bool(sums) == totals
    for closed in (full, sums):
        if closed:
            assert [x.iteration for x in closed] == list(range(5))
            assert [x.costs.shape[0] for x in closed] == [6] * 4 + [1]
    for x in full:
        assert x.costs.shape[1] == 100 and x.costs[0].sum() == res["costs"][x.iteration]
    for x in sums:  # the learner's own totals, bit for bit
        assert x.costs[0, 0] == res["costs"][x.iteration]
        if x.iteration < 4:
            assert x.costs[:, 0].min() == res["best_rollout_cost"][x.iteration]
    recorded = json.loads(read_metadata(path)["pi2_run"]["recorded_topics"])
    assert ("/iteration_total_costs" in recorded) == totals
    run = an.load_run(path)
    assert run.complete and run.costs.tolist() == res["costs"]

"""pi2_msgs_py's codecs (ids, layouts, each topic's messages): round trips for every topic, validation
errors, the id grammar."""

import json
import re

import numpy as np
import pytest

from pi2_msgs_py import cdr, cdr_robot, topics
from pi2_msgs_py.ids import MessageError, format_id, parse_id
from pi2_msgs_py.iteration_msgs import (
    decode_costs,
    decode_iteration_costs,
    decode_rollouts,
    encode_costs,
    encode_iteration_costs,
    encode_rollouts,
)
from pi2_msgs_py.report_msgs import (
    LearnedCost,
    Progress,
    decode_learned_cost,
    decode_progress,
    encode_learned_cost,
    encode_progress,
)
from pi2_msgs_py.robot_msgs import JointStateReader, decode_clock, decode_joint_state, encode_clock, encode_joint_state
from pi2_msgs_py.run_status import STATES, decode_status, encode_status
from pi2_msgs_py.trajectories import decode_trajectory, encode_trajectory
from pi2_msgs_py.work_msgs import (
    ExecutorReady,
    RolloutRequest,
    decode_executor_ready,
    decode_rollout_request,
    encode_executor_ready,
    encode_rollout_request,
)

RUN = "run-7_A"


def _ma(dims, data, data_offset=0):
    return cdr.encode_float64_multiarray(dims, np.asarray(data, dtype=float), data_offset)


def _raises(match, fn, *args, **kwargs):
    with pytest.raises(MessageError, match=match):
        fn(*args, **kwargs)


# ------------------------------------------------------------------------------------------ ids


@pytest.mark.parametrize(
    "run,it,ro", [("a", 0, 0), ("A-z_09", 12, 3), ("x" * 64, 2**31 - 1, 5), (RUN, np.int64(4), np.uint8(2))]
)
def test_id_roundtrip(run, it, ro):
    text = format_id(run, it, ro)
    assert text == f"{run}/{int(it)}/{int(ro)}"
    assert parse_id(text) == (run, int(it), int(ro))


@pytest.mark.parametrize(
    "text",
    [
        "",
        "a/1",
        "a/1/2/3",
        "/1/2",
        "a b/1/2",
        "a.b/1/2",
        "a/-1/2",
        "a/+1/2",
        "a/01/2",
        "a/1/02",
        "a/1/2 ",
        "a/1/2\n",
        "x" * 65 + "/1/2",
        "a/2147483648/0",
        "a/0/99999999999",
        "ä/1/2",
        "a/1.0/2",
        5,
        None,
    ],
)
def test_parse_id_rejects(text):
    _raises("id", parse_id, text)


@pytest.mark.parametrize(
    "args,match",
    [
        (("", 0, 0), "run"),
        (("a/b", 0, 0), "run"),
        (("x" * 65, 0, 0), "run"),
        ((5, 0, 0), "run"),
        (("a", -1, 0), "iteration"),
        (("a", 0, 2**31), "rollout"),
        (("a", 1.0, 0), "iteration"),
        (("a", True, 0), "iteration"),
    ],
)
def test_format_id_rejects(args, match):
    _raises(match, format_id, *args)


# ------------------------------------------------------------------------------------- rollouts


def test_rollouts_constant_roundtrip():
    s = np.random.default_rng(0).normal(size=(10, 4))
    b = encode_rollouts(run=RUN, iteration=3, samples=s)
    dims, off, data = cdr.decode_float64_multiarray(b)
    assert dims == [(f"{RUN}/3/0", 10, 40), ("step", 1, 4), ("theta", 4, 4)] and off == 0
    r = decode_rollouts(b, n_params=4, n_steps=50)
    assert (r.run, r.iteration, r.n_rollouts, r.n_params, r.per_step) == (RUN, 3, 10, 4, False)
    np.testing.assert_array_equal(r.samples, s)


def test_rollouts_per_step_roundtrip():
    s = np.random.default_rng(1).normal(size=(5, 7, 3))
    b = encode_rollouts(run=RUN, iteration=0, samples=s)
    assert cdr.decode_float64_multiarray(b)[0] == [(f"{RUN}/0/0", 5, 105), ("step", 7, 21), ("theta", 3, 3)]
    r = decode_rollouts(b, n_steps=7)
    assert r.per_step and r.samples.shape == (5, 7, 3)
    np.testing.assert_array_equal(r.samples, s)
    _raises(r"step size is 7, expected 1 or 8", decode_rollouts, b, n_steps=8)
    # (K, 1, P) is the same message as (K, P)
    one = encode_rollouts(run=RUN, iteration=0, samples=s[:, :1, :])
    assert decode_rollouts(one).samples.shape == (5, 3)


def test_rollouts_encode_rejects():
    for samples, match in [
        (np.zeros(3), "2-D or 3-D"),
        (np.zeros((2, 2, 2, 2)), "2-D or 3-D"),
        (np.zeros((0, 3)), "empty"),
        (np.zeros((2, 0)), "empty"),
        (np.array([[1.0, np.nan]]), "non-finite"),
        (np.array([[1.0, np.inf]]), "non-finite"),
        ([["a"]], "float64"),
    ]:
        _raises(match, encode_rollouts, run=RUN, iteration=0, samples=samples)
    _raises("run", encode_rollouts, run="bad run", iteration=0, samples=np.zeros((1, 1)))


def test_rollouts_decode_rejects():
    good_dims = [(f"{RUN}/1/0", 2, 6), ("step", 1, 3), ("theta", 3, 3)]
    decode_rollouts(_ma(good_dims, np.zeros(6)))
    bad = [
        (_ma(good_dims, np.zeros(5)), "5 data values, layout says 6"),
        (_ma(good_dims, np.zeros(7)), "7 data values, layout says 6"),
        (_ma(good_dims, np.zeros(6), 1), "data_offset is 1"),
        (_ma(good_dims[:2], np.zeros(6)), "expected 3 layout dims, got 2"),
        (_ma([("x", 2, 6)] + good_dims[1:], np.zeros(6)), r"dim\[0\].label: id 'x'"),
        (_ma([(f"{RUN}/1/1", 2, 6)] + good_dims[1:], np.zeros(6)), "id rollout is 1, expected 0"),
        (
            _ma([good_dims[0], ("steps", 1, 3), good_dims[2]], np.zeros(6)),
            r"dim\[1\].label is 'steps', expected 'step'",
        ),
        (_ma(good_dims[:2] + [("theta", 3, 4)], np.zeros(6)), r"dim\[2\].stride is 4, expected 3"),
        (_ma([(f"{RUN}/1/0", 2, 7)] + good_dims[1:], np.zeros(6)), r"dim\[0\].stride is 7"),
        (_ma([(f"{RUN}/1/0", 0, 0), ("step", 1, 3), ("theta", 3, 3)], []), r"dim\[0\].*size 0"),
        (_ma(good_dims, [0, 0, np.nan, 0, 0, 0]), "non-finite value nan at index .2"),
        (_ma([(f"{RUN}/1/0", 2**31, 2**32 - 2), ("step", 1, 3), ("theta", 3, 3)], np.zeros(6)), "stride"),
        (b"\x00\x01\x00\x00\x01", "malformed CDR"),
        (b"garbage!" * 3, "malformed CDR"),
    ]
    for buf, match in bad:
        _raises(match, decode_rollouts, buf)
    _raises(
        "number of parameters .theta size. is 3, expected 4",
        decode_rollouts,
        _ma(good_dims, np.zeros(6)),
        n_params=4,
    )


# ----------------------------------------------------------------------------------------- costs


def test_costs_roundtrip():
    c = np.random.default_rng(2).random((3, 20))
    b = encode_costs(run=RUN, iteration=5, first=6, costs=c)
    assert cdr.decode_float64_multiarray(b)[0] == [(f"{RUN}/5/6", 3, 60), ("step", 20, 20)]
    chunk = decode_costs(b, n_steps=20)
    assert (chunk.run, chunk.iteration, chunk.first, chunk.rollouts) == (RUN, 5, 6, range(6, 9))
    np.testing.assert_array_equal(chunk.costs, c)
    _raises("number of steps is 20, expected 21", decode_costs, b, n_steps=21)
    _raises("non-finite", encode_costs, run=RUN, iteration=0, first=0, costs=np.array([[1.0, np.nan]]))
    _raises("2-D", encode_costs, run=RUN, iteration=0, first=0, costs=np.zeros(3))
    _raises("rollout", encode_costs, run=RUN, iteration=0, first=-1, costs=np.zeros((1, 1)))
    _raises(r"dim\[1\].label is 'theta'", decode_costs, _ma([(f"{RUN}/0/0", 1, 1), ("theta", 1, 1)], [0.0]))
    _raises(
        "expected 2 layout dims",
        decode_costs,
        encode_rollouts(run=RUN, iteration=0, samples=np.zeros((1, 1))),
    )


def test_iteration_costs_roundtrip():
    c = np.random.default_rng(3).random((10, 4))
    b = encode_iteration_costs(run=RUN, iteration=9, costs=c)
    ic = decode_iteration_costs(b, n_rollouts=10, n_steps=4)
    assert (ic.run, ic.iteration) == (RUN, 9)
    np.testing.assert_array_equal(ic.costs, c)
    _raises("number of rollouts is 10, expected 11", decode_iteration_costs, b, n_rollouts=11)
    chunk = encode_costs(run=RUN, iteration=9, first=2, costs=c)
    _raises("id rollout is 2, expected 0", decode_iteration_costs, chunk)


# -------------------------------------------------------------------------------------- requests


def test_rollout_request_roundtrip():
    b = encode_rollout_request(run=RUN, iteration=2, executor="robot_1-ab", rollouts=[7, 0, np.int32(3)])
    assert cdr.decode_float64_multiarray(b)[0] == [(f"{RUN}/2/0", 3, 3), ("robot_1-ab", 1, 1)]
    req = decode_rollout_request(b, n_rollouts=8)
    assert req == RolloutRequest(run=RUN, iteration=2, executor="robot_1-ab", rollouts=(7, 0, 3))
    _raises("rollout index 7 is not below 7", decode_rollout_request, b, n_rollouts=7)


def test_rollout_request_rejects():
    for rollouts, match in [
        ([], "no rollouts"),
        ([1, 1], "duplicate"),
        ([-1], r"outside \[0"),
        ([2**31], r"outside \[0"),
        ([1.5], "integer"),
        ([True], "bool"),
        ("12", "sequence"),
    ]:
        _raises(match, encode_rollout_request, run=RUN, iteration=0, executor="e", rollouts=rollouts)
    for who in ["", "a b", "x" * 65, None]:
        _raises("executor", encode_rollout_request, run=RUN, iteration=0, executor=who, rollouts=[1])
    ident = f"{RUN}/0/0"
    for data, match in [
        ([1.5], "1.5 is not an integer"),
        ([-1.0], "-1 is outside"),
        ([2.0**31], "2147483648 is outside"),
        ([1.0, 1.0], "duplicate"),
        ([np.inf], "non-finite"),
    ]:
        _raises(match, decode_rollout_request, _ma([(ident, len(data), len(data)), ("e", 1, 1)], data))
    _raises("executor", decode_rollout_request, _ma([(ident, 1, 1), ("no/slash", 1, 1)], [1.0]))
    _raises("expected 2 layout dims", decode_rollout_request, _ma([(ident, 1, 1)], [1.0]))


def test_executor_ready_roundtrip_and_rejects():
    b = encode_executor_ready(run=RUN, iteration=4, executor="ex-0", batch=np.int64(5))
    assert cdr.decode_float64_multiarray(b)[0] == [(f"{RUN}/4/0", 1, 1), ("ex-0", 1, 1)]
    assert decode_executor_ready(b) == ExecutorReady(run=RUN, iteration=4, executor="ex-0", batch=5)
    assert decode_executor_ready(encode_executor_ready(run=RUN, iteration=0, executor="e")).batch == 0
    for batch, match in [(-1, "outside"), (1.5, "integer"), (True, "bool")]:
        _raises(match, encode_executor_ready, run=RUN, iteration=0, executor="e", batch=batch)
    _raises("executor", encode_executor_ready, run=RUN, iteration=0, executor="a/b")
    ident = f"{RUN}/0/0"
    for data, match in [([0.5], "batch 0.5"), ([-2.0], "batch -2.0"), ([2.0**31], "batch")]:
        _raises(match, decode_executor_ready, _ma([(ident, 1, 1), ("e", 1, 1)], data))
    _raises(
        "dim\\[0\\] size is 2, expected 1",
        decode_executor_ready,
        _ma([(ident, 2, 2), ("e", 1, 1)], [1.0, 2.0]),
    )
    _raises("expected 0", decode_executor_ready, _ma([(f"{RUN}/0/3", 1, 1), ("e", 1, 1)], [1.0]))


# ---------------------------------------------------------------------------------- trajectories


def _traj(n=100, j=3, seed=4):
    rng = np.random.default_rng(seed)
    return dict(
        run=RUN,
        iteration=11,
        rollout=4,
        stamp_ns=1_700_000_000_000_000_001,
        joint_names=[f"j{i}" for i in range(j)],
        times=np.arange(n) / 100,
        positions=rng.normal(size=(n, j)),
        velocities=rng.normal(size=(n, j)),
        accelerations=rng.normal(size=(n, j)),
    )


def test_trajectory_roundtrip():
    kw = _traj()
    tr = decode_trajectory(encode_trajectory(**kw), n_joints=3)
    assert (tr.run, tr.iteration, tr.rollout, tr.stamp_ns) == (RUN, 11, 4, kw["stamp_ns"])
    assert tr.joint_names == ("j0", "j1", "j2")
    np.testing.assert_array_equal(tr.times, kw["times"])  # k / 100 survives ns rounding exactly
    for f in ("positions", "velocities", "accelerations"):
        np.testing.assert_array_equal(getattr(tr, f), kw[f])


def test_trajectory_without_derivatives():
    kw = {**_traj(n=5, j=1), "velocities": None, "accelerations": None}
    tr = decode_trajectory(encode_trajectory(**kw))
    assert tr.velocities.shape == (5, 0) and tr.accelerations.shape == (5, 0)
    del kw["velocities"], kw["accelerations"]  # they default to None
    assert encode_trajectory(**kw) == encode_trajectory(**kw, velocities=None, accelerations=None)


def test_trajectory_readable_by_rclpy():
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    kw = _traj()
    msg = deserialize_message(encode_trajectory(**kw), JointTrajectory)
    assert isinstance(msg, JointTrajectory)
    assert msg.header.frame_id == f"{RUN}/11/4"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 1)
    assert list(msg.joint_names) == kw["joint_names"]
    assert len(msg.points) == 100
    np.testing.assert_array_equal([p.positions for p in msg.points], kw["positions"])
    np.testing.assert_array_equal([p.velocities for p in msg.points], kw["velocities"])
    np.testing.assert_array_equal([p.accelerations for p in msg.points], kw["accelerations"])
    assert all(len(p.effort) == 0 for p in msg.points)
    ns = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in msg.points]
    assert ns == [k * 10_000_000 for k in range(100)]


@pytest.mark.parametrize(
    "change,match",
    [
        ({"joint_names": ["a", "b"]}, r"positions has shape \(100, 3\), expected \(100, 2\)"),
        ({"joint_names": ["a", "a", "b"]}, "duplicate joint names"),
        ({"joint_names": ["a", "", "b"]}, "joint name '' is not"),
        ({"joint_names": "abc"}, "single string"),
        ({"joint_names": []}, "no joint names"),
        ({"times": np.zeros(0), "positions": np.zeros((0, 3)), "velocities": None, "accelerations": None}, "no points"),
        ({"times": np.arange(100) / 100 - 0.5}, "negative"),
        ({"times": np.r_[0.0, np.zeros(99) + 1]}, "not strictly increasing at index 2"),
        ({"times": np.r_[0.0, 1e-10, np.arange(2, 100)]}, "closer than 1 ns"),
        ({"times": np.r_[np.arange(99) / 100, np.nan]}, "times: non-finite"),
        ({"times": np.arange(100) + 2.0**31 - 99}, "does not fit"),
        ({"times": np.zeros((100, 1))}, "1-D"),
        ({"positions": np.zeros((99, 3))}, "positions has shape"),
        ({"velocities": np.zeros((100, 2))}, "velocities has shape"),
        ({"accelerations": np.full((100, 3), np.inf)}, "accelerations: non-finite"),
        ({"stamp_ns": -1}, "stamp_ns"),
        ({"stamp_ns": 1.0}, "stamp_ns must be an integer"),
        ({"rollout": -2}, "rollout"),
        ({"run": "a/b"}, "run"),
    ],
)
def test_trajectory_encode_rejects(change, match):
    _raises(match, encode_trajectory, **{**_traj(), **change})


def test_trajectory_decode_rejects():
    def raw(**kw):
        base = dict(
            stamp_ns=1,
            frame_id=f"{RUN}/0/1",
            joint_names=["a", "b"],
            times=np.arange(3) * 0.1,
            positions=np.zeros((3, 2)),
        )
        return cdr.encode_joint_trajectory(**{**base, **kw})

    decode_trajectory(raw())
    for buf, match in [
        (raw(frame_id="map"), "header.frame_id: id 'map'"),
        (raw(stamp_ns=-5), "header.stamp is negative"),
        (raw(joint_names=["a"]), r"positions has shape \(3, 2\), expected \(3, 1\)"),
        (raw(joint_names=["a", "a"]), "duplicate joint names"),
        (raw(positions=np.full((3, 2), np.nan)), "positions: non-finite"),
        (raw(velocities=np.zeros((3, 1))), "velocities has shape"),
        (raw(times=np.array([0.0, 0.2, 0.1])), "not strictly increasing"),
        (raw(times=np.array([-0.1, 0.2, 0.3])), "negative"),
        (raw(times=np.zeros(0), positions=np.zeros((0, 2))), "no points"),
        (raw()[:-3], "malformed CDR"),
        (encode_learned_cost(run=RUN, iteration=0, cost=1.0), "malformed CDR"),
    ]:
        _raises(match, decode_trajectory, buf)
    _raises("number of joints is 2, expected 3", decode_trajectory, raw(), n_joints=3)


# ------------------------------------------------------------------------- learned cost, progress


def test_learned_cost_roundtrip():
    b = encode_learned_cost(run=RUN, iteration=8, cost=np.float64(12.5))
    assert cdr.decode_float64_multiarray(b)[0] == [(f"{RUN}/8/0", 1, 1), ("value", 1, 1)]
    assert decode_learned_cost(b) == LearnedCost(RUN, 8, 12.5)
    _raises("not finite", encode_learned_cost, run=RUN, iteration=0, cost=np.nan)
    _raises("real number", encode_learned_cost, run=RUN, iteration=0, cost="x")
    _raises(
        r"layout sizes are \[1, 3\], expected \[1, 1\]",
        decode_learned_cost,
        encode_progress(run=RUN, iteration=0, cost=1, exploration=1, best_cost=1),
    )
    _raises("non-finite", decode_learned_cost, _ma([(f"{RUN}/0/0", 1, 1), ("value", 1, 1)], [np.inf]))


def test_progress_roundtrip():
    b = encode_progress(run=RUN, iteration=3, cost=5.0, exploration=0.25, best_cost=4.0)
    dims, _, data = cdr.decode_float64_multiarray(b)
    assert dims == [(f"{RUN}/3/0", 1, 3), ("value", 3, 3)] and data.tolist() == [5.0, 0.25, 4.0]
    assert decode_progress(b) == Progress(RUN, 3, 5.0, 0.25, 4.0)
    _raises(
        "exploration = -1.0 is negative",
        encode_progress,
        run=RUN,
        iteration=0,
        cost=1,
        exploration=-1,
        best_cost=1,
    )
    _raises(
        "best_cost = inf is not finite",
        encode_progress,
        run=RUN,
        iteration=0,
        cost=1,
        exploration=1,
        best_cost=np.inf,
    )
    _raises(
        "exploration = -2.0 is negative",
        decode_progress,
        _ma([(f"{RUN}/0/0", 1, 3), ("value", 3, 3)], [1, -2, 3]),
    )
    _raises(
        r"dim\[1\].label is 'values'",
        decode_progress,
        _ma([(f"{RUN}/0/0", 1, 3), ("values", 3, 3)], [1, 2, 3]),
    )


# ----------------------------------------------------------------------------------------- status


def test_status_roundtrip():
    st = {"run": RUN, "state": "running", "iteration": 4, "variant": "PI2-CMA", "extra": [1, 2.5]}
    b = encode_status(st)
    assert json.loads(cdr.decode_string(b)) == st
    assert decode_status(b) == st
    for state in STATES:
        b = encode_status({"run": "r", "state": state})
        assert decode_status(b)["state"] == state


@pytest.mark.parametrize(
    "status,match",
    [
        ([], "JSON object"),
        ({"state": "running"}, "missing key 'run'"),
        ({"run": "r"}, "missing key 'state'"),
        ({"run": "r r", "state": "done"}, "run 'r r'"),
        ({"run": "r", "state": "paused"}, "state 'paused' is not one of"),
        ({"run": "r", "state": "done", "x": float("nan")}, "not JSON-serialisable"),
        ({"run": "r", "state": "done", "x": object()}, "not JSON-serialisable"),
    ],
)
def test_status_encode_rejects(status, match):
    _raises(match, encode_status, status)


@pytest.mark.parametrize(
    "text,match",
    [
        ("not json", "invalid JSON"),
        ('["run", "state"]', "JSON object"),
        ('{"run": "r", "state": "done", "x": NaN}', "NaN is not allowed"),
        ('{"run": "r"}', "missing key 'state'"),
        ('{"run": 3, "state": "done"}', "run 3"),
        ("[" * 100000, "invalid JSON|nested too deeply"),
    ],
)
def test_status_decode_rejects(text, match):
    _raises(match, decode_status, cdr.encode_string(text))
    _raises("malformed CDR", decode_status, b"\x00\x01\x00\x00\xff\xff\xff\xff")


# ------------------------------------------------------------------------------- topics, robustness


def test_topics_table():
    names = [t.name for t in topics.ALL_TOPICS]
    assert len(set(names)) == len(names) == 14
    for t in topics.ALL_TOPICS:
        assert re.fullmatch(r"[a-z][a-z_]*", t.name), "relative, no leading slash"
        assert t.type_name in (topics.FLOAT64_MULTIARRAY, topics.JOINT_TRAJECTORY, topics.STRING)
        assert t.qos in ("LATCHED", "WORK")
        assert callable(t.codec.encode) and callable(t.codec.decode)
    latched = {t.name for t in topics.ALL_TOPICS if t.latched}
    assert latched == {"rollouts", "learned_trajectory", "learned_cost", "run_status"}
    assert topics.TOPICS_BY_NAME["rollout_trajectories"] is topics.ROLLOUT_TRAJECTORIES
    for t in topics.ROBOT_INTERFACE_TOPICS:  # the robot's standard interfaces: coded here too, never recorded
        assert t not in topics.ALL_TOPICS and t.qos == "WORK"
        assert callable(t.codec.encode) and callable(t.codec.decode)


def test_joint_state_and_clock_round_trip_and_checks():
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    data = encode_joint_state(
        stamp_ns=12_345_000_001, names=["b", "a", "extra"], positions=[1.0, 2.0, 3.5], velocities=[0.1, 0.2, 0.3]
    )
    msg = deserialize_message(data, JointState)  # rclpy reads our bytes
    assert list(msg.name) == ["b", "a", "extra"] and list(msg.velocity) == [0.1, 0.2, 0.3]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345000001) and len(msg.effort) == 0
    msg.effort = [4.0, 5.0, 6.0]
    back = decode_joint_state(serialize_message(msg))  # and we read rclpy's (with its junk tail)
    assert back.stamp_ns == 12_345_000_001 and back.names == ("b", "a", "extra")
    np.testing.assert_array_equal(back.efforts, [4.0, 5.0, 6.0])
    _raises(
        "2 position values for 3 joints",
        decode_joint_state,
        serialize_message(JointState(name=["a", "b", "c"], position=[1.0, 2.0])),
    )
    _raises("non-finite", decode_joint_state, serialize_message(JointState(name=["a"], position=[float("nan")])))
    _raises("duplicate", decode_joint_state, serialize_message(JointState(name=["a", "a"], position=[1.0, 2.0])))
    _raises("malformed CDR", decode_joint_state, b"\x00\x01\x00\x00\xff")
    clock = deserialize_message(encode_clock(7_000_000_123), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (7, 123)
    assert decode_clock(serialize_message(clock)) == 7_000_000_123


def test_qos_profiles_and_dict():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from pi2_msgs_py import qos

    assert qos.LATCHED.history == HistoryPolicy.KEEP_LAST and qos.LATCHED.depth == 1
    assert qos.LATCHED.reliability == ReliabilityPolicy.RELIABLE
    assert qos.LATCHED.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.WORK.history == HistoryPolicy.KEEP_ALL
    assert qos.WORK.reliability == ReliabilityPolicy.RELIABLE
    assert qos.WORK.durability == DurabilityPolicy.VOLATILE
    assert qos.qos_for(topics.ROLLOUTS) is qos.LATCHED and qos.qos_for("WORK") is qos.WORK
    # the contract's profiles as a recording stores them (pi2_recording.qos_yaml, the one serializer)
    from pi2_recording.qos_yaml import normalize_qos, qos_profile_to_dict

    inf = {"sec": 9223372036, "nsec": 854775807}
    assert qos_profile_to_dict(qos.LATCHED) == {
        "history": 1,
        "depth": 1,
        "reliability": 1,
        "durability": 1,
        "deadline": inf,
        "lifespan": inf,
        "liveliness": 1,
        "liveliness_lease_duration": inf,
        "avoid_ros_namespace_conventions": False,
    }
    d = qos_profile_to_dict(qos.WORK)
    assert (d["history"], d["depth"], d["reliability"], d["durability"]) == (2, 0, 1, 2)
    assert list(d) == [
        "history",
        "depth",
        "reliability",
        "durability",
        "deadline",
        "lifespan",
        "liveliness",
        "liveliness_lease_duration",
        "avoid_ros_namespace_conventions",
    ]
    names = normalize_qos(qos.LATCHED)
    assert (names["history"], names["reliability"], names["durability"], names["liveliness"]) == (
        "keep_last",
        "reliable",
        "transient_local",
        "automatic",
    )
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    p = QoSProfile(depth=5, deadline=Duration(seconds=1, nanoseconds=5))
    assert qos_profile_to_dict(p)["deadline"] == {"sec": 1, "nsec": 5}


def test_all_decoders_only_raise_message_error():
    """Truncations and byte flips of valid messages: a decode or MessageError, nothing else."""
    rng = np.random.default_rng(7)
    msgs = [
        (decode_rollouts, encode_rollouts(run=RUN, iteration=1, samples=rng.normal(size=(4, 2, 3)))),
        (decode_costs, encode_costs(run=RUN, iteration=1, first=2, costs=rng.random((2, 5)))),
        (decode_iteration_costs, encode_iteration_costs(run=RUN, iteration=1, costs=rng.random((3, 4)))),
        (decode_rollout_request, encode_rollout_request(run=RUN, iteration=1, executor="ex", rollouts=[3, 1])),
        (decode_executor_ready, encode_executor_ready(run=RUN, iteration=1, executor="ex", batch=2)),
        (decode_trajectory, encode_trajectory(**_traj(n=10, j=2))),
        (decode_learned_cost, encode_learned_cost(run=RUN, iteration=1, cost=2.0)),
        (decode_progress, encode_progress(run=RUN, iteration=1, cost=1, exploration=2, best_cost=0)),
        (decode_status, encode_status({"run": RUN, "state": "done"})),
    ]
    for decode, msg in msgs:
        decode(msg)
        for n in range(len(msg)):
            try:
                decode(msg[:n])
            except MessageError:
                pass
        for _ in range(300):
            b = bytearray(msg)
            for _ in range(int(rng.integers(1, 3))):
                b[int(rng.integers(len(b)))] = int(rng.integers(256))
            try:
                decode(bytes(b))
            except MessageError:
                pass


def test_trajectory_times_within_half_ns():
    times = np.cumsum(np.random.default_rng(5).random(50)) * 0.013
    tr = decode_trajectory(encode_trajectory(**{**_traj(n=50), "times": times}))
    np.testing.assert_allclose(tr.times, times, rtol=0, atol=0.5e-9 + 1e-15)


def test_joint_state_fast_paths_equal_the_general_ones():
    rng = np.random.default_rng(0)
    names = ["joint_x", "joint_y", "extra"]
    enc = cdr_robot.JointStateEncoder(names)
    read = JointStateReader()
    for i in range(4):
        q, v, e = rng.normal(size=(3, 3))
        data = enc.encode(123_456_789_012 + i, q, v, e)
        assert data == cdr_robot.encode_joint_state(
            stamp_ns=123_456_789_012 + i, names=names, positions=q, velocities=v, efforts=e
        )
        d = read(data)
        assert d.stamp_ns == 123_456_789_012 + i and d.names == tuple(names)
        np.testing.assert_array_equal(d.positions, q)
        np.testing.assert_array_equal(d.efforts, e)
    # same length, other layout (velocities and efforts swap emptiness): not the cached one
    a = read(cdr_robot.encode_joint_state(stamp_ns=5, names=["a", "bb"], positions=[1.0, 2.0], efforts=[3.0, 4.0]))
    b = read(cdr_robot.encode_joint_state(stamp_ns=6, names=["a", "bb"], positions=[1.0, 2.0], velocities=[5.0, 6.0]))
    assert a.velocities.size == 0 and list(a.efforts) == [3.0, 4.0]
    assert b.efforts.size == 0 and list(b.velocities) == [5.0, 6.0]
    bad = bytearray(enc.encode(1, np.zeros(3), np.zeros(3), np.zeros(3)))
    read(bytes(bad))
    bad[-8:] = np.array([np.nan]).tobytes()
    _raises("non-finite", read, bytes(bad))

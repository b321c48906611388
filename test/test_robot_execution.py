"""The robot executor's pure parts: resampling a measured motion (closed forms), the reset
trajectory, and the one-rollout-at-a-time protocol with its faults (time passed in, no DDS)."""

import numpy as np
import pytest

from dmp_executor.measured_motion import JointSelection, MeasurementError, measured_rollout
from dmp_executor.reset_trajectory import PEAK_SPEED_FACTOR, reset_trajectory
from dmp_executor.robot_execution import CallReset, Fault, JointSample, Measured, RobotSession, RobotSettings, Send

TIMES = 0.01 * np.arange(1, 101)


def _motion(t):
    """A smooth 2-joint motion with known derivatives."""
    q = np.stack([np.sin(3 * t), t**3], axis=-1)
    v = np.stack([3 * np.cos(3 * t), 3 * t**2], axis=-1)
    a = np.stack([-9 * np.sin(3 * t), 6 * t], axis=-1)
    return q, v, a


def test_on_grid_samples_are_taken_as_they_are():
    start = 5_000_000_000
    t = np.arange(0, 103) * 0.01
    q, v, a = _motion(t)
    r = measured_rollout(start + np.rint(t * 1e9).astype(np.int64), q, v, start, TIMES)
    np.testing.assert_array_equal(r.positions[0], q[1:101])
    np.testing.assert_array_equal(r.velocities[0], v[1:101])
    np.testing.assert_allclose(r.accelerations[0], (v[2:102] - v[0:100]) / 0.02)
    np.testing.assert_allclose(r.accelerations[0], a[1:101], atol=0.02)  # central difference, O(dt^2)


def test_off_grid_samples_are_interpolated_to_their_order():
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[-0.003], rng.uniform(0, 1.02, 300), [1.0131]]))  # jittery 300 Hz
    q, v, _ = _motion(t)
    start = 10**9
    r = measured_rollout(start + np.rint(t * 1e9).astype(np.int64), q, v, start, TIMES)
    qt, vt, at = _motion(TIMES)
    assert np.abs(r.positions[0] - qt).max() < 1e-6  # cubic Hermite: O(h^4)
    assert np.abs(r.velocities[0] - vt).max() < 2e-3  # linear: O(h^2)
    assert np.abs(r.accelerations[0] - at).max() < 0.2
    # without velocities in the joint states: central differences of positions first
    r2 = measured_rollout(start + np.rint(t * 1e9).astype(np.int64), q, None, start, TIMES)
    assert np.abs(r2.positions[0] - qt).max() < 1e-4


def test_a_movement_cut_short_is_not_measured():
    t = np.arange(0, 60) * 0.01
    q, v, _ = _motion(t)
    with pytest.raises(MeasurementError, match="cover"):
        measured_rollout(np.rint(t * 1e9).astype(np.int64), q, v, 0, TIMES)


def test_joint_selection_any_order_extra_joints():
    sel = JointSelection(("joint_x", "joint_y"))
    np.testing.assert_array_equal(sel.columns(("joint_y", "extra", "joint_x")), [2, 0])
    with pytest.raises(MeasurementError, match="joint_y"):
        sel.columns(("joint_x", "extra"))


def test_reset_trajectory_is_min_jerk_within_the_speed_limit():
    times, pos, vel, acc = reset_trajectory([0.0, 1.0], [1.0, 0.0], [0.5, 2.0], min_duration=0.2)
    assert times[-1] == pytest.approx(PEAK_SPEED_FACTOR * 1.0 / 0.5)
    np.testing.assert_array_equal(pos[-1], [1.0, 0.0])
    np.testing.assert_array_equal(vel[-1], 0.0)
    assert np.all(np.abs(vel) <= np.array([0.5, 2.0]) + 1e-12)
    np.testing.assert_allclose(np.gradient(pos[:, 0], times), vel[:, 0], atol=5e-3)


def _settings(**kw):
    base = dict(joint_states_topic="/arm0/joint_states", joint_state_timeout=1.0, reset_timeout=5.0)
    base.update(kw)
    return RobotSettings(**base)


def _feed(session, t0_ns, n, wall, q=None):
    """JointStates every 10 ms from t0_ns on, at the start unless q is given; the actions they give."""
    out = []
    for i in range(n):
        pos = np.zeros(2) if q is None else q
        out += session.on_joint_state(JointSample(t0_ns + i * 10_000_000, pos, np.zeros(2)), wall + 0.001 * i)
    return out


def test_exact_reset_then_movement_then_measured():
    s = RobotSession(np.zeros(2), TIMES, _settings())
    plan = np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))
    assert s.start(*plan, now=0.0) == [CallReset()]
    sent = s.on_reset_reply(True, "at rest at [0.0, 0.0]; stamp_ns=2000000000", now=0.01)
    assert len(sent) == 1 and isinstance(sent[0], Send) and sent[0].stamp_ns == 2_000_000_000 and not sent[0].reset
    acts = _feed(s, 2_010_000_000, 100, 0.02)
    assert acts == [] and s.busy  # the sample at T + dt is still missing
    acts = s.on_joint_state(JointSample(3_010_000_000, np.zeros(2), np.zeros(2)), 0.2)
    assert len(acts) == 1 and isinstance(acts[0], Measured) and not s.busy
    assert acts[0].rollouts.positions.shape == (1, 100, 2)


def test_reset_trajectory_waits_for_the_start_at_rest():
    s = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=False))
    s.on_joint_state(JointSample(0, np.array([0.3, 0.0]), np.zeros(2)), 0.0)
    acts = s.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    assert isinstance(acts[0], Send) and acts[0].reset and acts[0].stamp_ns == 0
    assert _feed(s, 10**7, 3, 0.1, q=np.array([0.1, 0.0])) == []  # not there yet
    acts = _feed(s, 10**8, 1, 0.2)
    assert isinstance(acts[0], Send) and acts[0].stamp_ns == 10**8 and not acts[0].reset


def test_faults_name_the_topic_and_give_no_measurement():
    s = RobotSession(np.zeros(2), TIMES, _settings())
    s.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    s.on_reset_reply(True, "ok stamp_ns=0", now=0.0)
    _feed(s, 10_000_000, 40, 0.0)  # the robot dies 0.4 s into the movement
    assert s.tick(0.5) == []
    (fault,) = s.tick(1.2)
    assert isinstance(fault, Fault) and "movement cut short" in fault.reason and "/arm0/joint_states" in fault.reason
    assert not s.busy
    # a clock going back mid-movement (a restarted robot)
    s.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=2.0)
    s.on_reset_reply(True, "stamp_ns=5000000000", now=2.0)
    assert s.on_joint_state(JointSample(5_010_000_000, np.zeros(2), np.zeros(2)), 2.01) == []
    (fault,) = s.on_joint_state(JointSample(10**7, np.zeros(2), np.zeros(2)), 2.02)
    assert "went back" in fault.reason
    # a refused reset, and a robot that never gets to the start
    s.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=3.0)
    assert "refused" in s.on_reset_reply(False, "no", now=3.0)[0].reason
    t = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=False, reset_timeout=0.5))
    t.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    for i in range(30):
        t.on_joint_state(JointSample(i * 10**7, np.array([0.5, 0.0]), np.zeros(2)), 0.1 * i)
        acts = t.tick(0.1 * i)
        if acts:
            break
    assert "did not reach the start" in acts[0].reason


def test_late_states_from_before_the_start_are_ignored_and_a_restarted_robot_times_out():
    s = RobotSession(np.zeros(2), TIMES, _settings())
    s.start(np.ones((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    s.on_reset_reply(True, "stamp_ns=5000000000", now=0.0)
    assert s.on_joint_state(JointSample(4_990_000_000, np.ones(2), np.ones(2)), 0.01) == []  # overtaken
    assert s.busy
    # a robot restarted before the movement began: it keeps publishing, but never the movement
    for i in range(10):
        assert s.on_joint_state(JointSample(i * 10**7, np.zeros(2), np.zeros(2)), 0.1 * i) == []
        assert s.tick(0.1 * i) == []
    (fault,) = s.tick(1.3)
    assert "movement cut short" in fault.reason and not s.busy

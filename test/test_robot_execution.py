"""The robot executor's pure parts: resampling a measured motion (closed forms), the reset
trajectory, the one-rollout-at-a-time protocol with its faults, and the share's policy (limits,
re-execution, giving up) (time passed in, no DDS)."""

import numpy as np
import pytest

from dmp_executor.joint_limits import LIMIT_PENALTY, JointLimits
from dmp_executor.measured_motion import JointSelection, MeasurementError, measured_rollout
from dmp_executor.reset_trajectory import PEAK_SPEED_FACTOR, reset_trajectory
from dmp_executor.robot_execution import (
    CallReset,
    Fault,
    JointSample,
    Measured,
    Phase,
    RobotSession,
    RobotSettings,
    RolloutTime,
    Send,
)
from dmp_executor.robot_share import Costed, Executed, GaveUp, Log, RobotExecution, ShareDone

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


def _reset(session, stamp_ns, wall, before_reply=True):
    """An exact reset whose state (at the start, q̇ = 0 exactly) comes before or after the reply."""
    state = JointSample(stamp_ns, np.zeros(2), np.zeros(2))
    if before_reply:
        assert session.on_joint_state(state, wall) == []
        return session.on_reset_reply(True, "at rest", now=wall)
    assert session.on_reset_reply(True, "at rest", now=wall) == []
    return session.on_joint_state(state, wall)


@pytest.mark.parametrize("before_reply", [True, False])
def test_exact_reset_then_movement_then_measured(before_reply):
    s = RobotSession(np.zeros(2), TIMES, _settings())
    plan = np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))
    assert s.start(*plan, now=0.0) == [CallReset()] and s.phase is Phase.RESETTING
    # states before the reset (moving, or not quite at the start) do not count, before or after the reply
    late = JointSample(1_990_000_000, np.array([0.001, 0.0]), np.array([1e-4, 0.0]))
    assert s.on_joint_state(late, 0.005) == []
    sent = _reset(s, 2_000_000_000, 0.01, before_reply)
    assert len(sent) == 1 and isinstance(sent[0], Send) and sent[0].stamp_ns == 2_000_000_000 and not sent[0].reset
    assert s.phase is Phase.MOVING
    acts = _feed(s, 2_010_000_000, 100, 0.02)
    assert acts == [] and s.busy  # the sample at T + dt is still missing
    acts = s.on_joint_state(JointSample(3_010_000_000, np.zeros(2), np.zeros(2)), 0.2)
    assert len(acts) == 1 and isinstance(acts[0], Measured) and not s.busy
    assert acts[0].rollouts.positions.shape == (1, 100, 2)


def test_reset_trajectory_waits_for_the_start_at_rest():
    s = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=False))
    s.on_joint_state(JointSample(0, np.array([0.3, 0.0]), np.zeros(2)), 0.0)
    acts = s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    assert isinstance(acts[0], Send) and acts[0].reset and acts[0].stamp_ns == 0
    assert _feed(s, 10**7, 3, 0.1, q=np.array([0.1, 0.0])) == []  # not there yet
    # at the start at rest, but before the reset trajectory (1.875 · 0.3 / 0.5 = 1.125 s) could have ended:
    # a state of an arm that was there already, not of the reset (the first rollout of a robot at the start)
    assert _feed(s, 10**8, 1, 0.2) == [] and s.phase is Phase.TO_START
    acts = _feed(s, 1_125_000_000, 1, 0.3)
    assert isinstance(acts[0], Send) and acts[0].stamp_ns == 1_125_000_000 and not acts[0].reset


def test_faults_name_the_topic_and_give_no_measurement():
    s = RobotSession(np.zeros(2), TIMES, _settings())
    s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    _reset(s, 0, 0.0)
    _feed(s, 10_000_000, 40, 0.0)  # the robot dies 0.4 s into the movement
    assert s.tick(0.5) == []
    (fault,) = s.tick(1.2)
    assert isinstance(fault, Fault) and "movement cut short" in fault.reason and "/arm0/joint_states" in fault.reason
    assert not s.busy
    # a clock going back mid-movement (a restarted robot)
    s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=2.0)
    _reset(s, 5_000_000_000, 2.0)
    assert s.on_joint_state(JointSample(5_010_000_000, np.zeros(2), np.zeros(2)), 2.01) == []
    (fault,) = s.on_joint_state(JointSample(10**7, np.zeros(2), np.zeros(2)), 2.02)
    assert "went back" in fault.reason
    # a refused reset, and a robot that never gets to the start
    s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=3.0)
    assert "refused" in s.on_reset_reply(False, "no", now=3.0)[0].reason
    t = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=False, reset_timeout=0.5))
    t.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    for i in range(30):
        t.on_joint_state(JointSample(i * 10**7, np.array([0.5, 0.0]), np.zeros(2)), 0.1 * i)
        acts = t.tick(0.1 * i)
        if acts:
            break
    assert "did not reach the start" in acts[0].reason


@pytest.mark.parametrize("exact_rest", [True, False])
def test_a_homing_service_on_a_real_robot_needs_the_tolerance_rule(exact_rest):
    """A real robot behind reset_service never reports q̇ = 0 exactly (sensor noise): the exact rule
    (a simulator's reset) waits until reset_timeout and faults; with reset_service_rest tolerance the
    first state within position_tolerance of the start and velocity_tolerance of rest is the reset
    state, and the movement starts on its stamp.  A state still moving faster is not."""
    s = RobotSession(np.zeros(2), TIMES, _settings(exact_rest=exact_rest, reset_timeout=0.5))
    assert s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0) == [CallReset()]
    assert s.on_reset_reply(True, "homed", now=0.01) == []
    moving = JointSample(1_000_000_000, np.array([0.002, 0.0]), np.array([0.05, 0.0]))  # |q̇| > 0.01
    assert s.on_joint_state(moving, 0.02) == [] and s.phase is Phase.TO_START
    acts = []
    for i in range(1, 40):
        noisy = JointSample(1_000_000_000 + i * 10_000_000, np.array([0.001, -0.002]), np.array([0.003, -0.004]))
        acts = s.on_joint_state(noisy, 0.02 + 0.02 * i) + s.tick(0.02 + 0.02 * i)
        if acts:
            break
    if exact_rest:  # the fault names the speed and the rule that refused it
        assert isinstance(acts[0], Fault) and "did not reach the start" in acts[0].reason
        assert "(position error 0.002, tolerance 0.01; speed 0.004, allowed 0 exactly (reset_service_rest exact))" in (
            acts[0].reason
        )
    else:
        assert i == 1 and isinstance(acts[0], Send) and not acts[0].reset
        assert acts[0].stamp_ns == 1_010_000_000 and s.phase is Phase.MOVING


def test_late_states_from_before_the_start_are_ignored_and_a_restarted_robot_times_out():
    s = RobotSession(np.zeros(2), TIMES, _settings())
    s.start(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)), now=0.0)
    _reset(s, 5_000_000_000, 0.0)
    assert s.on_joint_state(JointSample(4_990_000_000, np.ones(2), np.ones(2)), 0.01) == []  # overtaken
    assert s.busy
    # a robot restarted before the movement began: it keeps publishing, but never the movement
    for i in range(10):
        assert s.on_joint_state(JointSample(i * 10**7, np.zeros(2), np.zeros(2)), 0.1 * i) == []
        assert s.tick(0.1 * i) == []
    (fault,) = s.tick(1.3)
    assert "movement cut short" in fault.reason and not s.busy


def _moved(session, start_ns, wall):
    """The joint states of a whole movement from start_ns on (100 steps of 10 ms, then one past the end)."""
    return _feed(session, start_ns + 10_000_000, 101, wall)


def test_with_the_action_a_movement_counts_once_its_goal_succeeded():
    s = RobotSession(np.zeros(2), TIMES, _settings(action=True))
    plan = np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))
    s.start(*plan, now=0.0)
    (send,) = _reset(s, 10**9, 0.0)
    assert _moved(s, 10**9, 0.1) == [] and s.busy  # measured, waiting for the result
    assert s.on_goal_result(send.goal - 1, True, False, "an older goal's", 0.3) == []  # not this goal's
    (m,) = s.on_goal_result(send.goal, True, True, "SUCCESSFUL (0): ok", 0.3)
    assert isinstance(m, Measured) and not s.busy
    # the result before the last joint state
    s.start(*plan, now=1.0)
    (send,) = _reset(s, 3 * 10**9, 1.0)
    assert s.on_goal_result(send.goal, True, True, "SUCCESSFUL (0): ok", 1.1) == []
    assert isinstance(_moved(s, 3 * 10**9, 1.2)[-1], Measured)
    # no result within reset_timeout of the measurement
    s.start(*plan, now=2.0)
    _reset(s, 5 * 10**9, 2.0)
    _moved(s, 5 * 10**9, 2.0)
    assert s.tick(6.0) == []
    (fault,) = s.tick(7.5)
    assert "no result" in fault.reason and not s.busy


def test_with_the_action_a_rejected_or_aborted_goal_is_a_fault_naming_the_error():
    s = RobotSession(np.zeros(2), TIMES, _settings(action=True, exact_reset=False))
    s.on_joint_state(JointSample(0, np.array([0.3, 0.0]), np.zeros(2)), 0.0)
    plan = np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))
    (reset,) = s.start(*plan, now=0.0)
    assert reset.reset
    (fault,) = s.on_goal_result(reset.goal, False, False, "goal rejected by /arm/jtc/follow_joint_trajectory", 0.1)
    assert (
        fault.reason
        == "the controller rejected the reset trajectory: goal rejected by /arm/jtc/follow_joint_trajectory"
    )
    (reset,) = s.start(*plan, now=1.0)
    (move,) = _feed(s, 1_200_000_000, 1, 1.1)  # at the start: the movement goes (the reset's goal is preempted)
    assert s.on_goal_result(reset.goal, True, False, "INVALID_GOAL (-1): preempted", 1.2) == []  # the reset's
    _feed(s, 1_210_000_000, 30, 1.2)
    text = "PATH_TOLERANCE_VIOLATED (-4): Aborted due to path tolerance violation"
    (fault,) = s.on_goal_result(move.goal, True, False, text, 1.3)
    assert fault.reason == "the controller aborted the movement: " + text and not s.busy


def test_a_rejected_movement_that_ends_moving_names_the_controllers_end_velocity_parameter():
    """A Jazzy joint_trajectory_controller rejects a last point with |q̇| > float32's epsilon unless
    allow_nonzero_velocity_at_trajectory_end: the fault says so when the plan ends moving, not otherwise."""
    eps = float(np.finfo(np.float32).eps)
    for end_velocity, hinted in ((0.0, False), (eps, False), (np.nextafter(eps, 1.0), True), (0.5, True)):
        s = RobotSession(np.zeros(2), TIMES, _settings(action=True, exact_reset=False))
        s.on_joint_state(JointSample(0, np.zeros(2), np.zeros(2)), 0.0)
        vel = np.zeros((100, 2))
        vel[-1, 1] = end_velocity
        plan = np.zeros((100, 2)), vel, np.zeros((100, 2))
        (reset,) = s.start(*plan, now=0.0)
        (move,) = _feed(s, 1_200_000_000, 1, 1.1)  # at the start: the movement goes
        assert reset.reset and not move.reset
        (fault,) = s.on_goal_result(move.goal, False, False, "goal rejected by /arm/jtc/follow_joint_trajectory", 0.1)
        assert fault.reason.startswith("the controller rejected the movement: goal rejected by")
        assert ("allow_nonzero_velocity_at_trajectory_end" in fault.reason) is hinted, (end_velocity, fault.reason)


class _Task:
    """A stand-in task: evaluate gives the plan θ·1 at every step (cost 1 per step); cost of a
    measured motion its mean position; joint limits |q| <= 5."""

    class dmp:
        start = np.zeros(2)
        times = TIMES
        dt = 0.01

    limits = JointLimits.from_fields(2, {"position_min": [-5.0, -5.0], "position_max": [5.0, 5.0]})
    params = {"penalty": 1e10}  # eq. 1/2's weight: not the limit penalty

    def evaluate(self, theta):
        from dmp_executor.transformation_system import Rollouts

        q = np.full((1, 100, 2), float(theta[0, 0]))
        return Rollouts(q, np.zeros_like(q), np.zeros_like(q)), np.ones((1, 100))

    def split(self, samples):  # Task.split: no goal columns here
        return samples, None

    def cost_of(self, measured, samples):  # Task.cost_of: no goal columns here
        return self.cost(measured, samples)

    def cost(self, measured, theta):
        return np.full((1, 100), measured.positions.mean())


def test_the_share_policy_limits_retries_and_giving_up():
    ex = RobotExecution(_Task(), _settings(max_attempts=2), wanted=lambda key: key != "stale")
    acts = ex.submit([("a", np.array([[9.0]])), ("stale", np.array([[0.0]])), ("b", np.array([[0.0]]))], now=0.0)
    # a leaves the limits: not sent, penalty cost; stale is dropped; b starts (a reset)
    warn, costed, call = acts
    assert isinstance(warn, Log) and "leaves the task's joint limits: not sent: joint 0 q = 9" in warn.text
    assert "beyond position_max 5 by 4 at t = 0.01 s (beyond for 1 s, 2 joints)" in warn.text
    # the planned cost 1 plus w·Δt·Σ_j e_j/s_j = 1e8 · 0.01 · 2 · 4/10 at every step
    assert isinstance(costed, Costed) and costed.measured is None
    np.testing.assert_allclose(costed.cost, 1 + LIMIT_PENALTY * 0.01 * 0.8, rtol=1e-12)
    assert call == CallReset() and ex.busy and ex.limit_violations == 1
    _reset(ex.session, 10**9, 0.0)
    # b faults mid-movement while the robot answers: executed again
    _feed(ex.session, 10**9 + 10**7, 5, 0.0)
    acts = ex.on_joint_state(JointSample(10**7, np.zeros(2), np.zeros(2)), 0.1)  # the clock went back
    # its robot time: no reset (the first state was the reset state), 50 ms of movement until the fault
    assert isinstance(acts[0], Executed) and acts[0].key == "b" and not acts[0].measured
    assert acts[0].time.reset == 0.0 and acts[0].time.movement == pytest.approx(0.05, abs=1e-12)
    acts = acts[1:]
    assert isinstance(acts[0], Log) and "executing it again (attempt 2 of 2)" in acts[0].text
    assert acts[1] == CallReset()
    # the second attempt: measured, costed from the measured motion, the share done
    ex.on_joint_state(JointSample(2 * 10**9, np.zeros(2), np.zeros(2)), 0.2)
    ex.on_reset_reply(True, "at rest", 0.2)
    acts = []
    for i in range(1, 102):
        acts += ex.on_joint_state(JointSample(2 * 10**9 + i * 10**7, np.zeros(2), np.zeros(2)), 0.2)
    executed, costed, done = acts
    # from the latest state when the attempt began (the restarted clock's 10 ms) to the reset state, 1.99 s;
    # the movement to the joint state one step past its end, 1.01 s
    assert executed.key == "b" and executed.measured
    assert executed.time.reset == pytest.approx(1.99, abs=1e-12)
    assert executed.time.movement == pytest.approx(1.01, abs=1e-12)
    assert isinstance(costed, Costed) and costed.key == "b" and costed.measured is not None
    assert costed.cost[0, 0] == 0.0 and isinstance(done, ShareDone) and not ex.busy
    # a robot that stops answering: the rollout and the rest of the share are given up
    ex.submit([("c", np.array([[0.0]])), ("d", np.array([[0.0]]))], now=10.0)
    executed, log, gave_up, done = ex.tick(12.0)
    assert executed == Executed("c", RolloutTime(0.0, 0.0), False)  # the robot's clock did not advance
    assert "giving up rollouts [c, d]" in log.text and "no JointState on /arm0/joint_states" in log.text
    assert gave_up == GaveUp(("c", "d"), False) and isinstance(done, ShareDone) and ex.faults == 2


def test_a_cost_that_fails_gives_that_rollout_no_cost_and_the_share_goes_on():
    failed = []

    def guard(compute, key):
        if key == "bad":
            failed.append(key)
            return None
        return compute()

    ex = RobotExecution(_Task(), _settings(), guard=guard)
    acts = ex.submit([("bad", np.array([[0.0]])), ("good", np.array([[9.0]]))], now=0.0)
    assert failed == ["bad"] and [type(a) for a in acts] == [Log, Costed, ShareDone] and acts[1].key == "good"


# -- robot time ---------------------------------------------------------------------------------
def _plan():
    return np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))


def test_robot_time_of_an_exact_reset_and_a_movement_in_closed_form():
    """Idle at 1.5 s, reset state at 2.0 s, start_delay 0.05 s, joint states every 10 ms: reset =
    2.05 − 1.5 = 0.55 s, movement = T + dt = 1.01 s (to the state one step past the end)."""
    s = RobotSession(np.zeros(2), TIMES, _settings(start_delay=0.05))
    s.on_joint_state(JointSample(1_500_000_000, np.zeros(2), np.zeros(2)), 0.0)
    s.start(*_plan(), now=0.0)
    (send,) = _reset(s, 2_000_000_000, 0.01)
    assert send.stamp_ns == 2_050_000_000
    acts = _feed(s, 2_010_000_000, 106, 0.02)
    (m,) = acts
    assert isinstance(m, Measured)
    assert m.time.reset == pytest.approx(0.55, abs=1e-12) and m.time.movement == pytest.approx(1.01, abs=1e-12)
    assert m.time.seconds == pytest.approx(1.56, abs=1e-12)


def test_robot_time_of_a_reset_trajectory_and_with_the_action():
    """A reset trajectory from 0.3 rad (1.125 s at 0.5 rad/s): the robot is at the start at rest at 1.13 s;
    the movement's 1.01 s;
    with the action the time is the measurement's, whenever the controller's result comes."""
    for action in (False, True):
        s = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=False, action=action))
        s.on_joint_state(JointSample(0, np.array([0.3, 0.0]), np.zeros(2)), 0.0)
        (reset,) = s.start(*_plan(), now=0.0)
        assert _feed(s, 10**7, 112, 0.0, q=np.array([0.1, 0.0])) == []  # 10 .. 1120 ms: on its way
        (move,) = _feed(s, 1_130_000_000, 1, 0.1)
        acts = _feed(s, 1_140_000_000, 101, 0.2)
        if action:
            assert acts == [] and _feed(s, 3 * 10**9, 3, 0.3) == []  # later states change nothing
            acts = s.on_goal_result(move.goal, True, True, "SUCCESSFUL (0): ok", 0.4)
        (m,) = acts
        assert m.time.reset == pytest.approx(1.13, abs=1e-12) and m.time.movement == pytest.approx(1.01, abs=1e-12)


def test_robot_time_of_a_share_sums_every_execution_faulted_ones_included():
    """Three rollouts on one robot, the second faulting once 0.3 s into its movement, then executed
    again: the Executed rows sum to 4 × reset + 3 × 1.01 s + 0.3 s, each
    before its rollout's Costed."""
    gap = 200_000_000  # the arm settles 0.2 s before each reset state (an exact reset's clock as found)
    ex = RobotExecution(_Task(), _settings(joint_state_timeout=1.0))
    clock = [10**9]
    ex.on_joint_state(JointSample(clock[0], np.zeros(2), np.zeros(2)), 0.0)
    acts = ex.submit([(k, np.array([[0.0]])) for k in ("a", "b", "c")], now=0.0)
    out, wall, faulted = list(acts), 0.0, False
    while ex.busy:
        clock[0] += gap
        out += ex.on_joint_state(JointSample(clock[0], np.zeros(2), np.zeros(2)), wall)
        out += ex.on_reset_reply(True, "at rest", wall)
        active = ex._active[0]
        n = 30 if active == "b" and not faulted else 101
        for _ in range(n):
            clock[0] += 10_000_000
            out += ex.on_joint_state(JointSample(clock[0], np.zeros(2), np.zeros(2)), wall)
        if n == 30:
            faulted = True
            out += ex.fail("the command could not be given", wall)  # the robot answers: executed again
        wall += 0.01
    executed = [a for a in out if isinstance(a, Executed)]
    assert [(a.key, a.measured) for a in executed] == [("a", True), ("b", False), ("b", True), ("c", True)]
    for a in executed:
        assert a.time.reset == pytest.approx(0.2, abs=1e-12)
    moves = [a.time.movement for a in executed]
    assert moves == pytest.approx([1.01, 0.3, 1.01, 1.01], abs=1e-12)
    assert sum(a.time.seconds for a in executed) == pytest.approx(4 * 0.2 + 3 * 1.01 + 0.3, abs=1e-9)
    order = [(type(a).__name__, a.key) for a in out if isinstance(a, (Executed, Costed))]
    assert order == [("Executed", "a"), ("Costed", "a"), ("Executed", "b"), ("Executed", "b"), ("Costed", "b")] + [
        ("Executed", "c"),
        ("Costed", "c"),
    ]


def test_rollouts_beyond_the_limits_are_said_rate_limited_with_the_count_left_out():
    ex = RobotExecution(_Task(), _settings())
    lines = []
    for i, now in enumerate([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 13.5, 14.0]):
        acts = ex.submit([(f"r{i}", np.array([[6.0 + i]]))], now=now)
        lines += [a.text for a in acts if isinstance(a, Log)]
        assert any(isinstance(a, Costed) and a.measured is None for a in acts)  # every one costed, none sent
    # three said at once, then one per 10 s with the count of those left out since
    assert [line.split(" ")[1] for line in lines] == ["r0", "r1", "r2", "r6"]
    assert "(3 more such line(s) left out in the last 12 s)" in lines[-1] and "(7 not sent so far)" in lines[-1]
    assert ex.limit_violations == 8


def test_a_rollout_beyond_the_limits_takes_no_robot_time():
    ex = RobotExecution(_Task(), _settings())
    acts = ex.submit([("far", np.array([[9.0]]))], now=0.0)
    assert not any(isinstance(a, Executed) for a in acts) and isinstance(acts[-1], ShareDone)


def test_a_fault_during_the_start_delay_counts_the_reset_so_far():
    """Reset state at 1 s, start_delay 0.5 s, a fault at 1.2 s: 0.2 s of reset, no movement."""
    s = RobotSession(np.zeros(2), TIMES, _settings(start_delay=0.5))
    s.on_joint_state(JointSample(10**9, np.zeros(2), np.zeros(2)), 0.0)
    s.start(*_plan(), now=0.0)
    _reset(s, 10**9, 0.0)
    _feed(s, 1_010_000_000, 20, 0.0)  # 1.01 … 1.20 s: waiting for the start
    (fault,) = s.fail("the command could not be given")
    assert fault.time.reset == pytest.approx(0.2, abs=1e-12) and fault.time.movement == 0.0

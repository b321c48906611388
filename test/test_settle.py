"""The settle phase of a measured movement, on-time starts and goals that complete (pure: the simulator
and the robot session, time passed in, no DDS).

A lagging arm (position servos, test/arm_models.py): a plan that "arrives" only by being in motion at T
(its end beyond the goal, the lagging arm passing the goal at T) is cheaper than a plan that arrives when
the cost stops at T, and dearer once the terminal terms are those of the settled state."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from arm_models import vertical_arm, write

from dmp_executor.joint_limits import JointLimits
from dmp_executor.measured_motion import (
    executed_with_settle,
    measured_rollout,
    measured_settle,
    settled_cost,
)
from dmp_executor.robot_execution import (
    Fault,
    JointSample,
    Measured,
    RobotSession,
    RobotSettings,
)
from dmp_executor.weighted_terms import WeightedTerms
from sim_robot.simulator import ArmSimulator, TrajectoryCommand

TASK = ("shoulder", "elbow")
START, GOAL = np.zeros(2), np.array([0.5, -0.4])
TIMES = 0.01 * np.arange(1, 101)  # T = 1 s, N = 100


def _min_jerk(q0, q1, duration, times):
    s = np.clip(times / duration, 0.0, 1.0)[:, None]
    d = np.asarray(q1, dtype=float) - q0
    pos = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    acc = d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return pos, vel, acc


def _settings(**kw) -> RobotSettings:
    return RobotSettings(**{"joint_states_topic": "joint_states", "reset_timeout": 5.0, **kw})


def _execute(sim: ArmSimulator, plan, settings: RobotSettings, lead_ns: int = 0):
    """One rollout of ``plan`` through a RobotSession on the simulated arm (joint states at 100 Hz, an exact
    reset); the trajectory reaches the arm ``lead_ns`` of its clock after its stamp.  The session's last actions."""
    session = RobotSession(START, TIMES, settings)
    cols = [sim.joint_names.index(n) for n in TASK]
    every = int(round(0.01 / sim.h))

    def state():
        return JointSample(sim.time_ns, sim.positions[cols], sim.velocities[cols])

    session.start(*plan, now=0.0)
    sim.reset(np.zeros(len(sim.joint_names)))
    session.on_joint_state(state(), 0.0)
    (send,) = session.on_reset_reply(True, "at rest", 0.0)
    pending = (send, sim.time_ns + lead_ns)
    for _ in range(1000):
        if pending is not None and sim.time_ns >= pending[1]:
            a = pending[0]
            sim.command(
                TrajectoryCommand(TASK, a.times, a.positions, a.velocities, a.accelerations), a.stamp_ns // sim.h_ns
            )
            pending = None
        sim.advance(every)
        acts = session.on_joint_state(state(), 0.0)
        if acts:
            return acts
    raise AssertionError("no measurement")


@pytest.fixture(scope="module")
def servo_arm(tmp_path_factory):
    path = write(tmp_path_factory.mktemp("arm"), "servo.xml", vertical_arm("servo"))
    return ArmSimulator(str(path), joints=TASK)


def _cost():
    context = SimpleNamespace(n_dofs=2, times=TIMES, limits=JointLimits(2), fields={})
    params = {p.name: p.default for p in WeightedTerms.PARAMS}
    params.update(goal_weight=1e4, goal=GOAL.tolist(), acceleration_weight=1e-3, control_weight=0.0)
    return WeightedTerms(context, **params)


def test_a_plan_in_motion_at_t_no_longer_beats_one_that_arrives(servo_arm):
    cost, theta, settings = _cost(), np.zeros((1, 1)), _settings()
    arrive = _min_jerk(START, GOAL, 0.8, TIMES)

    def overshoot(extra):  # a slower movement to beyond the goal, cut at T: still moving then
        return _min_jerk(START, GOAL + extra * (GOAL - START), 1.3, TIMES)

    def at_t(extra):
        (m,) = _execute(servo_arm, overshoot(extra), settings)
        return m

    # the overshoot whose lagging motion passes the goal at T (bisection on the shoulder's position at T)
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        m = at_t(mid)
        lo, hi = (mid, hi) if m.rollouts.positions[0, -1, 0] < GOAL[0] else (lo, mid)
    fooling = at_t(0.5 * (lo + hi))
    (arriving,) = _execute(servo_arm, arrive, settings)
    assert isinstance(fooling, Measured) and isinstance(arriving, Measured)
    # the fooling plan's arm is in motion at T, the arriving one's at rest (within the tolerance)
    assert np.max(np.abs(fooling.rollouts.velocities[0, -1])) > 0.1
    assert fooling.settle.at_rest and fooling.settle.steps > 5
    old = {k: float(cost(m.rollouts, theta).sum()) for k, m in (("fooling", fooling), ("arriving", arriving))}
    new = {
        k: float(settled_cost(cost, m.rollouts, m.settle, theta, 1e3).sum())
        for k, m in (("fooling", fooling), ("arriving", arriving))
    }
    assert old["fooling"] < old["arriving"]  # measured until T only, the learner is fooled
    assert new["arriving"] < new["fooling"]  # measured until the arm rests, it is not
    # where the fooling plan's arm came to rest: beyond the goal, as far as it planned
    assert np.linalg.norm(fooling.settle.positions - GOAL) > 5 * np.linalg.norm(
        fooling.rollouts.positions[0, -1] - GOAL
    )
    # the recorded executed trajectory is the movement and its settle phase
    times, joined = executed_with_settle(fooling.rollouts, fooling.settle, TIMES)
    assert len(times) == 100 + fooling.settle.steps and joined.positions.shape == (1, len(times), 2)
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    # the movement's robot time runs to the settled state
    assert fooling.time.movement == pytest.approx(1.0 + fooling.settle.seconds, abs=1e-9)


def test_an_arm_at_rest_at_t_costs_the_same_bits_as_before():
    """Joint states on the step grid, at rest from T on: the settle phase is empty and the cost is
    cost(measured) bit for bit; the movement is measured at T + Δt as before."""
    session = RobotSession(START, TIMES, _settings())
    plan = _min_jerk(START, GOAL, 0.7, TIMES)
    session.start(*plan, now=0.0)
    session.on_joint_state(JointSample(0, START, np.zeros(2)), 0.0)
    (send,) = session.on_reset_reply(True, "ok", 0.0)
    t = 0.01 * np.arange(1, 102)
    pos, vel, _ = _min_jerk(START, GOAL, 0.7, t - 0.005)  # a lagging copy, at rest from 0.705 s
    acts = []
    for i in range(101):
        acts += session.on_joint_state(JointSample(int(round(t[i] * 1e9)), pos[i], vel[i]), 0.0)
    (m,) = acts
    assert m.settle.steps == 0 and m.settle.at_rest and m.settle.seconds == 0.0
    cost, theta = _cost(), np.zeros((1, 1))
    assert np.array_equal(settled_cost(cost, m.rollouts, m.settle, theta, 1e3), cost(m.rollouts, theta))
    assert m.time.movement == pytest.approx(1.01, abs=1e-12)


def test_an_arm_not_at_rest_by_settle_time_is_costed_where_it_was():
    """An arm oscillating after T: the settle phase ends at T + settle_time (not at rest: a cost, not a
    fault: executing the same deterministic plan again would not make it rest), the state then is the
    settled one, every whole step up to it is costed."""
    session = RobotSession(START, TIMES, _settings(settle_time=0.3))
    session.start(*_min_jerk(START, GOAL, 1.0, TIMES), now=0.0)
    session.on_joint_state(JointSample(0, START, np.zeros(2)), 0.0)
    session.on_reset_reply(True, "ok", 0.0)
    acts = []
    for i in range(1, 200):
        t = 0.01 * i
        pos, vel, _ = _min_jerk(START, GOAL, 1.0, np.array([t]))
        after = t > 1.0 - 1e-9
        wobble = 0.05 * np.sin(20 * (t - 1.0)) if after else 0.0
        dwob = 1.0 * np.cos(20 * (t - 1.0)) if after else 0.0
        acts += session.on_joint_state(JointSample(int(round(t * 1e9)), pos[0] + wobble, vel[0] + dwob), 0.0)
        if acts:
            break
    (m,) = acts
    assert not m.settle.at_rest and m.settle.seconds == pytest.approx(0.3, abs=1e-9) and m.settle.steps == 30
    assert i == 130


def test_a_late_trajectory_is_a_fault_and_an_on_time_one_is_not(servo_arm):
    """The trajectory reaching the arm 0.3 s after its stamp (the controller joins it mid-way): a fault, no
    measurement.  The plan leaves the start by position_tolerance (0.01 rad) at t_p = 0.11 s: an arm still
    at rest at the start a step after that is late (here 0.13 s late); a lagging arm on time (the servos
    lag two steps in velocity) and a start a little late, that joins the plan where it has moved less
    than the tolerance, are measured."""
    plan = _min_jerk(START, GOAL, 0.8, TIMES)
    moved = np.max(np.abs(plan[0]), axis=1) > 0.01
    assert TIMES[np.argmax(moved)] == pytest.approx(0.11)
    for lead in (300_000_000, 130_000_000):
        (fault,) = _execute(servo_arm, plan, _settings(), lead_ns=lead)
        assert isinstance(fault, Fault) and "started late" in fault.reason
        assert fault.time.movement == pytest.approx(0.13, abs=1e-9)  # detected at t_p + Δt + one sample
    for lead in (0, 50_000_000):
        (m,) = _execute(servo_arm, plan, _settings(), lead_ns=lead)
        assert isinstance(m, Measured)


def test_a_plan_that_does_not_move_is_not_late():
    session = RobotSession(START, TIMES, _settings())
    still = np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2))
    session.start(*still, now=0.0)
    session.on_joint_state(JointSample(0, START, np.zeros(2)), 0.0)
    session.on_reset_reply(True, "ok", 0.0)
    acts = []
    for i in range(1, 102):
        acts += session.on_joint_state(JointSample(i * 10_000_000, START, np.zeros(2)), 0.0)
    assert isinstance(acts[-1], Measured)


def test_settle_resampling_in_closed_form():
    """Samples on the grid: the settle steps are the samples after T, accelerations central differences
    (backward at the last step)."""
    t = 0.01 * np.arange(0, 131)
    q = np.stack([np.sin(t), t**2], axis=-1)
    v = np.stack([np.cos(t), 2 * t], axis=-1)
    stamps = np.rint(t * 1e9).astype(np.int64)
    s = measured_settle(stamps, q, v, 0, TIMES, 125, True)
    assert s.steps == 25 and s.seconds == pytest.approx(0.25)
    np.testing.assert_array_equal(s.rollouts.positions[0], q[101:126])
    np.testing.assert_array_equal(s.positions, q[125])
    np.testing.assert_allclose(s.rollouts.accelerations[0, :-1], (v[102:126] - v[100:124]) / 0.02)
    np.testing.assert_allclose(s.rollouts.accelerations[0, -1], (v[125] - v[124]) / 0.01)
    m = measured_rollout(stamps[:102], q[:102], v[:102], 0, TIMES)
    np.testing.assert_array_equal(m.positions[0], q[1:101])


# -- goals that complete ------------------------------------------------------------------------------
ARM7 = tuple(f"joint_{j}" for j in range(1, 8))
START7 = np.array([-0.6, 0.9, 0.4, 1.6, 0.4, 0.5, 0.4])
GOAL7 = np.array([0.6, 1.4, -0.4, 1.0, -0.4, 1.0, -0.4])


def test_a_weak_arm_comes_to_rest_long_after_t_and_a_finite_goal_time_ends_its_goal(tmp_path):
    """The cause of "the controller gave no result": not the puck's joints (the controller drives and the
    goal judges the arm's seven), but an arm whose saturated motors leave it far behind at T and creeping
    to rest for seconds, under a goal without a time limit (the controller's default).  The executor's
    default goal_time_tolerance (2 s) ends the goal with GOAL_TOLERANCE_VIOLATED 2 s after T."""
    from arm_models import weak_arm_7dof

    from dmp_executor.executor_params import ROBOT_EXECUTOR_PARAMS
    from sim_robot.trajectory_goal import GoalTracker, goal_tolerances

    sim = ArmSimulator(str(write(tmp_path, "weak7.xml", weak_arm_7dof())), joints=ARM7)
    assert "puck_x" in sim.joint_names and sim.controlled_names == ARM7 and sim.driven_names == ARM7
    pos, vel, acc = _min_jerk(START7, GOAL7, 1.0, TIMES)
    goal_time = ROBOT_EXECUTOR_PARAMS["goal_time_tolerance"].default
    assert goal_time == 2.0
    outcomes = {}
    for limit in (0.0, goal_time):
        sim.reset(np.concatenate([START7, np.zeros(2)]))
        start, end = sim.command(TrajectoryCommand(ARM7, TIMES, pos, vel, acc))
        tracker = GoalTracker(ARM7, goal_tolerances(ARM7, [], [], limit), start, end, sim.h, pos[-1])
        moving_at_t = None
        while sim.step < end + int(round(3.0 / sim.h)):
            sim.advance(1)
            q_r, v_r = sim.reference(sim.step)
            out = tracker.check(sim.step, (q_r, v_r), (sim.positions[:7], sim.velocities[:7]))
            if sim.step == end:
                moving_at_t = float(np.max(np.abs(sim.velocities[:7])))
            if out is not None:
                break
        outcomes[limit] = (out, (sim.step - end) * sim.h, moving_at_t)
    out, after, moving = outcomes[0.0]
    assert out is None and moving > 0.5  # 3 s after T still not at rest: without a time limit, no result
    out, after, _ = outcomes[goal_time]
    assert out.code == "GOAL_TOLERANCE_VIOLATED" and after == pytest.approx(goal_time, abs=2 * sim.h)


def test_goal_tolerance_violated_after_the_movement_is_a_cost_path_violated_a_fault():
    settings = _settings(action=True, velocity_tolerance=0.01, settle_time=0.2, goal_time=0.2, reset_timeout=10.0)
    plan = _min_jerk(START, GOAL, 1.0, TIMES)

    def moved(session):
        session.start(*plan, now=0.0)
        session.on_joint_state(JointSample(0, START, np.zeros(2)), 0.0)
        (send,) = session.on_reset_reply(True, "ok", 0.0)
        for i in range(1, 130):  # creeping: never at rest
            t = np.array([0.01 * i])
            q, v, _ = _min_jerk(START, GOAL, 1.0, t)
            assert session.on_joint_state(JointSample(i * 10_000_000, q[0], v[0] + 0.05), 0.0) == [] or i >= 120
        return send

    s = RobotSession(START, TIMES, settings)
    send = moved(s)
    assert s.busy  # measured up to T + settle_time, waiting for the controller
    text = "GOAL_TOLERANCE_VIOLATED (-5): Aborted due to goal tolerance violation"
    (m,) = s.on_goal_result(send.goal, True, False, text, 1.0, code="GOAL_TOLERANCE_VIOLATED")
    assert isinstance(m, Measured) and not m.settle.at_rest and "measured as it is" in m.note
    s = RobotSession(START, TIMES, settings)
    send = moved(s)
    (f,) = s.on_goal_result(
        send.goal, True, False, "PATH_TOLERANCE_VIOLATED (-4): x", 1.0, code="PATH_TOLERANCE_VIOLATED"
    )
    assert isinstance(f, Fault) and "aborted the movement" in f.reason
    # no result at all: a fault once the wait, max(reset_timeout, goal_time + joint_state_timeout), is over
    s = RobotSession(START, TIMES, _settings(action=True, settle_time=0.2, goal_time=30.0, joint_state_timeout=1.0))
    moved(s)
    assert s.tick(20.0) == []
    (f,) = s.tick(31.5)
    assert isinstance(f, Fault) and "no result within 31 s" in f.reason


def test_a_late_start_on_synthetic_joint_states():
    """The arm at rest at the start until 0.3 s, then where the plan is (the controller joined mid-way):
    a fault at the first state a step after the plan left the start; the same states without the wait
    are measured."""
    plan = _min_jerk(START, GOAL, 1.0, TIMES)
    t = 0.01 * np.arange(1, 102)
    pos, vel, _ = _min_jerk(START, GOAL, 1.0, t)
    onset = TIMES[np.argmax(np.max(np.abs(plan[0]), axis=1) > 0.01)]
    for late in (0.3, 0.0):
        s = RobotSession(START, TIMES, _settings())
        s.start(*plan, now=0.0)
        s.on_joint_state(JointSample(0, START, np.zeros(2)), 0.0)
        s.on_reset_reply(True, "ok", 0.0)
        acts = []
        for i in range(101):
            waiting = t[i] < late
            q, v = (START, np.zeros(2)) if waiting else (pos[i], vel[i])
            acts += s.on_joint_state(JointSample(int(round(t[i] * 1e9)), q, v), 0.0)
            if acts:
                break
        (a,) = acts
        if late:
            assert isinstance(a, Fault) and "started late" in a.reason
            assert t[i] == pytest.approx(onset + 0.02)  # the first state more than a step after t_p
        else:
            assert isinstance(a, Measured)

"""Every joint bound at, just inside and just outside its value, from the definitions:

* a movement is within the limits when every sample has position_min ≤ q ≤ position_max,
  |q̇| ≤ velocity_max and |q̈| ≤ acceleration_max (a value on the bound is inside);
  ``JointLimits.violations`` flags exactly the movements that are not (what the robot executor
  checks before it sends a rollout: one flagged is never sent);
* a task's limits need position_min < position_max and velocity_max, acceleration_max > 0;
* the limit cost terms h(v; lo, hi) = max(0, v − hi)² + max(0, lo − v)² are zero on and inside the
  (margin-shrunk) box and δ² at a distance δ beyond it; the paper's amplitude cost (eq. 2) penalises
  a plain step only beyond [q_min, q_max];
* the robot session: at the start within ``position_tolerance`` / ``velocity_tolerance`` (on the
  tolerance counts), the timeouts fire only after their time; and the reset trajectory it sends
  stays inside the task's limits;
* one floating-point step (``np.nextafter``) either side of every bound, and the robot model's limits
  (robot_model/description.py): the task's bound is the tighter of its own and the model's (at the
  model's value: that value), position_min at the model's position_max leaves no room, a start or
  goal on the model's range is taken and one step beyond it refused, a URDF's joint speed limit of
  0 is none.
"""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest
from core_helpers import TASK_PARAMS

from dmp_executor.amplitude_cost import AmplitudeCost
from dmp_executor.cost_terms import box_hinge, magnitude_hinge
from dmp_executor.joint_limits import JointLimits
from dmp_executor.reset_trajectory import reset_trajectory
from dmp_executor.rhythmic_dmp import RhythmicDmp
from dmp_executor.robot_execution import JointSample, Measured, RobotSession, RobotSettings, Send
from dmp_executor.task import Task, TaskError
from dmp_executor.transformation_system import Rollouts

LO, HI = np.array([-1.0, -2.0]), np.array([1.5, 0.5])
VMAX, AMAX = np.array([3.0, 2.0]), np.array([10.0, 40.0])
EPS = 1e-9  # "just": far above rounding at these magnitudes, far below any real tolerance
K, N = 1, 6


def _limits() -> JointLimits:
    return JointLimits.from_fields(
        2, {"position_min": LO, "position_max": HI, "velocity_max": VMAX, "acceleration_max": AMAX}
    )


def _inside() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A motion well inside every bound."""
    q = np.tile(0.5 * (LO + HI), (K, N, 1))
    return q, np.zeros((K, N, 2)), np.zeros((K, N, 2))


# (which array, the bound's value per DOF, the side): every bound of every DOF, both signs of |·|
BOUNDS = [
    (0, LO, -1, "position_min"),
    (0, HI, +1, "position_max"),
    (1, VMAX, +1, "velocity_max"),
    (1, -VMAX, -1, "velocity_max (−)"),
    (2, AMAX, +1, "acceleration_max"),
    (2, -AMAX, -1, "acceleration_max (−)"),
]


@pytest.mark.parametrize("which, bound, side, name", BOUNDS, ids=[b[3] for b in BOUNDS])
@pytest.mark.parametrize("dof", [0, 1])
@pytest.mark.parametrize("step", [0, N - 1])
def test_violations_at_inside_and_outside_every_bound(which, bound, side, name, dof, step):
    lim = _limits()
    for offset, flagged in ((0.0, False), (-EPS, False), (+EPS, True)):  # at, inside, outside
        arrays = list(_inside())
        value = bound[dof] + side * offset * max(1.0, abs(bound[dof]))
        arrays[which][0, step, dof] = value
        got = lim.violations(*arrays)
        assert got.tolist() == [flagged], f"{name} of DOF {dof} at {value!r} (bound {bound[dof]!r})"


def test_violations_judge_each_movement_on_its_own():
    lim = _limits()
    q, v, a = (np.repeat(x, 3, axis=0) for x in _inside())
    q[0, 2, 0] = LO[0]  # on the lower bound: inside
    q[1, 2, 0] = LO[0] - EPS  # just below: outside
    v[2, 4, 1] = VMAX[1]  # on the speed limit: inside
    assert lim.violations(q, v, a).tolist() == [False, True, False]


@pytest.mark.parametrize(
    "fields, refused",
    [
        ({"position_min": [0.0, 0.0], "position_max": [0.0, 1.0]}, "position_min"),  # min = max: no room
        ({"position_min": [0.0, 0.0], "position_max": [EPS, 1.0]}, None),  # just above
        ({"position_min": [0.0, 0.0], "position_max": [-EPS, 1.0]}, "position_min"),  # just below
        ({"velocity_max": [0.0, 1.0]}, "velocity_max"),
        ({"velocity_max": [EPS, 1.0]}, None),
        ({"velocity_max": [-EPS, 1.0]}, "velocity_max"),
        ({"acceleration_max": [1.0, 0.0]}, "acceleration_max"),
        ({"acceleration_max": [1.0, EPS]}, None),
        ({"acceleration_max": [1.0, -EPS]}, "acceleration_max"),
        ({"position_max": [1.0, float("nan")]}, "position_max"),
    ],
)
def test_a_tasks_limits_at_the_edges_of_what_is_allowed(fields, refused):
    params = {**TASK_PARAMS["discrete_2d"], **{f"task.{k}": v for k, v in fields.items()}}
    if refused is None:
        lim = Task.from_params(params).limits
        for k, v in fields.items():
            np.testing.assert_array_equal(getattr(lim, k), v)
    else:
        with pytest.raises(TaskError, match=f"task.{refused}"):
            Task.from_params(params)


# -- the limit cost terms --------------------------------------------------------------------------
@pytest.mark.parametrize("margin", [0.0, 0.25])
def test_box_hinge_at_inside_and_outside_either_side(margin):
    lo, hi = np.array([-1.0]), np.array([2.0])
    d = 1e-3
    for edge, out_dir in ((lo[0] + margin, -1.0), (hi[0] - margin, +1.0)):
        v = np.array([edge, edge - out_dir * d, edge + out_dir * d]).reshape(1, 3, 1)
        got = box_hinge(v, lo, hi, margin)[0]
        assert got[0] == 0.0 and got[1] == 0.0  # at and inside
        assert got[2] == pytest.approx(d * d, rel=1e-9)  # δ beyond: δ²


@pytest.mark.parametrize("margin", [0.0, 0.5])
def test_magnitude_hinge_at_inside_and_outside_both_signs(margin):
    bound, d = np.array([3.0]), 1e-3
    edge = 3.0 - margin
    v = np.array([edge, -edge, edge - d, -edge + d, edge + d, -edge - d]).reshape(1, 6, 1)
    got = magnitude_hinge(v, bound, margin)[0]
    np.testing.assert_array_equal(got[:4], 0.0)
    np.testing.assert_allclose(got[4:], d * d, rtol=1e-9)


def _terms_task(**weights) -> Task:
    p = {k: v for k, v in TASK_PARAMS["discrete_2d"].items() if k not in ("task.via_point", "task.via_time")}
    p["task.cost"] = "terms"
    p.update({"task.cost_params.acceleration_weight": 0.0, "task.cost_params.control_weight": 0.0})
    p.update({f"task.cost_params.{k}": v for k, v in weights.items()})
    p.update(
        {
            "task.position_min": LO.tolist(),
            "task.position_max": HI.tolist(),
            "task.velocity_max": VMAX.tolist(),
            "task.acceleration_max": AMAX.tolist(),
        }
    )
    return Task.from_params(p)


@pytest.mark.parametrize("which, bound, side, name", BOUNDS, ids=[b[3] for b in BOUNDS])
def test_the_terms_costs_limit_terms_at_inside_and_outside_every_bound(which, bound, side, name):
    w = 1e4
    weight = ("position", "velocity", "acceleration")[which] + "_limit_weight"
    task = _terms_task(**{weight: w})
    theta = np.zeros((K, task.n_params))
    d = 1e-3
    for dof in (0, 1):
        for offset, want in ((0.0, 0.0), (-d, 0.0), (+d, w * d * d)):
            arrays = list(_inside())
            arrays[which][0, 2, dof] = bound[dof] + side * offset
            cost = task.cost(Rollouts(*arrays), theta)
            assert cost[0, 2] == pytest.approx(want, rel=1e-6, abs=0.0), (name, dof, offset)
            assert np.all(np.delete(cost[0], 2) == 0.0)


def test_the_terms_costs_report_of_a_position_excursion_on_either_side():
    task = _terms_task(position_limit_weight=1.0)
    for dof in (0, 1):
        for bound, side in ((LO, -1.0), (HI, +1.0)):
            for offset, want in ((0.0, 0.0), (-1e-3, 0.0), (1e-3, 1e-3)):
                q = _inside()[0][0]
                q[3, dof] = bound[dof] + side * offset
                got = task.constraint_report(q)["limit_violation"]
                assert got == pytest.approx(want, abs=1e-12), (dof, bound[dof], offset)


def test_the_amplitude_costs_limits_at_inside_and_outside_on_a_plain_step():
    """Eq. (2) at a step that is neither phase 0 nor π: no penalty on or inside [q_min, q_max],
    (q − q_lim)² beyond (times the penalty weight); both DOFs, both sides."""
    dmp = RhythmicDmp(goal=[0.0, 2.0])
    cost = AmplitudeCost(baseline=[0.0, 2.0], amplitude=[1.0, 0.4], phases=dmp.phase(dmp.times), penalty=1.0)
    plain = sorted(set(range(dmp.n_steps)) - set(cost.max_steps) - set(cost.min_steps))[5]
    d = 1e-3
    for dof in (0, 1):
        for limit, side in ((cost.q_min, -1.0), (cost.q_max, +1.0)):
            for offset, want in ((0.0, 0.0), (-d, 0.0), (+d, d * d)):
                q = np.tile([0.0, 2.0], (1, dmp.n_steps, 1))
                q[0, plain, dof] = limit[dof] + side * offset
                got = cost.penalties(q)[0, plain]
                assert got == pytest.approx(want, rel=1e-6, abs=1e-18), (dof, limit[dof], offset)
                assert cost.limit_violation(q)[0] == pytest.approx(max(offset, 0.0), abs=1e-12)


# -- the robot session -------------------------------------------------------------------------------
TIMES = 0.01 * np.arange(1, 11)


def _settings(**kw) -> RobotSettings:
    base = dict(joint_states_topic="js", joint_state_timeout=1.0, reset_timeout=5.0, exact_reset=False)
    base.update(kw)
    return RobotSettings(**base)


def _plan():
    return np.zeros((10, 2)), np.zeros((10, 2)), np.zeros((10, 2))


@pytest.mark.parametrize("what", ["position", "velocity"])
def test_the_start_is_reached_on_the_tolerance_not_beyond(what):
    tol = {"position": 0.01, "velocity": 0.02}[what]  # different, so that each is judged by its own
    for offset, reached in ((0.0, True), (-1e-6, True), (+1e-6, False)):
        s = RobotSession(np.zeros(2), TIMES, _settings(position_tolerance=0.01, velocity_tolerance=0.02))
        s.start(*_plan(), now=0.0)  # a reset trajectory from where the robot is (no state yet: the start)
        q, v = np.zeros(2), np.zeros(2)
        (q if what == "position" else v)[1] = -(tol + offset)  # on the other side too: |·|
        acts = s.on_joint_state(JointSample(10**7, q, v), now=0.1)
        moved = [a for a in acts if isinstance(a, Send) and not a.reset]
        assert bool(moved) == reached, (what, offset)


def test_the_joint_state_timeout_fires_after_its_time_not_before():
    s = RobotSession(np.zeros(2), TIMES, _settings(joint_state_timeout=1.0))
    s.start(*_plan(), now=0.0)
    s.on_joint_state(JointSample(10**7, np.ones(2), np.zeros(2)), now=2.0)  # not at the start
    assert s.tick(2.0 + 1.0 - 1e-6) == [] and s.busy
    (fault,) = s.tick(2.0 + 1.0 + 1e-6)
    assert "no JointState on js" in fault.reason and not s.busy


def test_the_reset_timeout_fires_after_its_time_not_before():
    s = RobotSession(np.zeros(2), TIMES, _settings(reset_timeout=3.0, joint_state_timeout=100.0))
    s.on_joint_state(JointSample(0, np.ones(2), np.zeros(2)), now=0.0)
    (send,) = s.start(*_plan(), now=0.0)
    deadline = 3.0 + float(send.times[-1])  # the reset's own duration, then the timeout
    s.on_joint_state(JointSample(10**7, np.ones(2), np.zeros(2)), now=deadline - 1.0)
    assert s.tick(deadline - 1e-6) == [] and s.busy
    (fault,) = s.tick(deadline + 1e-6)
    assert "did not reach the start" in fault.reason


def test_the_movement_is_measured_once_a_state_lies_a_step_past_its_end_not_before():
    s = RobotSession(np.zeros(2), TIMES, _settings(exact_reset=True))
    s.start(*_plan(), now=0.0)
    assert s.on_reset_reply(True, "at rest", now=0.0) == []
    # the movement starts on the stamp of the first joint state at rest at the start after the reset
    (send,) = s.on_joint_state(JointSample(1_000_000_000, np.zeros(2), np.zeros(2)), now=0.0)
    assert isinstance(send, Send) and not send.reset and send.stamp_ns == 1_000_000_000
    step = 10_000_000
    end = 1_000_000_000 + int(round((TIMES[-1] + TIMES[0]) * 1e9))  # one step past the last step time
    for stamp in range(1_000_000_000 + step, end, step):  # up to one step before that
        assert s.on_joint_state(JointSample(stamp, np.zeros(2), np.zeros(2)), now=0.1) == []
    assert s.busy
    (m,) = s.on_joint_state(JointSample(end, np.zeros(2), np.zeros(2)), now=0.2)
    assert isinstance(m, Measured) and m.rollouts.positions.shape == (1, 10, 2)


def _reset_sends(q_from, start, limits: JointLimits, **settings):
    s = RobotSession(
        np.asarray(start, dtype=float),
        TIMES,
        _settings(**settings),
        velocity_max=limits.velocity_max,
        acceleration_max=limits.acceleration_max,
    )
    s.on_joint_state(JointSample(0, np.asarray(q_from, dtype=float), np.zeros(2)), now=0.0)
    (send,) = s.start(*_plan(), now=0.0)
    assert send.reset
    return send


@pytest.mark.parametrize(
    "q_from",
    [
        [0.0, 0.0],  # already there
        [LO[0], HI[1]],  # from a corner of the box
        [HI[0], LO[1]],
        [0.05, -0.05],  # a short move: the minimum duration decides
        [0.3, 0.0],
    ],
)
def test_the_reset_trajectory_sent_stays_inside_the_tasks_limits(q_from):
    """The reset is sent to the robot too: from anywhere inside the box to a start inside it, every
    point of it is within every one of the task's limits."""
    lim = JointLimits.from_fields(
        2, {"position_min": LO, "position_max": HI, "velocity_max": [0.4, 0.3], "acceleration_max": [1.0, 0.5]}
    )
    send = _reset_sends(q_from, [0.0, 0.0], lim, reset_velocity=0.5)
    pos, vel, acc = send.positions[None], send.velocities[None], send.accelerations[None]
    assert not lim.violations(pos, vel, acc)[0], (
        f"reset beyond the limits: max |q̇| {np.abs(vel).max(axis=(0, 1))}, max |q̈| {np.abs(acc).max(axis=(0, 1))}"
    )
    np.testing.assert_array_equal(send.positions[-1], [0.0, 0.0])


def test_the_reset_trajectory_peak_acceleration_is_at_most_its_bound_and_reaches_it():
    """(10/√3)·|Δq|/T_r² with T_r from the acceleration bound (a short move, a low bound): the joint
    that decides reaches its bound (up to the sampling), no joint exceeds it."""
    amax = np.array([0.5, 4.0])
    times, pos, vel, acc = reset_trajectory(
        [0.0, 0.0], [0.2, 0.2], 10.0, acceleration_max=amax, min_duration=0.01, dt=0.0005
    )
    peak = np.abs(acc).max(axis=0)
    assert np.all(peak <= amax * (1 + 1e-12))
    assert peak[0] == pytest.approx(amax[0], rel=1e-4)
    np.testing.assert_array_equal(pos[-1], [0.2, 0.2])
    with pytest.raises(ValueError, match="acceleration_max must be > 0"):
        reset_trajectory([0.0, 0.0], [0.2, 0.2], 1.0, acceleration_max=[1.0, 0.0])


def test_the_reset_trajectory_peak_speed_is_at_most_its_bound_and_reaches_it():
    """1.875·|Δq|/T_r with T_r from the bound: the fastest joint reaches its bound (up to the sampling),
    no joint exceeds it."""
    vmax = np.array([0.5, 2.0])
    times, pos, vel, acc = reset_trajectory([0.0, 0.0], [2.0, 0.1], vmax, min_duration=0.1, dt=0.001)
    peak = np.abs(vel).max(axis=0)
    assert np.all(peak <= vmax * (1 + 1e-12))
    assert peak[0] == pytest.approx(vmax[0], rel=1e-5)


@pytest.mark.parametrize("field", ["position_min", "position_max", "velocity_max", "acceleration_max"])
def test_a_planned_rollout_on_a_bound_is_sent_just_beyond_it_is_not(field):
    """The robot executor's check before it sends a rollout: the task's planned motion (its DMP's
    positions, velocities, accelerations at the N steps) against the task's limits.  A bound at the
    motion's own extreme lets it through; a bound a hair inside the extreme stops it."""
    task = H.cached_task("discrete_2d")
    theta = np.random.default_rng(4).normal(0.0, 30.0, (1, task.n_params))
    planned, _ = task.evaluate(theta)
    q, v, a = planned.positions[0], planned.velocities[0], planned.accelerations[0]
    extreme = {
        "position_min": q.min(axis=0),
        "position_max": q.max(axis=0),
        "velocity_max": np.abs(v).max(axis=0),
        "acceleration_max": np.abs(a).max(axis=0),
    }[field]
    inward = 1.0 if field == "position_min" else -1.0  # which way a tighter bound moves
    loose = {"position_min": q.min(axis=0) - 1.0, "position_max": q.max(axis=0) + 1.0}
    for tighten, flagged in ((0.0, False), (1e-9, True)):
        bound = extreme + inward * tighten * np.maximum(1.0, np.abs(extreme))
        fields = {**{k: v.tolist() for k, v in loose.items()}, field: bound.tolist()}
        limits = JointLimits.from_fields(len(task.joint_names), fields)  # what task.limits is, from these fields
        got = limits.violations(planned.positions, planned.velocities, planned.accelerations)
        assert got.tolist() == [flagged], (field, tighten)


# -- the measured motion: coverage and exact hits at their tolerance ------------------------------------
def _grid_samples(start_ns, n=10, dt_ns=10_000_000):
    """Samples on the grid 0, t_1 … t_N, t_N + Δt of a motion q = t, q̇ = 1 (2 joints), each (M,)/(M, J)."""
    stamps = start_ns + dt_ns * np.arange(n + 2)
    t = (stamps - start_ns) / 1e9
    q = np.stack([t, 2 * t], axis=1)
    return stamps, q, np.tile([1.0, 2.0], (n + 2, 1))


@pytest.mark.parametrize("end", ["first", "last"])
def test_the_samples_must_cover_the_movement_to_within_exact_ns(end):
    from dmp_executor.measured_motion import EXACT_NS, MeasurementError, measured_rollout

    start = 5_000_000_000
    for shift, ok in ((0, True), (EXACT_NS, True), (EXACT_NS + 1, False)):
        stamps, q, v = _grid_samples(start)
        if end == "first":
            stamps[0] += shift  # the first sample later than the start
        else:
            stamps[-1] -= shift  # the last sample earlier than a step past the end
        if ok:
            assert measured_rollout(stamps, q, v, start, TIMES).positions.shape == (1, 10, 2)
        else:
            with pytest.raises(MeasurementError, match="joint_states cover"):
                measured_rollout(stamps, q, v, start, TIMES)


def test_a_sample_within_exact_ns_of_a_step_time_is_taken_as_it_is_one_beyond_is_interpolated():
    from dmp_executor.measured_motion import EXACT_NS, measured_rollout

    start = 5_000_000_000
    for shift, exact in ((EXACT_NS, True), (-EXACT_NS, True), (EXACT_NS + 1, False)):
        stamps, q, v = _grid_samples(start)
        stamps[4] += shift  # the sample of step t_4 (index 3 of the N steps), off the grid
        q[4] += 0.5  # and off the motion, fast there, so that interpolating would not give it
        v[4] += 1000.0
        out = measured_rollout(stamps, q, v, start, TIMES).positions[0, 3]
        if exact:
            np.testing.assert_array_equal(out, q[4])
        else:
            assert np.all(np.abs(out - q[4]) > 1e-4)  # ≈ 1001 ns · 1000


# -- one floating-point step either side (np.nextafter) ---------------------------------------------------
def _out(x: float, side: float) -> float:
    """One step from x: outwards (side +1: up, −1: down)."""
    return float(np.nextafter(x, side * np.inf))


@pytest.mark.parametrize("which, bound, side, name", BOUNDS, ids=[b[3] for b in BOUNDS])
def test_violations_one_floating_point_step_either_side_of_every_bound(which, bound, side, name):
    lim = _limits()
    for dof in (0, 1):
        b = float(bound[dof])
        for value, flagged in ((b, False), (_out(b, -side), False), (_out(b, side), True)):
            arrays = list(_inside())
            arrays[which][0, 3, dof] = value
            assert lim.violations(*arrays).tolist() == [flagged], (name, dof, value)


def test_a_tasks_position_box_needs_min_below_max_by_one_step_at_least():
    for hi, ok in ((1.0, False), (_out(1.0, +1), True), (_out(1.0, -1), False)):
        fields = {"position_min": [1.0, 0.0], "position_max": [hi, 1.0]}
        if ok:
            assert JointLimits.from_fields(2, fields).position_max[0] == hi
        else:
            with pytest.raises(ValueError, match="position_min must be below"):
                JointLimits.from_fields(2, fields)


# -- the robot model's limits: the task narrows them, never widens (JointLimits.within, description.py) ---------
MODEL_LO, MODEL_HI = np.array([-2.5, -2.6]), np.array([2.5, 2.6])  # test/arm_models.vertical_arm: shoulder, elbow
MODEL_V = np.array([3.0, 4.0])  # vertical_urdf's <limit velocity>


@pytest.mark.parametrize("field", ["position_min", "position_max", "velocity_max"])
def test_a_tasks_bound_at_one_step_inside_and_outside_the_models_is_the_tighter(field):
    model = {"position_min": MODEL_LO, "position_max": MODEL_HI, "velocity_max": MODEL_V}[field]
    inward = +1.0 if field == "position_min" else -1.0
    for dof in (0, 1):
        m = float(model[dof])
        for value, want in ((m, m), (_out(m, inward), _out(m, inward)), (_out(m, -inward), m)):
            mine = model.copy()
            mine[dof] = value
            got = JointLimits.from_fields(2, {field: mine}).within(MODEL_LO, MODEL_HI, MODEL_V)
            assert getattr(got, field)[dof] == want, (field, dof, value)


def test_a_task_box_left_no_room_by_the_models_at_and_one_step_inside():
    """position_min at the model's position_max leaves no room; one step below it leaves [that, max]."""
    for dof in (0, 1):
        for lo, ok in ((MODEL_HI[dof], False), (_out(MODEL_HI[dof], -1), True)):
            mine = np.full(2, -1.0)
            mine[dof] = lo
            lim = JointLimits.from_fields(2, {"position_min": mine})
            if ok:
                got = lim.within(MODEL_LO, MODEL_HI)
                assert got.position_min[dof] == lo and got.position_max[dof] == MODEL_HI[dof]
            else:
                with pytest.raises(ValueError, match=r"no room"):
                    lim.within(MODEL_LO, MODEL_HI)


@pytest.mark.parametrize(
    "field, dof, bound, side", [("start", 0, -2.5, -1), ("goal", 1, 2.6, +1), ("start", 1, -2.6, -1)]
)
def test_a_start_or_goal_on_the_models_range_is_taken_one_step_beyond_is_refused(tmp_path, field, dof, bound, side):
    from arm_models import vertical_arm, write

    path = write(tmp_path, "arm.xml", vertical_arm("motor"))
    base = {
        "task.name": "reach",
        "task.kind": "discrete",
        "task.cost": "terms",
        "task.joint_names": ["shoulder", "elbow"],
        "task.start": [0.0, 0.0],
        "task.goal": [0.8, -1.0],
        "task.robot_model": str(path),
    }
    joint = ("shoulder", "elbow")[dof]
    for value, ok in ((bound, True), (_out(bound, -side), True), (_out(bound, side), False)):
        q = list(base[f"task.{field}"])
        q[dof] = value
        params = {**base, f"task.{field}": q}
        if ok:
            assert Task.from_params(params).params[field][dof] == value
        else:
            with pytest.raises(TaskError, match=rf"task\.{field} lies outside .* {joint} = "):
                Task.from_params(params)


def test_a_urdf_joint_speed_limit_of_zero_is_none_the_smallest_positive_one_is_a_limit():
    """description.py reads a URDF's <limit velocity> where it is > 0 (0: the URDF's "not stated")."""
    from arm_models import vertical_urdf

    from robot_model.description import load_description

    tiny = float(np.nextafter(0.0, 1.0))
    for text, want in (("0", np.inf), (repr(tiny), tiny), ("-1", np.inf), ("3.0", 3.0)):
        urdf = vertical_urdf().replace('velocity="3.0"', f'velocity="{text}"')
        d = load_description(text=urdf, joint_names=["shoulder", "elbow"])
        assert d.velocity_max.tolist() == [want, 4.0], text


@pytest.mark.parametrize("exact_rest", [True, False])
def test_the_reset_state_after_a_reset_service_at_its_tolerances_one_step_either_side(exact_rest):
    """After the reset service: at the start within position_tolerance (on it counts, one step beyond
    does not) and at rest: exactly (q̇ = 0; the smallest speed is not at rest) or, with
    reset_service_rest tolerance, within velocity_tolerance (on it counts)."""
    tq, tv = 0.01, 0.02
    tiny = float(np.nextafter(0.0, 1.0))
    cases = [
        ([tq, 0.0], [0.0, 0.0], True),
        ([0.0, -tq], [0.0, 0.0], True),
        ([_out(tq, +1), 0.0], [0.0, 0.0], False),
        ([0.0, _out(-tq, -1)], [0.0, 0.0], False),
        ([0.0, 0.0], [0.0, tiny], not exact_rest),
        ([0.0, 0.0], [-tv, 0.0], not exact_rest),
        ([0.0, 0.0], [0.0, _out(tv, +1)], False),
    ]
    for q, v, reached in cases:
        settings = _settings(exact_reset=True, exact_rest=exact_rest, position_tolerance=tq, velocity_tolerance=tv)
        s = RobotSession(np.zeros(2), TIMES, settings)
        s.start(*_plan(), now=0.0)
        assert s.on_reset_reply(True, "at rest", now=0.0) == []
        acts = s.on_joint_state(JointSample(10**7, np.array(q), np.array(v)), now=0.1)
        moved = [a for a in acts if isinstance(a, Send) and not a.reset]
        assert bool(moved) == reached, (q, v)


def test_the_robot_answers_exactly_as_long_as_no_joint_state_timeout_fires():
    """joint_state_timeout after the latest joint state the robot still answers (a fault then is
    executed again, not given up) and the timeout has not fired; one step later neither holds."""
    s = RobotSession(np.zeros(2), TIMES, _settings(joint_state_timeout=1.0))
    s.on_joint_state(JointSample(10**7, np.ones(2), np.zeros(2)), now=2.0)
    s.start(*_plan(), now=2.0)  # a reset trajectory: the robot must now move to the start
    assert s.answering(3.0) and s.tick(3.0) == []
    later = float(np.nextafter(3.0, 4.0))
    assert not s.answering(later)
    (fault,) = s.tick(later)
    assert "no JointState on js" in fault.reason

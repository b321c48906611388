"""The FollowJointTrajectory goal at its boundaries, as ros2_controllers' joint_trajectory_controller
defines them (tolerances.hpp ``check_state_tolerance_per_joint``, ``resolve_tolerance_source``;
joint_trajectory_controller.cpp ``update``) and sim_robot/trajectory_goal.py follows them, each at the
value and one step either side (``np.nextafter``; a time: one step of the grid, or one ns of a Duration):

* a joint is within a tolerance tol > 0 while |e| ≤ tol: at the value it is within, one step beyond it
  is not (either sign, position and velocity, path and goal); 0 is "not checked", the smallest
  positive value is checked;
* the last point's step: before the trajectory's last point the path tolerance is checked; from the
  step of its time on (the first step at or after it, the very one when it lies on the grid) the goal
  tolerance is, not the path tolerance, and success comes on that step, not one check later; the
  path tolerance is checked at the first check even when that is already past the end;
* ``goal_time_tolerance``: 0 is no limit (a goal not within its goal tolerance waits, however late);
  a positive one aborts with GOAL_TOLERANCE_VIOLATED at the first check more than that after the end,
  not at end + tolerance itself;
* a goal's tolerance values: > 0 its own, 0 the server's default, −1 none (what the controller reads as
  −1: within float32's epsilon of it).
"""

from __future__ import annotations

import numpy as np
import pytest

from pi2_msgs_py import cdr
from pi2_msgs_py import trajectory_action as ta
from sim_robot.trajectory_goal import GoalRejected, GoalTracker, JointToleranceSpec, check_goal, goal_tolerances

ARM = ("joint_x", "joint_y")
H = 0.002  # s per step: the package's arms' timestep
START, END = 100, 600  # the steps of the trajectory's start and of its last point (1 s)
FINAL = np.array([0.5, -0.25])
ZERO = np.zeros(2)


def up(x: float) -> float:
    return float(np.nextafter(x, np.inf))


def down(x: float) -> float:
    return float(np.nextafter(x, -np.inf))


def _tracker(path=0.0, goal=0.0, stopped=0.0, goal_time=0.0, *, final=FINAL) -> GoalTracker:
    """Every joint's path (position) and goal (position, stopped velocity) tolerance as given."""
    tol = goal_tolerances(
        ARM, [], [], goal_time, default_path=path, default_goal=goal, stopped_velocity=stopped, default_goal_time=0.0
    )
    return GoalTracker(ARM, tol, START, END, H, final)


def _at(tracker, step, q, v=ZERO, desired=(ZERO, ZERO)):
    return tracker.check(step, desired, (np.asarray(q, dtype=float), np.asarray(v, dtype=float)))


# -- tolerances at their values ---------------------------------------------------------------------------------
@pytest.mark.parametrize("tol", [0.05, 0.125, 1e-3])
@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_the_path_tolerance_at_its_value_is_within_one_step_beyond_aborts(tol, joint, sign):
    """Before the last point: desired 0, actual −e, so e = desired − actual is exactly the value."""
    for error, aborted in ((tol, False), (down(tol), False), (up(tol), True)):
        t = _tracker(path=tol)
        q = np.zeros(2)
        q[joint] = -sign * error
        assert float(0.0 - q[joint]) == sign * error  # the error is exactly what is meant
        out = _at(t, END - 1, q)
        if aborted:
            assert out.code == "PATH_TOLERANCE_VIOLATED" and f"joint {ARM[joint]} position" in out.text, out
        else:
            assert out is None, (error, out)


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_a_path_velocity_tolerance_at_its_value_is_within_one_step_beyond_aborts(sign):
    vtol = 0.2
    for error, aborted in ((vtol, False), (down(vtol), False), (up(vtol), True)):
        tol = goal_tolerances(ARM, [JointToleranceSpec("joint_y", 0.0, vtol)], [], 0.0)
        t = GoalTracker(ARM, tol, START, END, H, FINAL)
        out = _at(t, START + 1, ZERO, v=[0.0, -sign * error])
        assert (out is not None and out.code == "PATH_TOLERANCE_VIOLATED" and "joint_y velocity" in out.text) == (
            aborted
        ), (error, out)


@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_the_goal_tolerance_at_its_value_succeeds_one_step_beyond_does_not(joint, sign):
    """At the last point: final − actual exactly ±the value (final 0; and at the value from a final
    0.5 / −0.25, where 0.5 − 0.125 and −0.25 + 0.125 are exact)."""
    tol = 0.125
    for final, error, succeeded in (
        (FINAL, tol, True),
        (ZERO, tol, True),
        (ZERO, down(tol), True),
        (ZERO, up(tol), False),
    ):
        t = _tracker(goal=tol, final=final)
        q = final.copy()
        q[joint] = final[joint] - sign * error
        assert float(final[joint] - q[joint]) == sign * error  # the error is exactly what is meant
        out = _at(t, END, q)
        assert (out is not None and out.succeeded) == succeeded, (error, out)
        if not succeeded:
            assert out is None  # not within: waits (goal_time_tolerance 0), no abort


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_the_stopped_velocity_at_its_value_succeeds_one_step_beyond_does_not(sign):
    stopped = 0.01
    for speed, succeeded in ((stopped, True), (down(stopped), True), (up(stopped), False)):
        out = _at(_tracker(goal=0.1, stopped=stopped), END, FINAL, v=[sign * speed, 0.0])
        assert (out is not None and out.succeeded) == succeeded, (speed, out)


def test_a_zero_tolerance_is_not_checked_the_smallest_positive_one_is():
    big = np.array([5.0, -5.0])
    assert _at(_tracker(path=0.0), START + 1, big) is None  # 0: not checked, however far
    assert _at(_tracker(goal=0.0, stopped=0.0), END, big, v=big).succeeded
    tiny = up(0.0)
    out = _at(_tracker(path=tiny), START + 1, [1e-300, 0.0])
    assert out.code == "PATH_TOLERANCE_VIOLATED"
    assert _at(_tracker(path=tiny), START + 1, [tiny, 0.0]) is None  # at it: within
    assert _at(_tracker(goal=tiny, final=ZERO), END, [1e-300, 0.0]) is None  # beyond it: waits
    assert _at(_tracker(goal=tiny, final=ZERO), END, [-tiny, 0.0]).succeeded


# -- the last point's step ----------------------------------------------------------------------------------------
def test_at_the_last_points_step_the_goal_tolerance_is_checked_not_the_path_tolerance():
    """Path tolerance 0.01, goal tolerance 0.1: an error of 0.05 aborts one step before the last point,
    and succeeds on its step; an error of 0.005 within the path tolerance one step before succeeds
    nowhere before the last point's step."""
    off = FINAL - [0.05, 0.0]  # 0.05 from the last point: beyond the path tolerance, within the goal's
    desired = (FINAL, ZERO)
    t = _tracker(path=0.01, goal=0.1)
    assert _at(t, END - 1, off, desired=desired).code == "PATH_TOLERANCE_VIOLATED"
    t = _tracker(path=0.01, goal=0.1)
    assert _at(t, END - 1, FINAL - [0.005, 0.0], desired=desired) is None  # within: following, not done
    assert _at(t, END, off, desired=desired).succeeded  # the goal tolerance on the last point's step
    # and beyond the goal tolerance there, though within the path tolerance of a different desired state
    t = _tracker(path=1.0, goal=0.01)
    assert _at(t, END, FINAL - [0.05, 0.0], desired=(FINAL - [0.05, 0.0], ZERO)) is None  # waits


def test_success_comes_on_the_last_points_step_not_one_check_later():
    t = _tracker(path=0.05, goal=0.01, stopped=0.01)
    assert _at(t, END - 1, FINAL, desired=(FINAL, ZERO)) is None  # at the final point, one step early
    out = _at(t, END, FINAL, desired=(FINAL, ZERO))
    assert out is not None and out.succeeded
    assert _at(t, END + 1, FINAL + 9.0) is out  # decided: later checks do not change it


def test_the_first_check_past_the_end_checks_the_path_tolerance_too():
    """joint_trajectory_controller checks the path tolerance on its first sample even when that is
    already at the last point (a goal whose trajectory ended before the controller's first update)."""
    off = FINAL - [0.05, 0.0]  # beyond the path tolerance 0.01, within the goal tolerance 0.1
    t = _tracker(path=0.01, goal=0.1)
    out = _at(t, END + 3, off, desired=(FINAL, ZERO))
    assert out.code == "PATH_TOLERANCE_VIOLATED", out
    t = _tracker(path=0.01, goal=0.1)
    assert _at(t, END + 3, FINAL - [0.005, 0.0], desired=(FINAL, ZERO)).succeeded  # within both
    t = _tracker(path=0.01, goal=0.1)
    assert _at(t, END - 1, FINAL - [0.005, 0.0], desired=(FINAL, ZERO)) is None  # a check before the end
    assert _at(t, END + 3, off, desired=(FINAL, ZERO)).succeeded  # then the goal tolerance alone


def test_the_last_points_step_is_the_first_step_at_or_after_its_time():
    """The simulated arm maps the last point's time_from_start onto its step grid: on a step, that step;
    one ns later (a Duration's step), the next; one ns earlier, the same step; a double one ulp either
    side of a step is that step (the action carries whole ns)."""
    from sim_robot.simulator import ArmSimulator, TrajectoryCommand

    sim = ArmSimulator("arm_2dof")
    k = 250  # 0.5 s
    on = k * sim.h
    pos = np.array([[0.1, 0.0], [0.2, 0.0]])
    for t_last, steps in ((on, k), (on + 1e-9, k + 1), (on - 1e-9, k), (up(on), k), (down(on), k)):
        start, end = sim.command(TrajectoryCommand(ARM, np.array([0.5 * t_last, t_last]), pos))
        assert end - start == steps, (t_last, end - start)


# -- goal_time_tolerance: 0 is no limit, a positive one aborts after end + tolerance --------------------------
OFF = FINAL + [0.2, 0.0]  # not within the goal tolerance 0.1


def test_goal_time_tolerance_zero_is_no_limit_the_goal_waits():
    t = _tracker(goal=0.1, goal_time=0.0)
    for step in (END, END + 1, END + 9, END + 10, END + 10**7):  # up to 5.5 h after the end
        assert _at(t, step, OFF) is None, step
    assert _at(t, END + 10**7 + 1, FINAL).succeeded  # still waiting: within at last, it succeeds


def test_goal_time_tolerance_zero_takes_the_servers_default():
    tol = goal_tolerances(ARM, [], [], 0.0, default_goal=0.1, default_goal_time=0.5)
    assert tol.goal_time == 0.5
    tol = goal_tolerances(ARM, [], [], 0.0, default_goal=0.1, default_goal_time=0.0)
    assert tol.goal_time == 0.0  # neither gives one: no limit


@pytest.mark.parametrize("k", [1, 9, 10, 13, 500])
def test_a_positive_goal_time_tolerance_aborts_after_end_plus_it_not_at_it(k):
    """goal_time_tolerance = k steps exactly (a decimal number of s such as 0.018): at end + tolerance the
    goal still waits; on the next step it is aborted.  9·0.002 is 0.018000000000000002 in doubles: the
    comparison is of whole ns, as the action's Duration carries it."""
    gt = float(repr(k * 2 / 1000))  # e.g. 0.018, as a user writes it
    t = _tracker(goal=0.1, goal_time=gt)
    assert _at(t, END, OFF) is None
    assert _at(t, END + k, OFF) is None, f"aborted at end + {gt} s exactly"
    out = _at(t, END + k + 1, OFF)
    assert out is not None and out.code == "GOAL_TOLERANCE_VIOLATED", out
    assert f"goal_time_tolerance {gt:g} s" in out.text and "joint_x position" in out.text
    # within the goal tolerance at end + tolerance: it succeeds there
    t = _tracker(goal=0.1, goal_time=gt)
    assert _at(t, END + k - 1, OFF) is None and _at(t, END + k, FINAL).succeeded


def test_the_goal_time_tolerance_one_step_either_side():
    """At end + 0.018 s: a tolerance 1 ns shorter has run out, 1 ns longer has not; a double one ulp
    either side of 0.018 is the same Duration (whole ns), so it is 0.018."""
    k, gt = 9, 0.018
    for value, aborted in ((gt - 1e-9, True), (gt + 1e-9, False), (down(gt), False), (up(gt), False)):
        out = _at(_tracker(goal=0.1, goal_time=value), END + k, OFF)
        assert (out is not None and out.code == "GOAL_TOLERANCE_VIOLATED") == aborted, (value, out)
    # the smallest positive tolerance is a limit (0 ns after the end): waits on the end's step, aborts on the next
    t = _tracker(goal=0.1, goal_time=up(0.0))
    assert _at(t, END, OFF) is None and _at(t, END + 1, OFF).code == "GOAL_TOLERANCE_VIOLATED"


@pytest.mark.skipif(ta.action_type() is None, reason=ta.UNAVAILABLE)
@pytest.mark.parametrize("gt", [0.0, 0.018, 0.03])
def test_the_goal_time_tolerance_through_the_action_message(gt):
    """The executor's goal_time_tolerance as the goal carries it (a Duration) and the arm reads it back."""
    data = cdr.encode_joint_trajectory(
        stamp_ns=0, frame_id="", joint_names=list(ARM), times=np.array([1.0]), positions=FINAL[None], velocities=None,
        accelerations=None,
    )  # fmt: skip
    g = ta.read_goal(ta.make_goal(data, goal_time_tolerance=gt))
    tol = goal_tolerances(ARM, g.path_tolerance, g.goal_tolerance, g.goal_time_tolerance, default_goal=0.1)
    t = GoalTracker(ARM, tol, START, END, H, FINAL)
    k = round(gt / H)
    assert _at(t, END + k, OFF) is None
    out = _at(t, END + k + 1, OFF)
    assert (out is not None and out.code == "GOAL_TOLERANCE_VIOLATED") == (gt > 0), out


# -- the goal's tolerance values: > 0, 0, −1 ------------------------------------------------------------------
def test_a_goals_tolerance_value_at_and_around_zero_and_minus_one():
    """resolve_tolerance_source: > 0 the goal's, 0 the default, −1 (|v + 1| < float32 epsilon) none."""
    eps = float(np.finfo(np.float32).eps)
    cases = [
        (0.25, 0.25),
        (up(0.0), up(0.0)),  # the smallest positive value: the goal's
        (0.0, 0.1),  # the default
        (-1.0, 0.0),  # none
        (up(-1.0), 0.0),
        (down(-1.0), 0.0),  # a step either side of −1 reads as −1
        (-1.0 + 0.5 * eps, 0.0),
        (-1.0 - 0.5 * eps, 0.0),
    ]
    for value, want in cases:
        spec = [JointToleranceSpec("joint_x", value, value)]
        check_goal(ARM, list(ARM), np.array([1.0]), 0, 0, spec + spec)  # accepted
        tol = goal_tolerances(ARM, spec, spec, 0.0, default_path=0.1, default_goal=0.1, stopped_velocity=0.1)
        assert tol.path[0, 0] == want and tol.goal[0, 0] == want, value
        assert tol.path[1, 0] == 0.1 and tol.goal[1, 0] == 0.1  # the other joint: the defaults
    # beyond the band below −1: refused (INVALID_GOAL), not read as −1
    with pytest.raises(GoalRejected, match="below -1") as err:
        check_goal(ARM, list(ARM), np.array([1.0]), 0, 0, [JointToleranceSpec("joint_x", -1.0 - 2 * eps)])
    assert err.value.code == "INVALID_GOAL"
    # goal_time_tolerance −1: no limit (not the default)
    assert goal_tolerances(ARM, [], [], -1.0, default_goal_time=0.5).goal_time == 0.0
    assert goal_tolerances(ARM, [], [], up(0.0), default_goal_time=0.5).goal_time == up(0.0)


# -- the client's side: the goal the robot executor sends (pi2_msgs_py/trajectory_action.py) ------------------
@pytest.mark.skipif(ta.action_type() is None, reason=ta.UNAVAILABLE)
def test_the_goal_carries_tolerances_as_given_and_goal_time_tolerance_in_whole_ns():
    data = cdr.encode_joint_trajectory(
        stamp_ns=0, frame_id="", joint_names=list(ARM), times=np.array([1.0]), positions=FINAL[None], velocities=None,
        accelerations=None,
    )  # fmt: skip
    specs = [JointToleranceSpec("joint_x", -1.0, up(0.0)), JointToleranceSpec("joint_y", up(-1.0), 0.0)]
    cases = [
        (0.0, (0, 0)),  # the controller's default
        (1e-9, (0, 1)),  # one ns
        (1.0, (1, 0)),
        (down(1.0), (1, 0)),  # a step below a whole second: that second (no nanosec of 10**9)
        (1.0 - 1e-9, (0, 999_999_999)),
        (2.5, (2, 500_000_000)),
    ]
    for gt, (sec, nanosec) in cases:
        goal = ta.make_goal(data, path_tolerance=specs, goal_tolerance=specs, goal_time_tolerance=gt)
        d = goal.goal_time_tolerance
        assert (d.sec, d.nanosec) == (sec, nanosec), gt
        back = ta.read_goal(goal)
        assert back.goal_time_tolerance == sec + nanosec * 1e-9
        assert back.path_tolerance == tuple(specs) and back.goal_tolerance == tuple(specs)  # to the last bit


def test_a_goal_ending_exactly_now_is_accepted_one_ns_earlier_is_old():
    """validate_trajectory_msg: a start stamp (≠ 0) whose trajectory ends before now is rejected
    (OLD_HEADER_TIMESTAMP); ending exactly now is not before now."""
    now = 10 * 10**9
    times = np.array([0.5, 1.0])
    check_goal(ARM, list(ARM), times, now - 10**9, now)  # ends exactly now
    check_goal(ARM, list(ARM), times, now - 10**9 + 1, now)  # 1 ns later
    with pytest.raises(GoalRejected, match="before now") as err:
        check_goal(ARM, list(ARM), times, now - 10**9 - 1, now)  # 1 ns earlier
    assert err.value.code == "OLD_HEADER_TIMESTAMP"
    check_goal(ARM, list(ARM), times, 0, now)  # stamp 0: starts now, never old

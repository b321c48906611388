"""Figures from what the robot did (pure): the task's report of an executed, settled movement, the summary's
headline columns (the task's own terms, marked measured), and convergence without the updates whose
noiseless rollout was never sent to the robot."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest

from dmp_executor.joint_limits import JointLimits
from dmp_executor.measured_motion import Settle, executed_with_settle, settled_report
from dmp_executor.transformation_system import Rollouts
from dmp_executor.weighted_terms import WeightedTerms
from pi2_learner.convergence import convergence, sent, sent_convergence
from pi2_learner.robot_time import RobotTimeLedger
from pi2_learner.summary import summary_table

TIMES = 0.01 * np.arange(1, 101)


def _terms():
    context = SimpleNamespace(
        n_dofs=2, times=TIMES, limits=JointLimits(2, np.array([-2.0, -2.0]), np.array([2.0, 2.0])), fields={}
    )
    params = {p.name: p.default for p in WeightedTerms.PARAMS}
    params.update(goal_weight=1.0, goal=[1.0, 0.0], region_weight=1.0, region_center=[0.5, 0.5])
    params.update(region_radius=[0.1, 0.1], position_limit_weight=1.0)
    return WeightedTerms(context, **params)


def test_the_report_of_a_settled_movement_is_where_the_arm_came_to_rest():
    cost = _terms()
    q = np.zeros((1, 100, 2))
    q[0, :, 0] = np.linspace(0.01, 0.9, 100)  # at T: 0.1 short of the goal, still moving
    measured = Rollouts(q, np.ones_like(q), np.zeros_like(q))
    after = np.zeros((1, 12, 2))
    after[0, :, 0] = np.linspace(0.92, 1.2, 12)  # on after T, through and beyond the goal
    after[0, 5] = [0.5, 0.45]  # and once near the region's centre, after T
    settle = Settle(np.array([1.25, 0.0]), np.zeros(2), 0.125, True, Rollouts(after, after * 0, after * 0))
    times, executed = executed_with_settle(measured, settle, TIMES)
    assert len(times) == 113 and times[-1] == pytest.approx(1.125)  # the settled state between steps, last
    np.testing.assert_array_equal(executed.positions[0, -1], [1.25, 0.0])
    planned = cost.constraint_report(q[0])
    assert list(planned)[:2] == ["goal_distance", "region_clearance"]  # the task's terms first, limits last
    report = settled_report(cost.constraint_report, executed.positions[0], 100)
    assert report["goal_distance"] == pytest.approx(0.25) and planned["goal_distance"] == pytest.approx(0.1)
    # the clearance over the settle phase too: the arm went near the region after T
    assert report["region_clearance"] < planned["region_clearance"] and report["region_clearance"] < 0.0
    assert report["limit_violation"] == 0.0


def test_the_summary_gives_the_task_terms_measured_where_measured():
    base = {"task": "mine", "variant": "pibb-cma", "seed": 1, "n_rollouts": 10, "costs": [4.0, 2.0, 1.0]}
    con = {"hand_goal_distance": 0.149, "obstacle_clearance": 0.03, "limit_violation": 0.0}
    head, line = summary_table([{**base, "constraints": con}]).splitlines()
    assert "hand_goal_distance 0.149, obstacle_clearance 0.03" in line and "limit_violation" not in line
    measured = {**base, "constraints": con, "measured_constraints": {**con, "hand_goal_distance": 0.1475}}
    head, line = summary_table([measured]).splitlines()
    assert "measured: hand_goal_distance 0.1475" in line and " 0.149" not in line


def test_convergence_leaves_out_updates_never_sent():
    """θ_0 beyond the limits: c_0 = a planned cost + penalty (1e12), never executed.  Counted, it makes
    the curve 'converge at update 1'; left out, the curve starts at c_1."""
    costs = [1e12, 100.0, 50.0, 20.0, 10.0, 10.0]
    assert convergence(costs).update == 1
    ledger = RobotTimeLedger()
    for u in range(1, 6):
        for k in range(3 if u < 5 else 1):
            ledger.add(u, k, 1.5)
    ledger.add(0, 1, 1.5)  # other rollouts of iteration 0 ran, its noiseless one did not
    assert ledger.not_sent(6) == [0]
    values, updates = sent(costs, ledger.not_sent(6))
    assert values.tolist() == costs[1:] and updates.tolist() == [1, 2, 3, 4, 5]
    sc = sent_convergence(costs, [0], None, measured_on_robot=True)
    assert sc["converged_at"] == 5 and sc["reference_cost"] == 10.0 and sc["within_1pct_at"] == 4
    same = sent_convergence(costs, [], None, measured_on_robot=True)
    assert same["converged_at"] == 1  # nothing left out: the curve as it is
    line = summary_table([{"task": "t", "variant": "pi2", "costs": costs, "not_sent": [0], "robot_time": 1.0}])
    assert re.search(r" 5 +best +4 +4 ", line.splitlines()[1]), line


def test_a_learning_run_on_a_robot_gives_measured_figures_and_its_unsent_updates():
    """Rows of robot time for every rollout but the noiseless one of update 3 (not sent): not_sent [3],
    convergence as the curve without it; the final evaluation's executed movement gives
    measured_constraints, the planned one constraints."""
    import core_helpers as H

    from pi2_learner.learning_run import LearningRun

    task = H.cached_task("discrete_2d")
    run = LearningRun(task, "pibb-cma", updates=6, options={"n_rollouts": 4, "lambda_init": 100.0, "seed": 1})
    while not run.done:
        samples = run.next_samples()
        rollouts, costs = task.evaluate(samples)
        for r in range(len(samples)):
            if (run.iteration, r) != (3, 0):
                run.record_robot_time(run.iteration, r, 1.0, "arm0")
        if run.iteration == run.updates:
            moved = rollouts.positions[0] + 0.001  # what the robot did: a little off its plan
            run.record_executed(run.iteration, 0, np.concatenate([moved, moved[-1:] + 0.002]))
        run.tell(costs)
    res = run.result()
    assert res.not_sent == [3]
    want = sent_convergence(run.costs, [3], None, measured_on_robot=True)
    assert res.convergence["converged_at"] == want["converged_at"]
    assert res.convergence["within_1pct_at"] == want["within_1pct_at"]
    final = task.dmp.rollouts(np.array(res.final_theta)[None]).positions[0]
    assert res.constraints == task.constraint_report(final)
    settled = np.concatenate([final[:-1] + 0.001, final[-1:] + 0.003])
    assert res.measured_constraints == task.constraint_report(settled)
    assert res.summary()["measured_via_point_distance"] == res.measured_constraints["via_point_distance"]

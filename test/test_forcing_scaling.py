"""task.forcing_scaling: the paper's ijspeert2013 (f scaled by g − y0, the default) and pastor2009
(Pastor et al. 2009: τ v̇ = K (g − y) − D v − K (g − y0) x + K f, f unscaled), which takes a joint
whose goal is its start.  Closed forms and invariants: the reference RK4 integration equals the
affine fast path, the two formulations give the same movement under θ_P = (g − y0)(1 + θ_I/K), the
new system converges to g, and a joint with g == y0 is shaped by learning and ends where it began."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dmp_executor.discrete_dmp import FORCING_SCALINGS, DiscreteDmp
from dmp_executor.task import Task, TaskError, load_task
from pi2_learner.experiment import run_experiment

CONFIG = Path(__file__).resolve().parent.parent / "config"
RNG = np.random.default_rng(27)
START, GOAL = np.array([0.1, 0.4, -0.3]), np.array([1.0, 0.4, 0.5])  # DOF 1: goal == start


def _pastor(**kw) -> DiscreteDmp:
    return DiscreteDmp(start=kw.pop("start", START), goal=kw.pop("goal", GOAL), forcing_scaling="pastor2009", **kw)


@pytest.mark.parametrize("per_step", [False, True])
@pytest.mark.parametrize("goal_per_rollout", [False, True])
def test_reference_integration_equals_the_fast_path(per_step, goal_per_rollout):
    dmp = _pastor(n_kernels=6, n_steps=30, substeps=4)
    shape = (4, dmp.n_steps, dmp.n_params) if per_step else (4, dmp.n_params)
    theta = RNG.normal(0.0, 0.5, shape)
    goal = GOAL + RNG.normal(0.0, 0.2, (4, 3)) if goal_per_rollout else None
    fast, ref = dmp.rollouts(theta, goal), dmp.integrate(theta, goal)
    for a, b, scale in ((fast.positions, ref.positions, 1), (fast.velocities, ref.velocities, 10)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fast.accelerations, ref.accelerations, rtol=0, atol=1e-9)


def test_the_goal_per_rollout_path_equals_the_fixed_goal_path_at_the_dmps_goal():
    for dmp in (_pastor(), DiscreteDmp(start=START, goal=GOAL + [0, 0.5, 0])):
        theta = RNG.normal(0.0, 1.0, (3, dmp.n_params))
        a, b = dmp.rollouts(theta), dmp.rollouts(theta, np.tile(dmp.goal, (3, 1)))
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a.accelerations, b.accelerations, rtol=0, atol=1e-10)


def test_pastor_with_the_mapped_weights_is_the_papers_movement():
    """Σ_d x ψ_d/Σψ = x, so −K (g − y0) x is the constant θ = −(g − y0) of pastor2009's basis:
    θ_P = (g − y0)(1 + θ_I / K) gives ijspeert2013's movement of θ_I (every DOF moves here)."""
    goal = np.array([1.0, -0.6, 0.5])
    paper = DiscreteDmp(start=START, goal=goal)
    pastor = _pastor(goal=goal)
    K = pastor.alpha_y * pastor.beta
    theta_i = RNG.normal(0.0, 50.0, (5, paper.n_params))
    amp = np.repeat(goal - START, paper.n_kernels)
    theta_p = amp * (1.0 + theta_i / K)
    a, b = paper.rollouts(theta_i), pastor.rollouts(theta_p)
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.accelerations, a.accelerations, rtol=0, atol=1e-9)
    # f = 0 in one is not f = 0 in the other: pastor's θ = 0 is the paper's θ = −K
    np.testing.assert_allclose(
        pastor.rollouts(np.zeros(pastor.n_params)).positions,
        paper.rollouts(np.full(paper.n_params, -K)).positions,
        rtol=0,
        atol=1e-12,
    )


def test_with_f_zero_a_joint_whose_goal_is_its_start_stays_there_exactly():
    dmp = _pastor()
    r = dmp.rollouts(np.zeros(dmp.n_params))
    assert np.all(r.positions[0, :, 1] == START[1])
    assert np.all(r.velocities[0, :, 1] == 0.0) and np.all(r.accelerations[0, :, 1] == 0.0)


def test_pastor_converges_to_the_goal_and_a_still_joint_returns_to_its_start():
    dmp = _pastor(duration=4.0, n_steps=200)  # x(4) = exp(−100/3)
    r = dmp.rollouts(RNG.normal(0.0, 2.0, (6, dmp.n_params)))
    assert np.abs(r.positions[:, :, 1] - START[1]).max() > 0.05  # the still joint was shaped
    np.testing.assert_allclose(r.positions[:, -1], np.broadcast_to(GOAL, (6, 3)), rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.velocities[:, -1], 0.0, atol=1e-8)


def test_the_default_is_the_paper_and_still_refuses_goal_equal_start():
    assert tuple(FORCING_SCALINGS)[0] == "ijspeert2013" == DiscreteDmp(start=[0.0], goal=[1.0]).forcing_scaling
    with pytest.raises(ValueError, match=r"goal must differ from start.*pastor2009.*DOF\(s\) \[1\]"):
        DiscreteDmp(start=START, goal=GOAL)
    task = load_task(CONFIG / "discrete_2d.yaml")
    assert "forcing_scaling" not in task.params  # unset: the paper's tasks' parameters are unchanged
    with pytest.raises(TaskError, match=r"task.forcing_scaling must be one of ijspeert2013, pastor2009"):
        Task.from_params({**task.to_params(), "task.forcing_scaling": "hoffmann"})


def test_a_rhythmic_task_refuses_the_option():
    task = load_task(CONFIG / "rhythmic_2d.yaml")
    with pytest.raises(TaskError, match=r"unknown task field\(s\) task.forcing_scaling for a rhythmic task"):
        Task.from_params({**task.to_params(), "task.forcing_scaling": "pastor2009"})


def test_a_joint_whose_goal_is_its_start_learns_a_via_point_and_ends_at_its_start():
    """Joint 1 has goal == start == 0; the cost wants it at 0.3 at t = 0.4 s and at its goal at the end."""
    task = Task.from_params(
        {
            "task.kind": "discrete",
            "task.cost": "terms",
            "task.start": [0.0, 0.0],
            "task.goal": [1.0, 0.0],
            "task.forcing_scaling": "pastor2009",
            "task.n_kernels": 8,
            "task.n_steps": 50,
            "task.cost_params.acceleration_weight": 1e-3,
            "task.cost_params.control_weight": 0.0,
            "task.cost_params.via_weight": 1e6,
            "task.cost_params.via_point": [0.5, 0.3],
            "task.cost_params.via_time": 0.4,
            "task.cost_params.goal_weight": 1e6,
        }
    )
    before = task.dmp.rollouts(np.zeros(task.n_params)).positions[0]
    assert np.all(before[:, 1] == 0.0)
    res = run_experiment(task, "pibb-cma", seed=1, updates=40, lambda_init=1.0, n_rollouts=10, with_optimum=False)
    q = task.dmp.rollouts(np.asarray(res.final_theta)).positions[0]
    assert res.costs[-1] < 1e-2 * res.costs[0]
    assert abs(q[19, 1] - 0.3) < 5e-3  # t_19 = 0.4 s: shaped to the via-point
    assert abs(q[-1, 1]) < 5e-3  # and back where it began


def test_a_demonstration_whose_joint_returns_to_its_start_is_fitted_with_pastor2009():
    from dmp_executor.demo_fit import fit_discrete, fitted_task_fields
    from dmp_executor.demonstration import DemoError, Demonstration

    dmp = _pastor(n_kernels=10)
    theta = RNG.normal(0.0, 0.5, dmp.n_params)
    r = dmp.rollouts(theta)
    demo = Demonstration(dmp.times, r.positions[0], ("a", "b", "c"), "dmp", r.velocities[0], r.accelerations[0])
    for method in ("forcing", "trajectory"):
        fit = fit_discrete(demo, start=START, goal=GOAL, time_origin=0.0, forcing_scaling="pastor2009", method=method)
        assert np.max(np.abs(fit.theta - theta)) <= 1e-6 * np.max(np.abs(theta)), method
    fields = fitted_task_fields(fit)
    assert fields["forcing_scaling"] == "pastor2009"
    task = Task.from_params({**fields, "kind": "discrete"})
    np.testing.assert_allclose(task.dmp.rollouts(fit.theta).positions[0], r.positions[0], rtol=0, atol=1e-6)
    with pytest.raises(DemoError, match=r"joint\(s\) b end where they start.*\(forcing_scaling pastor2009 can\)"):
        fit_discrete(demo, start=START, goal=GOAL, time_origin=0.0)

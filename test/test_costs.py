"""The paper's cost functions: eq. (1) (via_point_cost.py) and eq. (2) as read in
amplitude_cost.py, checked against loop-by-loop recomputations (core_helpers) and invariants."""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import AmplitudeCost, RhythmicDmp, Rollouts, ViaPointCost
from dmp_executor.amplitude_cost import phase_steps
from dmp_executor.cost_terms import control_and_acceleration_cost, sum_of_squares


# ---------------------------------------------------------------------------------------------
# Eq. (1)
# ---------------------------------------------------------------------------------------------
def _via_task():
    return H.cached_task("discrete_2d")


def test_via_time_selects_the_sample_at_t_v():
    task = _via_task()
    i = task.cost.via_index
    assert task.dmp.times[i] == pytest.approx(0.3)
    assert i == 29  # t_i = (i + 1)·T/N = 0.3


@pytest.mark.parametrize("theta_kind", ["zero", "constant", "per_step"])
def test_via_point_cost_matches_eq1_recomputed(theta_kind):
    task = _via_task()
    rng = np.random.default_rng(0)
    K, N, P = 3, task.n_steps, task.n_params
    theta = {"zero": np.zeros((K, P)), "constant": rng.normal(0, 50, (K, P)), "per_step": rng.normal(0, 50, (K, N, P))}[
        theta_kind
    ]
    r, c = task.evaluate(theta)
    ref_r = task.dmp.integrate(theta)  # the reference integration, not the fast path
    np.testing.assert_allclose(r.positions, ref_r.positions, rtol=1e-9, atol=1e-12)
    ref = H.reference_via_point_cost(ref_r.positions, ref_r.accelerations, theta, via_index=29, via_point=[0.5, 0.2])
    assert c.shape == (K, N)
    np.testing.assert_allclose(c, ref, rtol=1e-7)
    # away from the via-point step there is no penalty at all
    mask = np.arange(N) != 29
    no_penalty = H.reference_via_point_cost(r.positions, r.accelerations, theta, via_index=-1, via_point=[0.5, 0.2])
    np.testing.assert_allclose(c[:, mask], no_penalty[:, mask], rtol=1e-12)
    # at the via-point step the penalty is 1e10 |q − q_v|² on top
    miss = r.positions[:, 29] - np.array([0.5, 0.2])
    np.testing.assert_allclose(c[:, 29] - no_penalty[:, 29], 1e10 * (miss**2).sum(-1), rtol=1e-9)


def test_zero_weights_cost_is_acceleration_plus_via_point_penalty_only():
    task = _via_task()
    r, c = task.evaluate(np.zeros((1, task.n_params)))
    acc = 0.5 * 1000.0 * (r.accelerations[0] ** 2).sum(-1)
    expected = acc.copy()
    expected[29] += 1e10 * ((r.positions[0, 29] - [0.5, 0.2]) ** 2).sum()
    np.testing.assert_allclose(c[0], expected, rtol=1e-13)
    assert c[0, 29] > 1e3 * c[0, 28]  # the via-point dominates


def test_per_step_theta_enters_only_the_step_it_is_executed_in():
    task = _via_task()
    N, P = task.n_steps, task.n_params
    theta = np.zeros((1, N, P))
    j = 70
    theta[0, j] = np.arange(1, P + 1, dtype=float)
    r, c = task.evaluate(theta)
    acc = 0.5 * 1000.0 * (r.accelerations[0] ** 2).sum(-1)
    control = c[0] - acc
    control[29] -= 1e10 * ((r.positions[0, 29] - [0.5, 0.2]) ** 2).sum()
    expected = np.zeros(N)
    expected[j] = 0.5 * float(theta[0, j] @ theta[0, j])
    np.testing.assert_allclose(control, expected, atol=1e-9 * abs(c[0]).max())


def test_constant_and_repeated_per_step_theta_give_the_same_control_cost():
    rng = np.random.default_rng(1)
    acc = rng.normal(size=(4, 30, 2))
    th = rng.normal(size=(4, 6))
    a = control_and_acceleration_cost(acc, th, q_e=3.0, r_e=2.0)
    b = control_and_acceleration_cost(acc, np.repeat(th[:, None], 30, axis=1).copy(), q_e=3.0, r_e=2.0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, 1.5 * (acc**2).sum(-1) + (th**2).sum(-1)[:, None], rtol=1e-14)
    with pytest.raises(ValueError, match="steps"):
        control_and_acceleration_cost(acc, rng.normal(size=(4, 29, 6)), q_e=1.0, r_e=1.0)


def test_sum_of_squares_is_a_sum_of_squares():
    x = np.random.default_rng(2).normal(size=(5, 7, 11))
    np.testing.assert_allclose(sum_of_squares(x), (x**2).sum(-1), rtol=1e-14)


def test_via_point_cost_rejects_bad_via_time_and_dimension():
    times = (np.arange(100) + 1) / 100
    for bad in (0.0, -0.2, 1.2, 1.0051):
        with pytest.raises(ValueError, match=r"via_time.*0\.01.*1.*s"):
            ViaPointCost(via_point=[0.0], via_time=bad, times=times)
    ViaPointCost(via_point=[0.0], via_time=1.0, times=times)  # the last sample is allowed
    with pytest.raises(ValueError, match=r"via_point must have 2 values.*got 3"):
        ViaPointCost(via_point=[0.0, 1.0, 2.0], via_time=0.5, times=times, n_dofs=2)


# ---------------------------------------------------------------------------------------------
# Eq. (2)
# ---------------------------------------------------------------------------------------------
def test_phase_steps_with_the_papers_numbers():
    """ω = 6π, N = 100 over 1 s: phase 0 at t = 0.33, 0.67, 1.00; phase π at 0.17, 0.50, 0.83."""
    d = RhythmicDmp(goal=[0.0])
    phases = d.phase(d.times)
    np.testing.assert_allclose(d.times[phase_steps(phases, 0.0)], [0.33, 0.67, 1.00], atol=1e-12)
    np.testing.assert_allclose(d.times[phase_steps(phases, np.pi)], [0.17, 0.50, 0.83], atol=1e-12)
    c = AmplitudeCost(baseline=[0.0], amplitude=[1.0], phases=phases)
    np.testing.assert_array_equal(c.max_steps, [32, 66, 99])
    np.testing.assert_array_equal(c.min_steps, [16, 49, 82])


@pytest.mark.parametrize(
    "omega, tau, n_steps, duration", [(2 * np.pi, 1.0, 100, 1.0), (6 * np.pi, 1.3, 130, 2.0), (4 * np.pi, 0.5, 77, 1.0)]
)
def test_phase_steps_are_the_samples_nearest_to_every_crossing(omega, tau, n_steps, duration):
    d = RhythmicDmp(goal=[0.0], omega=omega, tau=tau, n_steps=n_steps, duration=duration)
    phases = d.phase(d.times)
    for target in (0.0, np.pi):
        got = phase_steps(phases, target)
        # crossings: t_c = τ (target + 2πm)/ω within (0, T]; nearest sample within half a step
        want = []
        for m in range(0, 100):
            tc = tau * (target + 2 * np.pi * m) / omega
            if tc > duration + 0.5 * d.dt:
                break
            i = int(np.argmin(np.abs(d.times - tc)))
            if abs(d.times[i] - tc) <= 0.5 * d.dt + 1e-12:
                want.append(i)
        np.testing.assert_array_equal(got, sorted(set(want)))
        assert len(got) >= 1


def _synthetic_cost(penalty=1.0):
    d = RhythmicDmp(goal=[0.0, 2.0])
    cost = AmplitudeCost(
        baseline=[0.0, 2.0], amplitude=[1.0, 0.4], phases=d.phase(d.times), penalty=penalty, q_e=1000.0, r_e=1.0
    )
    return d, cost


def test_amplitude_penalties_exercise_every_branch():
    """Positions built by hand; q_max = g + A/2, q_min = g − A/2 per DOF."""
    d, cost = _synthetic_cost(penalty=1.0)
    np.testing.assert_allclose(cost.q_max, [0.5, 2.2])
    np.testing.assert_allclose(cost.q_min, [-0.5, 1.8])
    N = d.n_steps
    q = np.zeros((1, N, 2))
    q[..., 1] = 2.0  # both DOFs on their baselines: inside the limits
    mx, mn = cost.max_steps, cost.min_steps
    plain = [i for i in range(N) if i not in set(mx) | set(mn)]
    expected = np.zeros(N)
    # phase-0 steps: pulled to q_max even when inside the limits
    expected[mx] += (0 - 0.5) ** 2 + (2.0 - 2.2) ** 2
    # phase-π steps: pulled to q_min
    expected[mn] += (0 + 0.5) ** 2 + (2.0 - 1.8) ** 2
    # plain steps inside the limits: nothing; now put some outside
    i_up, i_lo, i_in, i_edge = plain[3], plain[10], plain[20], plain[30]
    q[0, i_up, 0] = 0.8  # DOF 0 above q_max at a plain step
    expected[i_up] += (0.8 - 0.5) ** 2
    q[0, i_lo, 1] = 1.5  # DOF 1 below q_min at a plain step
    expected[i_lo] += (1.5 - 1.8) ** 2
    q[0, i_in, 0] = 0.49  # inside: no penalty
    q[0, i_edge, 0] = 0.5  # exactly on the limit: no penalty
    # phase-0 step above q_max: one term (q − q_max)², not two
    q[0, mx[1], 0] = 0.9
    expected[mx[1]] += (0.9 - 0.5) ** 2 - (0 - 0.5) ** 2
    # phase-0 step below q_min: pulled up to q_max and out of the lower limit
    q[0, mx[2], 1] = 1.7
    expected[mx[2]] += (1.7 - 2.2) ** 2 + (1.7 - 1.8) ** 2 - (2.0 - 2.2) ** 2
    # phase-π step above q_max: pulled down to q_min and out of the upper limit
    q[0, mn[0], 0] = 0.7
    expected[mn[0]] += (0.7 - 0.5) ** 2 + (0.7 + 0.5) ** 2 - (0 + 0.5) ** 2
    got = cost.penalties(q)[0]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    assert got[i_in] == 0.0 and got[i_edge] == 0.0
    # the independent loop-by-loop recomputation agrees, with the other terms on top
    rng = np.random.default_rng(3)
    acc = rng.normal(0, 1, (1, N, 2))
    theta = rng.normal(0, 1, (1, d.n_params))
    full = cost(Rollouts(q, np.zeros_like(q), acc), theta)
    ref = H.reference_amplitude_cost(
        q, acc, theta, q_max=cost.q_max, q_min=cost.q_min, max_steps=mx, min_steps=mn, penalty=1.0
    )
    np.testing.assert_allclose(full, ref, rtol=1e-12)


def test_amplitude_penalty_scales_with_the_penalty_weight():
    d, c1 = _synthetic_cost(penalty=1.0)
    _, c2 = _synthetic_cost(penalty=1e10)
    q = np.random.default_rng(4).normal(0, 1, (2, d.n_steps, 2)) + [0.0, 2.0]
    np.testing.assert_allclose(c2.penalties(q), 1e10 * c1.penalties(q), rtol=1e-14)


def test_limit_violation_and_extremum_error():
    d, cost = _synthetic_cost()
    N = d.n_steps
    q = np.zeros((2, N, 2))
    q[..., 1] = 2.0
    q[:, cost.max_steps, 0] = 0.5
    q[:, cost.max_steps, 1] = 2.2
    q[:, cost.min_steps, 0] = -0.5
    q[:, cost.min_steps, 1] = 1.8
    q[1, 5, 1] = 2.35  # 0.15 over the upper limit of DOF 1
    q[1, cost.min_steps[1], 0] = -0.45  # 0.05 short of the minimum
    np.testing.assert_allclose(cost.limit_violation(q), [0.0, 0.15], atol=1e-12)
    np.testing.assert_allclose(cost.extremum_error(q), [0.0, 0.05], atol=1e-12)


def test_amplitude_cost_matches_recomputation_on_real_rollouts():
    task = H.cached_task("rhythmic_3d")
    theta = np.random.default_rng(5).normal(0, 150, (4, task.n_params))
    r, c = task.evaluate(theta)
    cost = task.cost
    ref = H.reference_amplitude_cost(
        r.positions,
        r.accelerations,
        theta,
        q_max=cost.q_max,
        q_min=cost.q_min,
        max_steps=cost.max_steps,
        min_steps=cost.min_steps,
    )
    np.testing.assert_allclose(c, ref, rtol=1e-10)


def test_amplitude_cost_rejects_non_positive_amplitude():
    d = RhythmicDmp(goal=[0.0, 0.0])
    with pytest.raises(ValueError, match="amplitude"):
        AmplitudeCost(baseline=[0.0, 0.0], amplitude=[1.0, 0.0], phases=d.phase(d.times))
    with pytest.raises(ValueError, match=r"amplitude must have 2 values"):
        AmplitudeCost(baseline=[0.0, 0.0], amplitude=[1.0], phases=d.phase(d.times))


# ---------------------------------------------------------------------------------------------
# Convexity in θ (what makes the exact optimum and the paper's learning problem well posed)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", H.TASK_NAMES)
@pytest.mark.parametrize("per_step", [False, True])
def test_total_cost_is_convex_along_random_lines(name, per_step):
    task = H.cached_task(name)
    rng = np.random.default_rng(6)
    shape = (task.n_steps, task.n_params) if per_step else (task.n_params,)
    violations = []
    for scale in (1.0, 30.0, 300.0):
        a = rng.normal(0, scale, (20,) + shape)
        b = rng.normal(0, scale, (20,) + shape)
        ca, cb, cm = (H.total_cost(task, x) for x in (a, b, 0.5 * (a + b)))
        slack = 0.5 * (ca + cb) - cm
        tol = 1e-9 * (ca + cb)
        violations += list(slack[slack < -tol] / (ca + cb)[slack < -tol])
        # strictly convex in practice: the θᵀθ term alone makes the midpoint strictly lower
        assert np.all(slack > 0)
    assert violations == []

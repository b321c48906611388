"""DMP integration (transformation_system.py, discrete_dmp.py, rhythmic_dmp.py) against closed
forms of the linear ODE  τ ż = α_y(β(g − y) − z) + f,  τ ẏ = z  (see core_helpers)."""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import DiscreteDmp, RhythmicDmp

ALPHA_Y, BETA = 25.0, 25.0 / 4.0


def _rel_err(a, b, scale):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / scale)


# ---------------------------------------------------------------------------------------------
# Discrete DMP
# ---------------------------------------------------------------------------------------------
def test_paper_constants_are_critically_damped():
    d = DiscreteDmp(start=[0.0], goal=[1.0])
    assert d.alpha_y == ALPHA_Y and d.beta == BETA and d.alpha_x == pytest.approx(25.0 / 3.0)
    assert d.alpha_y * d.beta == pytest.approx((d.alpha_y / 2) ** 2, rel=1e-15)
    r = RhythmicDmp(goal=[0.0])
    assert r.alpha_y == pytest.approx(25.0 / 3.0) and r.beta == BETA
    assert r.omega == pytest.approx(6 * np.pi)


@pytest.mark.parametrize("tau, duration, n_steps", [(1.0, 1.0, 100), (0.7, 1.5, 150), (1.3, 0.8, 50)])
@pytest.mark.parametrize("path", ["rollouts", "integrate"])
def test_zero_weight_discrete_matches_critically_damped_closed_form(tau, duration, n_steps, path):
    start, goal = np.array([0.0, 1.0, -2.0]), np.array([1.0, -1.0, 3.0])
    d = DiscreteDmp(start=start, goal=goal, tau=tau, duration=duration, n_steps=n_steps)
    r = getattr(d, path)(np.zeros(d.n_params))
    exact = H.discrete_zero_weight(start, goal, d.times, alpha_y=ALPHA_Y, tau=tau)
    span = np.abs(goal - start)
    err = np.max(np.abs(r.positions[0] - exact) / span)
    assert err < 1e-3  # the requirement
    assert err < 1e-8  # what RK4 with 10 substeps actually achieves (~1e-9)
    # velocities too: ẏ = (g − y0)(α/2)² (t/τ²) e^{−(α/2) t/τ}
    a = 0.5 * ALPHA_Y
    v = (goal - start) * a * a * (d.times[:, None] / tau**2) * np.exp(-a * d.times[:, None] / tau)
    assert np.max(np.abs(r.velocities[0] - v)) < 1e-6 * np.max(np.abs(v))


def test_zero_weight_discrete_reaches_its_goal():
    start, goal = np.array([0.0, 2.0]), np.array([1.0, -1.0])
    d = DiscreteDmp(start=start, goal=goal, duration=3.0, n_steps=300)
    y = d.rollouts(np.zeros(d.n_params)).positions[0]
    # e^{-12.5·3}(1 + 37.5) ≈ 2e-15: at rest on the goal
    np.testing.assert_allclose(y[-1], goal, atol=1e-9)
    # critically damped from rest: monotone, no overshoot
    steps = np.diff(y, axis=0) * np.sign(goal - start)
    assert np.all(steps >= -1e-12)


@pytest.mark.parametrize("per_step", [False, True])
@pytest.mark.parametrize("tau", [1.0, 0.8])
def test_discrete_with_weights_matches_variation_of_constants(per_step, tau):
    """Non-zero weights: the exact solution of the linear ODE by variation of constants
    (Gauss-Legendre quadrature of the forcing on each step, θ_i held over (t_{i−1}, t_i])."""
    d = DiscreteDmp(start=[0.0, 1.0], goal=[1.0, 3.0], tau=tau)
    rng = np.random.default_rng(3)
    theta = rng.normal(0, 60, (d.n_steps, d.n_params) if per_step else d.n_params)
    p, v, a = H.duhamel(d, theta)
    r = d.rollouts(theta[None])
    assert _rel_err(r.positions[0], p, np.ptp(p)) < 1e-8
    assert _rel_err(r.velocities[0], v, np.max(np.abs(v))) < 1e-7
    assert _rel_err(r.accelerations[0], a, np.max(np.abs(a))) < 1e-7


def test_discrete_goal_equal_start_rejected_naming_the_dof():
    with pytest.raises(ValueError, match=r"goal.*start.*\[1\]"):
        DiscreteDmp(start=[0.0, 1.0, 2.0], goal=[1.0, 1.0, 3.0])


def test_discrete_kernels_are_a_partition_weighted_by_the_phase():
    d = DiscreteDmp(start=[0.0], goal=[1.0], n_kernels=7)
    t = np.linspace(0, 1, 57)
    b = d.kernels(t)
    assert b.shape == (57, 7)
    np.testing.assert_allclose(b.sum(-1), np.exp(-d.alpha_x * t / d.tau), rtol=1e-12)
    # the kernels peak in time order
    peaks = np.argmax(d.kernels(np.linspace(0, 1, 1001)), axis=0)
    assert np.all(np.diff(peaks) > 0)


# ---------------------------------------------------------------------------------------------
# Rhythmic DMP
# ---------------------------------------------------------------------------------------------
def test_zero_weight_rhythmic_stays_on_its_baseline():
    g = np.array([0.3, -1.2, 2.0])
    d = RhythmicDmp(goal=g, duration=2.0, n_steps=200)
    for r in (d.rollouts(np.zeros(d.n_params)), d.integrate(np.zeros(d.n_params))):
        np.testing.assert_array_equal(r.positions[0], np.broadcast_to(g, (200, 3)))
        np.testing.assert_array_equal(r.velocities[0], 0.0)
        np.testing.assert_array_equal(r.accelerations[0], 0.0)


def test_rhythmic_kernels_are_a_partition_of_unity_with_period_2pi():
    d = RhythmicDmp(goal=[0.0], n_kernels=10, tau=1.3)
    t = np.linspace(0, 2, 333)
    b = d.kernels(t)
    np.testing.assert_allclose(b.sum(-1), 1.0, rtol=1e-13)
    np.testing.assert_allclose(d.kernels(t + d.period), b, atol=1e-12)
    assert d.period == pytest.approx(2 * np.pi * d.tau / d.omega, rel=1e-15)
    # each kernel has the same mean over a period (equally spaced von Mises kernels): 1/D
    grid = d.period * np.arange(4096) / 4096
    np.testing.assert_allclose(d.kernels(grid).mean(0), 1.0 / d.n_kernels, rtol=1e-12)


RHYTHMIC_CASES = [(1.0, 1.0, 100), (0.7, 1.5, 150), (1.3, 3.0, 300)]


@pytest.mark.parametrize("tau, duration, n_steps", RHYTHMIC_CASES)
def test_rhythmic_matches_fourier_closed_form(tau, duration, n_steps, record_property):
    """Steady state per harmonic + homogeneous solution, to better than 0.1 % of the amplitude."""
    d = RhythmicDmp(goal=[0.0, 0.5], tau=tau, duration=duration, n_steps=n_steps)
    theta = np.random.default_rng(2).normal(0, 100, d.n_params)
    r = d.rollouts(theta)
    y, v, a = H.rhythmic_closed_form(d, theta, d.times)
    amplitude = 0.5 * np.ptp(y, axis=0)  # per DOF
    err = np.max(np.abs(r.positions[0] - y) / amplitude)
    record_property("rhythmic_closed_form_error_rel_amplitude", err)
    print(f"tau={tau}: max |y - y_exact| / amplitude = {err:.3g}")
    assert err < 1e-3  # the requirement
    assert err < 1e-6  # RK4 with 10 substeps achieves ~1e-9 … 1e-8
    assert _rel_err(r.velocities[0], v, np.max(np.abs(v))) < 1e-6
    assert _rel_err(r.accelerations[0], a, np.max(np.abs(a))) < 1e-6


def test_fourier_closed_form_agrees_with_variation_of_constants():
    """The two closed forms of the helper agree with each other (guards the helper itself)."""
    d = RhythmicDmp(goal=[0.0, 0.5], tau=0.9, duration=1.0, n_steps=100)
    theta = np.random.default_rng(5).normal(0, 100, d.n_params)
    y, _, _ = H.rhythmic_closed_form(d, theta, d.times)
    p, _, _ = H.duhamel(d, theta)
    assert _rel_err(y, p, np.ptp(p)) < 1e-12


def test_explicit_euler_misses_the_closed_form_by_far_more_than_the_tolerance():
    """Why the core uses RK4 substeps: explicit Euler at dt = 0.01 (the output grid) is off by
    far more than 0.1 % of the amplitude on the 3 Hz oscillation."""
    d = RhythmicDmp(goal=[0.0, 0.5], duration=1.0, n_steps=100)
    theta = np.random.default_rng(2).normal(0, 100, d.n_params)
    t, y_euler = H.explicit_euler(d, theta, 0.01)
    np.testing.assert_allclose(t, d.times, rtol=1e-12)
    y, _, _ = H.rhythmic_closed_form(d, theta, t)
    amplitude = 0.5 * np.ptp(y, axis=0)
    euler_err = np.max(np.abs(y_euler - y) / amplitude)
    dmp_err = np.max(np.abs(d.rollouts(theta).positions[0] - y) / amplitude)
    print(f"explicit Euler error {euler_err:.3g} of the amplitude, the DMP's {dmp_err:.3g}")
    assert euler_err > 1e-2  # several per cent at least (measured ~25 %)
    assert dmp_err < 1e-3 * euler_err


@pytest.mark.parametrize("tau", [1.0, 0.75])
def test_rhythmic_is_periodic_after_the_transient(tau):
    """Late in a 3 s movement, y(t + P) = y(t) with P = 2πτ/ω; half a period is not a period."""
    n_steps = 900 if tau == 1.0 else 300  # P is a whole number of steps: 100 (τ=1) or 25 (τ=0.75)
    d = RhythmicDmp(goal=[0.0, 0.5], tau=tau, duration=3.0, n_steps=n_steps)
    lag = int(round(d.period / d.dt))
    assert lag * d.dt == pytest.approx(d.period, rel=1e-12)
    theta = np.random.default_rng(7).normal(0, 100, d.n_params)
    y = d.rollouts(theta).positions[0]
    amplitude = 0.5 * np.ptp(y[n_steps // 2 :], axis=0)
    late = d.times >= 2.0
    idx = np.flatnonzero(late)[: len(d.times) - lag - np.flatnonzero(late)[0]]
    shifted = np.max(np.abs(y[idx + lag] - y[idx]) / amplitude)
    assert shifted < 1e-3
    half = np.max(np.abs(y[idx + lag // 2] - y[idx]) / amplitude) if lag % 2 == 0 else None
    if half is not None:
        assert half > 0.1
    # early on, the transient is visible: the movement started at rest on its baseline
    early = np.max(np.abs(y[lag : 2 * lag] - y[:lag]) / amplitude)
    assert early > 10 * shifted


@pytest.mark.parametrize("centered", [False, True])
def test_rhythmic_mean_over_a_late_period_is_baseline_plus_mean_forcing_over_alpha_beta(centered):
    """In steady state, mean(y) over a period = g + mean(f)/(α_y β); it equals g exactly when the
    forcing has zero mean (θ minus its mean: every kernel has mean 1/D over a period)."""
    d = RhythmicDmp(goal=[0.2, -0.4], amplitude_scale=[1.0, 2.5], duration=3.0, n_steps=900)
    theta = np.random.default_rng(11).normal(60, 50, (2, d.n_kernels))
    if centered:
        theta = theta - theta.mean(axis=1, keepdims=True)
    theta = theta.reshape(-1)
    y = d.rollouts(theta).positions[0]
    lag = int(round(d.period / d.dt))
    last = y[-lag:]  # the last full period (t in (2.667, 3])
    grid = d.period * np.arange(4096) / 4096
    mean_f = H.forcing_on_grid(d, theta, grid).mean(axis=0)
    expected = d.goal + mean_f / (d.alpha_y * d.beta)
    amplitude = 0.5 * np.ptp(last, axis=0)
    np.testing.assert_array_less(np.abs(last.mean(axis=0) - expected), 1e-3 * amplitude)
    if centered:
        np.testing.assert_allclose(mean_f, 0.0, atol=1e-9 * np.abs(theta).max())
        np.testing.assert_array_less(np.abs(last.mean(axis=0) - d.goal), 1e-3 * amplitude)
    else:  # the offset is real and much larger than the tolerance
        assert np.all(np.abs(expected - d.goal) > 1e-2 * amplitude)


# ---------------------------------------------------------------------------------------------
# Fast path (rollouts) against the reference integration (integrate)
# ---------------------------------------------------------------------------------------------
def _make(kind, J, D, **kw):
    if kind == "discrete":
        return DiscreteDmp(
            start=np.linspace(0, 1, J), goal=np.linspace(0, 1, J) + np.arange(1, J + 1), n_kernels=D, **kw
        )
    return RhythmicDmp(goal=np.linspace(-0.5, 0.5, J), amplitude_scale=np.arange(1, J + 1) * 0.7, n_kernels=D, **kw)


def _assert_close_rollouts(a, b, tol):
    for name in ("positions", "velocities", "accelerations"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape
        scale = max(np.max(np.abs(y - (y[:, :1] if name == "positions" else 0))), 1e-300)
        err = np.max(np.abs(x - y)) / scale
        assert err < tol, f"{name}: fast path differs from integrate by {err:.3g} of the amplitude"


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
@pytest.mark.parametrize("J", [1, 2, 3])
@pytest.mark.parametrize("D", [1, 5, 10])
def test_fast_path_equals_integration_constant_theta(kind, J, D):
    d = _make(kind, J, D)
    theta = np.random.default_rng(J * 10 + D).normal(0, 80, (4, d.n_params))
    _assert_close_rollouts(d.rollouts(theta), d.integrate(theta), 1e-9)


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
@pytest.mark.parametrize("J", [1, 2, 3])
@pytest.mark.parametrize("D", [1, 5, 10])
def test_fast_path_equals_integration_per_step_theta(kind, J, D):
    d = _make(kind, J, D, n_steps=60, duration=0.6)
    theta = np.random.default_rng(J * 10 + D + 1).normal(0, 80, (3, d.n_steps, d.n_params))
    _assert_close_rollouts(d.rollouts(theta), d.integrate(theta), 1e-9)


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
def test_per_step_theta_constant_in_time_equals_constant_theta(kind):
    d = _make(kind, 2, 10)
    theta = np.random.default_rng(0).normal(0, 80, (3, d.n_params))
    per = np.repeat(theta[:, None, :], d.n_steps, axis=1)
    _assert_close_rollouts(d.rollouts(per), d.rollouts(theta), 1e-10)


def test_per_step_theta_is_held_over_its_step():
    """A weight active in step j only affects the movement from t_{j−1} on (causality)."""
    d = _make("discrete", 1, 5)
    theta = np.zeros((1, d.n_steps, d.n_params))
    j = 40
    theta[0, j] = 100.0
    r = d.rollouts(theta)
    free = d.rollouts(np.zeros(d.n_params))
    np.testing.assert_array_equal(r.positions[0, :j], free.positions[0, :j])
    assert np.all(np.abs(r.positions[0, j:] - free.positions[0, j:]) > 0)


# ---------------------------------------------------------------------------------------------
# Batch invariance: a rollout's numbers do not depend on the batch it is computed in
# ---------------------------------------------------------------------------------------------
BATCH_SIZES = (1, 2, 3, 4, 7, 16, 50, 100)


def _bitwise_rows(d, theta):
    full = d.rollouts(theta)
    bad = []
    for i in range(theta.shape[0]):
        one = d.rollouts(theta[i : i + 1])
        for name in ("positions", "velocities", "accelerations"):
            if not np.array_equal(getattr(one, name)[0], getattr(full, name)[i]):
                bad.append((i, name))
    return bad


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
@pytest.mark.parametrize("J", [1, 3])
def test_batch_invariance_constant_theta_bit_for_bit(kind, J):
    d = _make(kind, J, 10)
    rng = np.random.default_rng(J)
    for K in BATCH_SIZES:
        theta = rng.normal(0, 100, (K, d.n_params))
        assert _bitwise_rows(d, theta) == [], f"K={K}"
        # and any split of the batch gives the same rows
        cut = K // 2
        if cut:
            parts = np.concatenate([d.rollouts(theta[:cut]).positions, d.rollouts(theta[cut:]).positions])
            assert np.array_equal(parts, d.rollouts(theta).positions)


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
@pytest.mark.parametrize("J", [1, 2])
def test_batch_invariance_per_step_theta_bit_for_bit(kind, J):
    """pi2 explores per time step, so its rollouts go through the (K, N, P) path: the same seed
    must give the same costs whether the K rollouts run in one call or split over executors."""
    d = _make(kind, J, 10)
    rng = np.random.default_rng(J + 7)
    failures = {}
    for K in BATCH_SIZES:
        theta = rng.normal(0, 100, (K, d.n_steps, d.n_params))
        bad = _bitwise_rows(d, theta)
        if bad:
            failures[K] = f"{len({i for i, _ in bad})}/{K} rows"
    assert not failures, f"rows that differ from the single-rollout result, by batch size: {failures}"


@pytest.mark.parametrize("name", H.TASK_NAMES)
@pytest.mark.parametrize("per_step", [False, True])
def test_task_costs_are_batch_invariant_bit_for_bit(name, per_step):
    task = H.cached_task(name)
    rng = np.random.default_rng(99)
    for K in (2, 5, 50):
        shape = (K, task.n_steps, task.n_params) if per_step else (K, task.n_params)
        theta = rng.normal(0, 100, shape)
        _, full = task.evaluate(theta)
        single = np.concatenate([task.evaluate(theta[i : i + 1])[1] for i in range(K)])
        n_diff = int(np.sum(single != full))
        assert n_diff == 0, f"K={K}: {n_diff} of {single.size} costs differ when evaluated one by one"


# ---------------------------------------------------------------------------------------------
# Shapes, sample times, affinity in θ
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
def test_output_shapes_and_sample_times(kind):
    d = _make(kind, 3, 6, n_steps=40, duration=0.8)
    np.testing.assert_allclose(d.times, (np.arange(40) + 1) * 0.8 / 40, rtol=1e-15)
    assert d.n_params == 18
    for theta, K in ((np.zeros(18), 1), (np.zeros((5, 18)), 5), (np.zeros((2, 40, 18)), 2)):
        for r in (d.rollouts(theta), d.integrate(theta)):
            for arr in (r.positions, r.velocities, r.accelerations):
                assert arr.shape == (K, 40, 3)
    assert d.basis().shape == (40, 3, 6)
    with pytest.raises(ValueError, match=r"theta must have shape .*P = J·D = 18.*N = 40.*\(5, 17\)"):
        d.rollouts(np.zeros((5, 17)))
    with pytest.raises(ValueError, match="theta"):
        d.rollouts(np.zeros((2, 39, 18)))


@pytest.mark.parametrize("kind", ["discrete", "rhythmic"])
@pytest.mark.parametrize("per_step", [False, True])
def test_rollouts_are_affine_in_theta(kind, per_step):
    d = _make(kind, 2, 10)
    rng = np.random.default_rng(4)
    shape = (3, d.n_steps, d.n_params) if per_step else (3, d.n_params)
    t1, t2 = rng.normal(0, 100, shape), rng.normal(0, 100, shape)
    for a in (0.3, -1.7, 2.5):
        mix = d.rollouts(a * t1 + (1 - a) * t2)
        r1, r2 = d.rollouts(t1), d.rollouts(t2)
        for name in ("positions", "velocities", "accelerations"):
            lhs = getattr(mix, name)
            rhs = a * getattr(r1, name) + (1 - a) * getattr(r2, name)
            scale = np.max(np.abs(getattr(r1, name))) + np.max(np.abs(getattr(r2, name)))
            assert np.max(np.abs(lhs - rhs)) < 1e-12 * abs(a) * scale + 1e-12 * scale


def test_basis_is_the_forcing_per_unit_weight():
    for d in (_make("discrete", 2, 5), _make("rhythmic", 2, 5)):
        theta = np.random.default_rng(1).normal(size=d.n_params)
        f = np.einsum("ijd,jd->ij", d.basis(), theta.reshape(2, 5))
        np.testing.assert_allclose(f, H.forcing_on_grid(d, theta, d.times), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize(
    "bad",
    [dict(tau=0.0), dict(tau=-1.0), dict(duration=float("nan")), dict(n_steps=1), dict(n_kernels=0), dict(substeps=0)],
)
def test_bad_dmp_arguments_raise_naming_the_argument(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        DiscreteDmp(start=[0.0], goal=[1.0], **bad)
    with pytest.raises(ValueError, match=name):
        RhythmicDmp(goal=[0.0], **bad)


@pytest.mark.parametrize("dmp", [DiscreteDmp(start=[0.0, 0.5], goal=[1.0, -1.0]), RhythmicDmp(goal=[0.2, 0.0])])
def test_free_motion_is_the_theta_zero_movement_and_rollouts_are_affine_around_it(dmp):
    """y_free (dmp.free_motion, 3 × N × J) is integrate(θ = 0); any θ gives y_free + s ⊙ Φθ."""
    r0 = dmp.integrate(np.zeros(dmp.n_params))
    free = dmp.free_motion
    assert free.shape == (3, dmp.n_steps, dmp.n_dofs)
    np.testing.assert_array_equal(free, np.stack([r0.positions[0], r0.velocities[0], r0.accelerations[0]]))
    theta = np.random.default_rng(0).normal(size=dmp.n_params)
    y = dmp.integrate(theta).positions[0]
    phi_theta = dmp.response[0] @ theta.reshape(dmp.n_dofs, dmp.n_kernels).T  # (N, J)
    np.testing.assert_allclose(y, free[0] + dmp.scale * phi_theta, atol=1e-9)

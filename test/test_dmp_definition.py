"""The DMPs pinned to their definition (Ijspeert et al. 2013, with the paper's constants), computed
here from the formulas written out below and never from the package's own centres, widths, phase
or kernels, so that a wrong width convention, a lost τ or a wrong centre fails a test.

Discrete DMP (point attractor), the paper's α_x = 25/3, α_y = 25, β = 25/4:

    canonical system     τ ẋ = −α_x x,  x(0) = 1         ⇒  x(t) = exp(−α_x t / τ)
    centres              c_d = exp(−α_x t_d / τ),  t_d = d·T/(D − 1),  d = 0 … D−1
    widths               h_d = 1 / (c_{d+1} − c_d)²  (d < D − 1),  h_{D−1} = h_{D−2}
    kernels              ψ_d(x) = exp(−h_d (x − c_d)²)
    forcing              f_j(t) = x (g_j − y0_j) Σ_d ψ_d θ_{j,d} / Σ_d ψ_d

Rhythmic DMP (limit cycle), the paper's ω = 6π, α_y = 25/3, β = 25/4:

    phase                φ(t) = ω t / τ
    centres, width       c_d = 2π d / D,  h = D
    kernels              ψ_d(φ) = exp(h (cos(φ − c_d) − 1))     (von Mises)
    forcing              f_j(t) = r_j Σ_d ψ_d θ_{j,d} / Σ_d ψ_d

Both:  τ ż = α_y (β (g − y) − z) + f,  τ ẏ = z, started at rest at y0 (rhythmic: at g).
"""

from __future__ import annotations

import math

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import DiscreteDmp, RhythmicDmp
from dmp_executor.optimum import exact_optimum

ALPHA_X = 25.0 / 3.0
ALPHA_Y_DISCRETE, ALPHA_Y_RHYTHMIC, BETA = 25.0, 25.0 / 3.0, 25.0 / 4.0
OMEGA = 6.0 * math.pi

# (τ, T, D): the paper's case and two with τ ≠ 1 (one slower, one faster than real time)
DISCRETE_CASES = [(1.0, 1.0, 10), (0.7, 1.5, 10), (1.3, 0.8, 6)]
RHYTHMIC_CASES = [(1.0, 1.0, 10), (1.3, 2.0, 10), (0.6, 1.0, 7)]


# ---------------------------------------------------------------------------------------------
# The definitions, written out (plain loops over scalars; nothing taken from the package)
# ---------------------------------------------------------------------------------------------
def ref_discrete_phase(t: float, tau: float) -> float:
    return math.exp(-ALPHA_X * t / tau)


def ref_discrete_centres_widths(tau: float, T: float, D: int) -> tuple[list[float], list[float]]:
    centres = [math.exp(-ALPHA_X * (d * T / (D - 1)) / tau) for d in range(D)]
    widths = [1.0 / (centres[d + 1] - centres[d]) ** 2 for d in range(D - 1)]
    widths.append(widths[-1])
    return centres, widths


def ref_discrete_kernels(t: float, tau: float, T: float, D: int) -> list[float]:
    """b_d(t) = x ψ_d / Σ ψ: the factor of θ_{j,d} in f_j / (g_j − y0_j)."""
    x = ref_discrete_phase(t, tau)
    c, h = ref_discrete_centres_widths(tau, T, D)
    psi = [math.exp(-h[d] * (x - c[d]) ** 2) for d in range(D)]
    return [x * p / sum(psi) for p in psi]


def ref_discrete_forcing(t, tau, T, start, goal, theta) -> list[float]:
    J, D = len(start), len(theta) // len(start)
    b = ref_discrete_kernels(t, tau, T, D)
    return [(goal[j] - start[j]) * sum(b[d] * theta[j * D + d] for d in range(D)) for j in range(J)]


def ref_rhythmic_phase(t: float, tau: float) -> float:
    return OMEGA * t / tau


def ref_rhythmic_kernels(t: float, tau: float, D: int) -> list[float]:
    phi = ref_rhythmic_phase(t, tau)
    h = float(D)
    psi = [math.exp(h * (math.cos(phi - 2.0 * math.pi * d / D) - 1.0)) for d in range(D)]
    return [p / sum(psi) for p in psi]


def ref_rhythmic_forcing(t, tau, scale, theta) -> list[float]:
    J, D = len(scale), len(theta) // len(scale)
    b = ref_rhythmic_kernels(t, tau, D)
    return [scale[j] * sum(b[d] * theta[j * D + d] for d in range(D)) for j in range(J)]


def ref_trajectory(forcing, *, y0, g, tau, alpha_y, T, n_steps, substeps=40):
    """Positions (N, J) at t_i = (i + 1)·T/N of τ ż = α_y(β(g − y) − z) + f(t), τ ẏ = z from rest at
    y0, by classical RK4 with the forcing evaluated at the exact stage times (an integrator of
    this test's own, with 4× the package's substeps)."""
    y0, g = np.asarray(y0, float), np.asarray(g, float)

    def deriv(t, y, z):
        f = np.asarray(forcing(t))
        return z / tau, (alpha_y * (BETA * (g - y) - z) + f) / tau

    h = T / n_steps / substeps
    y, z, t, out = y0.copy(), np.zeros_like(y0), 0.0, []
    for _ in range(n_steps):
        for _ in range(substeps):
            k1y, k1z = deriv(t, y, z)
            k2y, k2z = deriv(t + h / 2, y + h / 2 * k1y, z + h / 2 * k1z)
            k3y, k3z = deriv(t + h / 2, y + h / 2 * k2y, z + h / 2 * k2z)
            k4y, k4z = deriv(t + h, y + h * k3y, z + h * k3z)
            y = y + h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
            z = z + h / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
            t += h
        out.append(y.copy())
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# Discrete DMP
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [1.0, 0.7, 1.3, 2.5])
def test_discrete_phase_is_the_canonical_systems_solution_for_any_tau(tau):
    d = DiscreteDmp(start=[0.0], goal=[1.0], tau=tau, duration=1.5, n_steps=150)
    t = np.linspace(0.0, 1.5, 301)
    np.testing.assert_allclose(d.phase(t), [ref_discrete_phase(s, tau) for s in t], rtol=1e-14, atol=0)
    # and it solves τ ẋ = −α_x x (central differences, not the closed form): x(0) = 1
    assert d.phase(np.array(0.0)) == 1.0
    e = 1e-5
    dx = (d.phase(t[1:-1] + e) - d.phase(t[1:-1] - e)) / (2 * e)
    np.testing.assert_allclose(tau * dx, -ALPHA_X * d.phase(t[1:-1]), rtol=1e-8)


@pytest.mark.parametrize("tau, T, D", DISCRETE_CASES)
def test_discrete_centres_and_widths_follow_the_definition(tau, T, D):
    d = DiscreteDmp(start=[0.0, 1.0], goal=[1.0, -1.0], tau=tau, duration=T, n_steps=int(round(100 * T)), n_kernels=D)
    c, h = ref_discrete_centres_widths(tau, T, D)
    np.testing.assert_allclose(d.centers, c, rtol=1e-14, atol=0)
    np.testing.assert_allclose(d.widths, h, rtol=1e-12, atol=0)
    # the first centre is where the movement starts (x = 1), the last where it ends (x(T))
    assert d.centers[0] == 1.0 and d.centers[-1] == pytest.approx(ref_discrete_phase(T, tau), rel=1e-14)


@pytest.mark.parametrize("tau, T, D", DISCRETE_CASES)
def test_discrete_kernels_follow_the_definition(tau, T, D):
    d = DiscreteDmp(start=[0.0], goal=[1.0], tau=tau, duration=T, n_steps=int(round(100 * T)), n_kernels=D)
    t = np.linspace(0.0, T, 173)
    ref = np.array([ref_discrete_kernels(s, tau, T, D) for s in t])
    # values ≤ 1; the tiniest (exp(−600)) carry the rounding of their large exponent
    np.testing.assert_allclose(d.kernels(t), ref, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("tau", [1.0, 0.8])
def test_one_discrete_forcing_term_and_its_trajectory_follow_the_definition(tau):
    """f at the sample times from the basis, and the whole movement (driven by the forcing of the
    definition through this test's own integrator), for random weights of the paper's scale."""
    start, goal, T, N = [0.0, 0.5, -0.2], [1.0, -0.5, 0.6], 1.0, 100
    d = DiscreteDmp(start=start, goal=goal, tau=tau, duration=T, n_steps=N)
    theta = np.random.default_rng(13).normal(0.0, 100.0, d.n_params)
    ref_f = np.array([ref_discrete_forcing(s, tau, T, start, goal, theta) for s in d.times])
    pkg_f = np.einsum("ijd,jd->ij", d.basis(), theta.reshape(3, 10))
    np.testing.assert_allclose(pkg_f, ref_f, rtol=1e-11, atol=1e-11 * np.abs(ref_f).max())
    y = ref_trajectory(
        lambda s: ref_discrete_forcing(s, tau, T, start, goal, theta),
        y0=start,
        g=goal,
        tau=tau,
        alpha_y=ALPHA_Y_DISCRETE,
        T=T,
        n_steps=N,
    )
    span = np.ptp(y, axis=0)
    assert np.all(span > 0.1)  # the weights shape the movement visibly
    assert np.max(np.abs(d.rollouts(theta).positions[0] - y) / span) < 1e-7


# ---------------------------------------------------------------------------------------------
# Rhythmic DMP
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [1.0, 1.3, 0.6])
def test_rhythmic_phase_is_omega_t_over_tau(tau):
    d = RhythmicDmp(goal=[0.0], tau=tau)
    t = np.linspace(0.0, 2.0, 201)
    np.testing.assert_allclose(d.phase(t), [ref_rhythmic_phase(s, tau) for s in t], rtol=1e-14, atol=0)
    assert d.period == pytest.approx(2.0 * math.pi * tau / OMEGA, rel=1e-15)


@pytest.mark.parametrize("tau, T, D", RHYTHMIC_CASES)
def test_rhythmic_centres_width_and_kernels_follow_the_definition(tau, T, D):
    d = RhythmicDmp(goal=[0.0], tau=tau, duration=T, n_steps=int(round(100 * T)), n_kernels=D)
    np.testing.assert_allclose(d.centers, [2.0 * math.pi * k / D for k in range(D)], rtol=1e-15, atol=0)
    assert d.width == float(D)
    t = np.linspace(0.0, T, 211)
    ref = np.array([ref_rhythmic_kernels(s, tau, D) for s in t])
    # values ≤ 1; the tiniest (exp(−600)) carry the rounding of their large exponent
    np.testing.assert_allclose(d.kernels(t), ref, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("tau", [1.0, 1.2])
def test_one_rhythmic_forcing_term_and_its_trajectory_follow_the_definition(tau):
    g, r, T, N = [0.2, -0.4], [1.0, 2.5], 1.0, 100
    d = RhythmicDmp(goal=g, amplitude_scale=r, tau=tau, duration=T, n_steps=N)
    theta = np.random.default_rng(17).normal(0.0, 300.0, d.n_params)
    ref_f = np.array([ref_rhythmic_forcing(s, tau, r, theta) for s in d.times])
    pkg_f = np.einsum("ijd,jd->ij", d.basis(), theta.reshape(2, 10))
    np.testing.assert_allclose(pkg_f, ref_f, rtol=1e-11, atol=1e-11 * np.abs(ref_f).max())
    y = ref_trajectory(
        lambda s: ref_rhythmic_forcing(s, tau, r, theta), y0=g, g=g, tau=tau, alpha_y=ALPHA_Y_RHYTHMIC, T=T, n_steps=N
    )
    span = np.ptp(y, axis=0)
    assert np.all(span > 0.1)
    assert np.max(np.abs(d.rollouts(theta).positions[0] - y) / span) < 1e-7


# ---------------------------------------------------------------------------------------------
# The figure docs/results/paper.md states at the exact optimum, computed
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", H.RHYTHMIC_TASKS)
def test_at_the_exact_optimum_the_rhythmic_extrema_are_missed_by_a_tenth_of_the_amplitude(name):
    """docs/results/paper.md: "the rhythmic extrema [are missed] by 10 % of the amplitude (20 % of the
    half-amplitude)".  Every term of eq. (2) is homogeneous of degree 2 in (q − g, θ), so θ* scales
    with the amplitude A and the miss is the same fraction of A in every DOF.  Phase-0 (q_max =
    g + A/2) and phase-π (q_min = g − A/2) samples are computed here from φ = 6π t."""
    task = H.cached_task(name)
    p = H.task_params(name)
    g, A = np.array(p["task.baseline"]), np.array(p["task.amplitude"])
    t = (np.arange(100) + 1) / 100.0
    phase = (OMEGA * t) % (2 * math.pi)
    dist = np.minimum(phase, 2 * math.pi - phase)  # to 0 mod 2π
    at_max = np.flatnonzero(dist <= 0.5 * OMEGA / 100 + 1e-12)
    at_min = np.flatnonzero(np.abs(phase - math.pi) <= 0.5 * OMEGA / 100 + 1e-12)
    np.testing.assert_array_equal(at_max, [32, 66, 99])  # t = 0.33, 0.67, 1.00 s
    np.testing.assert_array_equal(at_min, [16, 49, 82])  # t = 0.17, 0.50, 0.83 s
    q = task.evaluate(exact_optimum(task).theta[None])[0].positions[0]
    miss = np.maximum(np.abs(q[at_max] - (g + A / 2)).max(axis=0), np.abs(q[at_min] - (g - A / 2)).max(axis=0))
    frac = miss / A
    print(f"{name}: extremum miss / amplitude per DOF = {np.round(frac, 4).tolist()}")
    np.testing.assert_allclose(frac, frac[0], rtol=1e-6)  # the same fraction in every DOF
    assert 0.095 < frac[0] < 0.11  # about 10 % of the amplitude (measured 0.1013) ...
    assert 0.19 < 2 * frac[0] < 0.22  # ... i.e. about 20 % of the half-amplitude, not 10 %

"""Shared helpers of the core test suite (test_dmp, test_costs, test_tasks, test_optimum,
test_learners, test_experiment): the four reference tasks, closed-form solutions of the DMP's
linear ODE, and cost functions written out independently of the code under test.

Everything here is numpy only and deliberately avoids the core's own helpers (no fast path,
no ``cost_terms``), so that the tests compare the core with an independent computation.

The ODE of both DMP kinds (transformation_system.py):

    τ ż = α_y (β (g − y) − z) + f(t),   τ ẏ = z.

With u = y − g and v = ẏ = z/τ this is the linear system

    d/dt [u, v] = A [u, v] + [0, f(t)/τ²],   A = [[0, 1], [−α_y β/τ², −α_y/τ]].
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from dmp_executor.task import Task

# ---------------------------------------------------------------------------------------------
# The four reference tasks: the values of config/{discrete,rhythmic}_{2,3}d.yaml (as of this
# writing), as plain dicts the way Task.from_params takes them, so the suite does not depend on the
# files (test_tasks checks the files themselves when they exist).
# ---------------------------------------------------------------------------------------------
TASK_PARAMS: dict[str, dict] = {
    "discrete_2d": {
        "task.name": "discrete_2d",
        "task.kind": "discrete",
        "task.joint_names": ["joint_x", "joint_y"],
        "task.start": [0.0, 0.0],
        "task.goal": [1.0, 1.0],
        "task.via_point": [0.5, 0.2],
        "task.via_time": 0.3,
        "task.n_kernels": 10,
        "task.n_steps": 100,
    },
    "discrete_3d": {
        "task.name": "discrete_3d",
        "task.kind": "discrete",
        "task.joint_names": ["joint_x", "joint_y", "joint_z"],
        "task.start": [0.0, 0.0, 0.0],
        "task.goal": [1.0, 0.5, 0.8],
        "task.via_point": [0.3, 0.7, 0.2],
        "task.via_time": 0.3,
        "task.n_kernels": 10,
        "task.n_steps": 100,
    },
    "rhythmic_2d": {
        "task.name": "rhythmic_2d",
        "task.kind": "rhythmic",
        "task.joint_names": ["joint_x", "joint_y"],
        "task.baseline": [0.0, 0.0],
        "task.amplitude": [1.0, 0.5],
        "task.n_kernels": 10,
        "task.n_steps": 100,
    },
    "rhythmic_3d": {
        "task.name": "rhythmic_3d",
        "task.kind": "rhythmic",
        "task.joint_names": ["joint_x", "joint_y", "joint_z"],
        "task.baseline": [0.0, 0.5, -0.5],
        "task.amplitude": [1.0, 0.6, 0.4],
        "task.n_kernels": 10,
        "task.n_steps": 100,
    },
}
TASK_NAMES = tuple(TASK_PARAMS)
DISCRETE_TASKS = tuple(n for n in TASK_NAMES if n.startswith("discrete"))
RHYTHMIC_TASKS = tuple(n for n in TASK_NAMES if n.startswith("rhythmic"))
VARIANT_NAMES = ("pi2", "pi2-cma", "pibb", "pibb-cma", "cma-es", "lq-cma-es")


def task_params(name: str) -> dict:
    """A fresh copy of the parameters of a reference task."""
    return copy.deepcopy(TASK_PARAMS[name])


@functools.cache
def cached_task(name: str) -> Task:
    """A reference task, built once per test session (its fast-path matrices are cached on the
    DMP, so sharing it saves most of the suite's set-up time).  Do not mutate it."""
    return Task.from_params(task_params(name))


def total_cost(task: Task, theta) -> np.ndarray:
    """Σ_i C_{k,i} for θ of shape (K, P) or (K, N, P) through the task's own pipeline."""
    return task.evaluate(theta)[1].sum(axis=1)


# ---------------------------------------------------------------------------------------------
# Closed forms of the linear ODE
# ---------------------------------------------------------------------------------------------
def system_matrix(alpha_y: float, beta: float, tau: float) -> np.ndarray:
    return np.array([[0.0, 1.0], [-alpha_y * beta / tau**2, -alpha_y / tau]])


def expm2(A: np.ndarray, t) -> np.ndarray:
    """exp(A t) for a real 2x2 matrix A and times t (any shape) → t.shape + (2, 2).

    Cayley-Hamilton: with s = tr(A)/2 and q = sqrt(s² − det A) (complex),
    exp(A t) = e^{s t} [cosh(q t) I + sinh(q t)/q (A − s I)]; sinh(q t)/q → t as q → 0 (the
    critically damped case).
    """
    t = np.asarray(t, dtype=float)
    s = 0.5 * np.trace(A)
    q = np.sqrt(complex(s * s - np.linalg.det(A)))
    qt = q * t
    ch = np.cosh(qt)
    if abs(q) * max(1.0, float(np.max(np.abs(t)))) < 1e-6:
        sh = t * (1.0 + qt**2 / 6.0)  # series of sinh(qt)/q
    else:
        sh = np.sinh(qt) / q
    eye = np.eye(2)
    M = ch[..., None, None] * eye + sh[..., None, None] * (A - s * eye)
    return np.real(np.exp(s * t)[..., None, None] * M)


def discrete_zero_weight(y0, g, t, *, alpha_y: float = 25.0, tau: float = 1.0) -> np.ndarray:
    """Critically damped (α_y β = (α_y/2)²), at rest at y0 at t = 0, no forcing:
    y(t) = g + (y0 − g)(1 + (α_y/2) t/τ) e^{−(α_y/2) t/τ}, shape t.shape + (J,)."""
    y0, g = np.asarray(y0, float), np.asarray(g, float)
    a = 0.5 * alpha_y * np.asarray(t, float)[..., None] / tau
    return g + (y0 - g) * (1.0 + a) * np.exp(-a)


def forcing_on_grid(dmp, theta, t) -> np.ndarray:
    """f_j(t) = s_j Σ_d b_d(t) θ_{j,d} for a constant θ (P,), shape t.shape + (J,)."""
    th = np.asarray(theta, float).reshape(dmp.n_dofs, dmp.n_kernels)
    b = dmp.kernels(np.asarray(t, float))  # (..., D)
    return dmp.scale * np.einsum("...d,jd->...j", b, th)


def rhythmic_closed_form(dmp, theta, t, *, samples_per_period: int = 4096):
    """Exact positions, velocities and accelerations (each t.shape + (J,)) of a rhythmic DMP with
    constant weights θ, starting at rest on its baseline.

    The forcing is periodic in φ = ω t/τ: f(t) = Σ_n F_n e^{i n ω t/τ}, F_n from an FFT of f over
    one period (it is smooth, so its coefficients decay fast).  Writing u = y − g,
    τ² ü + α_y τ u̇ + α_y β u = f, so harmonic n has the steady-state response
    U_n = F_n / (α_y β − n² ω² + i α_y n ω)   (τ cancels: the frequency is nω/τ),
    and the homogeneous solution exp(A t)(x(0) − x_p(0)) matches the initial rest state.
    """
    t = np.asarray(t, float)
    a, b, tau, w = dmp.alpha_y, dmp.beta, dmp.tau, dmp.omega
    M = samples_per_period
    period = 2.0 * np.pi * tau / w
    grid = period * np.arange(M) / M
    f = forcing_on_grid(dmp, theta, grid)  # (M, J)
    F = np.fft.fft(f, axis=0) / M  # (M, J)
    n = np.fft.fftfreq(M, d=1.0 / M)  # integer harmonics
    keep = np.abs(n) < M // 2  # drop the Nyquist bin (not symmetric)
    n, F = n[keep], F[keep]
    U = F / (a * b - (n * w) ** 2 + 1j * a * n * w)[:, None]  # (n, J)
    iw = 1j * n * w / tau  # d/dt of e^{i n ω t/τ}
    E = np.exp(np.multiply.outer(t, iw))  # t.shape + (n,)
    up = np.real(np.einsum("...n,nj->...j", E, U))
    vp = np.real(np.einsum("...n,nj->...j", E, U * iw[:, None]))
    u0 = np.real(U.sum(0))
    v0 = np.real((U * iw[:, None]).sum(0))
    Ex = expm2(system_matrix(a, b, tau), t)  # t.shape + (2, 2)
    x0 = -np.stack([u0, v0])  # x(0) − x_p(0) with x(0) = 0: (2, J)
    xh = np.einsum("...ab,bj->...aj", Ex, x0)
    u = up + xh[..., 0, :]
    v = vp + xh[..., 1, :]
    fo = forcing_on_grid(dmp, theta, t)
    acc = (fo - a * tau * v - a * b * u) / tau**2
    return dmp.goal + u, v, acc


def duhamel(dmp, theta, *, nodes: int = 16):
    """Exact positions, velocities, accelerations (N, J) at the DMP's sample times by variation of
    constants, for θ constant (P,) or per step (N, P) (θ_i held over (t_{i−1}, t_i]):

        x(t_i) = e^{A dt} x(t_{i−1}) + ∫_{t_{i−1}}^{t_i} e^{A (t_i − s)} [0, f(s)/τ²] ds,

    the integral by Gauss-Legendre quadrature (the forcing is smooth within a step).
    """
    N, J, D = dmp.n_steps, dmp.n_dofs, dmp.n_kernels
    th = np.asarray(theta, float)
    th = np.broadcast_to(th.reshape(1, J, D) if th.ndim == 1 else th.reshape(N, J, D), (N, J, D))
    a, b, tau, dt = dmp.alpha_y, dmp.beta, dmp.tau, dmp.dt
    A = system_matrix(a, b, tau)
    step = expm2(A, dt)
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    x = np.stack([dmp.start - dmp.goal, dmp.initial_velocity()])  # (2, J)
    pos, vel, acc = [], [], []
    for i in range(N):
        t0 = i * dt
        s = t0 + 0.5 * dt * (xg + 1.0)
        ws = 0.5 * dt * wg
        bk = dmp.kernels(s)  # (nodes, D)
        f = dmp.scale * np.einsum("nd,jd->nj", bk, th[i])  # (nodes, J)
        kern = expm2(A, t0 + dt - s)  # (nodes, 2, 2)
        x = step @ x + np.einsum("n,na,nj->aj", ws, kern[:, :, 1], f) / tau**2
        fe = dmp.scale * (dmp.kernels(np.array(t0 + dt)) @ th[i].T)
        pos.append(dmp.goal + x[0])
        vel.append(x[1].copy())
        acc.append((fe - a * tau * x[1] - a * b * x[0]) / tau**2)
    return np.array(pos), np.array(vel), np.array(acc)


def explicit_euler(dmp, theta, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The naive alternative: explicit Euler of τ ż = α_y(β(g − y) − z) + f, τ ẏ = z at step dt,
    constant θ, forcing at the left end of each step.  Returns (times, positions (n, J))."""
    n = int(round(dmp.duration / dt))
    y = dmp.start.astype(float).copy()
    z = dmp.tau * dmp.initial_velocity()
    ts, ys = [], []
    for i in range(n):
        t = i * dt
        f = forcing_on_grid(dmp, theta, np.array(t))
        zd = (dmp.alpha_y * (dmp.beta * (dmp.goal - y) - z) + f) / dmp.tau
        yd = z / dmp.tau
        y, z = y + dt * yd, z + dt * zd
        ts.append((i + 1) * dt)
        ys.append(y.copy())
    return np.array(ts), np.array(ys)


# ---------------------------------------------------------------------------------------------
# The paper's costs, written out independently (plain loops over rollouts, steps and DOFs)
# ---------------------------------------------------------------------------------------------
def _theta_at(theta, k, i):
    th = np.asarray(theta, float)
    if th.ndim == 1:
        return th
    return th[k] if th.ndim == 2 else th[k, i]


def reference_via_point_cost(
    positions, accelerations, theta, *, via_index, via_point, q_e=1000.0, r_e=1.0, penalty=1e10
) -> np.ndarray:
    """Eq. (1) by loops: (K, N)."""
    K, N, J = positions.shape
    out = np.zeros((K, N))
    for k in range(K):
        for i in range(N):
            th = _theta_at(theta, k, i)
            c = 0.5 * q_e * float(np.dot(accelerations[k, i], accelerations[k, i]))
            c += 0.5 * r_e * float(np.dot(th, th))
            if i == via_index:
                d = positions[k, i] - np.asarray(via_point, float)
                c += penalty * float(np.dot(d, d))
            out[k, i] = c
    return out


def reference_amplitude_cost(
    positions, accelerations, theta, *, q_max, q_min, max_steps, min_steps, q_e=1000.0, r_e=1.0, penalty=1e10
) -> np.ndarray:
    """Eq. (2) as amplitude_cost.py reads it, by loops: (K, N)."""
    K, N, J = positions.shape
    out = np.zeros((K, N))
    max_steps, min_steps = set(int(i) for i in max_steps), set(int(i) for i in min_steps)
    for k in range(K):
        for i in range(N):
            th = _theta_at(theta, k, i)
            c = 0.5 * q_e * float(np.dot(accelerations[k, i], accelerations[k, i]))
            c += 0.5 * r_e * float(np.dot(th, th))
            for j in range(J):
                q = positions[k, i, j]
                if i in max_steps or q > q_max[j]:
                    c += penalty * (q - q_max[j]) ** 2
                if i in min_steps or q < q_min[j]:
                    c += penalty * (q - q_min[j]) ** 2
            out[k, i] = c
    return out


# ---------------------------------------------------------------------------------------------
# A plain ask/evaluate/tell loop (independent of pi2_learner.experiment), cached per session
# ---------------------------------------------------------------------------------------------
LEARN_UPDATES = 50
LEARN_ROLLOUTS = 50
LEARN_LAMBDA = 100.0


def learning_loop(
    task: Task,
    variant: str,
    *,
    updates: int,
    n_rollouts: int,
    lambda_init: float,
    seed,
    keep_samples: bool = False,
    **kwargs,
) -> dict:
    """Run ``updates`` updates; returns the noiseless cost of every iteration (U + 1 entries, the
    last from evaluating the final mean alone), the final mean, the learner, and optionally every
    batch of samples and costs."""
    from pi2_learner.experiment import learner_for_task

    learner = learner_for_task(task, variant, n_rollouts=n_rollouts, lambda_init=lambda_init, seed=seed, **kwargs)
    noiseless, samples_log, costs_log = [], [], []
    for _ in range(updates):
        samples = learner.ask()
        _, c = task.evaluate(samples)
        noiseless.append(float(c[0].sum()))
        if keep_samples:
            samples_log.append(samples)
            costs_log.append(c)
        learner.tell(samples, c)
    noiseless.append(float(task.evaluate(learner.mean[None])[1].sum()))
    return {
        "costs": np.array(noiseless),
        "mean": learner.mean.copy(),
        "learner": learner,
        "samples": samples_log,
        "batch_costs": costs_log,
    }


@functools.cache
def short_run(task_name: str, variant: str) -> dict:
    """The suite's standard short run (50 updates, K = 50, λ_init = 100, seed 0), shared by the
    learner, optimum and experiment tests."""
    return learning_loop(
        cached_task(task_name),
        variant,
        updates=LEARN_UPDATES,
        n_rollouts=LEARN_ROLLOUTS,
        lambda_init=LEARN_LAMBDA,
        seed=0,
    )

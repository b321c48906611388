"""The transformation system shared by discrete and rhythmic DMPs, and how it is integrated.

Notation (Ijspeert et al. 2013; André, Santos, Costa, eqs. and text):

    τ ż = α_y (β (g − y) − z) + f(t)        τ ẏ = z
    f_j(t) = s_j · Σ_d b_d(t) θ_{j,d} + (g_j − y0_j) · o(t)
             (b: normalised kernels of the phase, s_j: a scale, o: a θ-free term per unit of g − y0,
             zero unless the forcing scaling adds one; see ``discrete_dmp``)

J DOFs, D kernels per DOF, θ ∈ R^{J·D} ordered DOF-major (θ[j·D + d]).  The movement lasts T
seconds and is sampled at N points t_i = (i + 1)·T/N, i = 0 … N−1: the state after each of the N
steps.  Velocities are ẏ = z/τ and accelerations ÿ = ż/τ, evaluated from the ODE at t_i.

Integrator.  Explicit Euler at dt = 0.01 misses a 3 Hz oscillation by 25-31 % of its amplitude,
so every output step is split into ``substeps`` classical Runge-Kutta (RK4) steps with the forcing
evaluated at the exact stage times (the phase is known in closed form).  With the default 10
substeps the error is about 1e-9 of the amplitude for discrete and below 2e-8 for rhythmic
movements (the tests compare with closed forms; 1 substep gives 3.5e-5).  The parameters of step i
(θ_i, for exploration that changes at every step) are held over the interval (t_{i−1}, t_i].

Fast path.  The system is linear and the forcing is linear in θ, so every output is affine in θ:
y = y_free + s ⊙ (Φ θ) for θ constant in time, y = y_free + s ⊙ Σ_i H_i θ_i for θ per step.
Φ and H are computed once, by integrating unit inputs with the same RK4 scheme, so the fast path
equals the step-by-step integration to rounding.  With a goal per rollout g_k (goal learning) the
θ = 0 movement is affine in g_k too, y_free = y0 + (g_k − y0) ⊙ u with u the response to a unit
step of the goal (integrated once), and the scale s is that of g_k.  Each rollout's product with Φ or H is a
matrix product of its own (see ``_rowwise_matmul``), so a rollout's numbers do not depend on how
many rollouts share the call: the same seed gives the same costs, however the rollouts are split
between executors.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pi2_msgs_py.params import positive

__all__ = ["Rollouts", "TransformationSystem"]


@dataclass(frozen=True)
class Rollouts:
    """Integrated rollouts: positions, velocities and accelerations, each of shape (K, N, J)."""

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def _vector(name: str, value, n_dofs: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D list of numbers, got {value!r}")
    if n_dofs is not None and arr.size != n_dofs:
        raise ValueError(f"{name} must have {n_dofs} values (one per DOF), got {arr.size}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


class TransformationSystem:
    """Base of the DMPs: integration and the affine fast path.  Subclasses define the kernels."""

    def __init__(
        self,
        *,
        n_dofs: int,
        n_kernels: int = 10,
        n_steps: int = 100,
        duration: float = 1.0,
        tau: float = 1.0,
        alpha_y: float,
        beta: float,
        goal,
        start,
        substeps: int = 10,
    ) -> None:
        if int(n_dofs) != n_dofs or n_dofs < 1:
            raise ValueError(f"n_dofs must be an integer >= 1, got {n_dofs!r}")
        if int(n_kernels) != n_kernels or n_kernels < 1:
            raise ValueError(f"n_kernels (D) must be an integer >= 1, got {n_kernels!r}")
        if int(n_steps) != n_steps or n_steps < 2:
            raise ValueError(f"n_steps (N) must be an integer >= 2, got {n_steps!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.n_dofs = int(n_dofs)
        self.n_kernels = int(n_kernels)
        self.n_steps = int(n_steps)
        self.duration = positive("duration", duration)
        self.tau = positive("tau", tau)
        self.alpha_y = positive("alpha_y", alpha_y)
        self.beta = positive("beta", beta)
        self.goal = _vector("goal", goal, self.n_dofs)
        self.start = _vector("start", start, self.n_dofs)
        self.substeps = int(substeps)

    # -- to be defined by the DMP kind -------------------------------------------------------
    def kernels(self, t: np.ndarray) -> np.ndarray:
        """Normalised kernel activations b(t) of shape t.shape + (D,) (DOF-independent)."""
        raise NotImplementedError

    def phase(self, t: np.ndarray) -> np.ndarray:
        """The canonical variable at times t (x for discrete, φ for rhythmic)."""
        raise NotImplementedError

    def scale_for(self, goal: np.ndarray) -> np.ndarray:
        """s_j for the goal ``goal`` (..., J): the per-DOF factor of the forcing term."""
        raise NotImplementedError

    @property
    def scale(self) -> np.ndarray:
        """s_j, the per-DOF factor of the forcing term at the DMP's goal, shape (J,)."""
        return self.scale_for(self.goal)

    def goal_forcing(self, t: np.ndarray) -> np.ndarray | None:
        """o(t): the θ-free forcing per unit of g − y0 at times t (shape of t), or None when there is
        none (the default: the forcing vanishes at θ = 0)."""
        return None

    # -- derived -----------------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        """Size of θ: J·D."""
        return self.n_dofs * self.n_kernels

    @property
    def dt(self) -> float:
        return self.duration / self.n_steps

    @cached_property
    def times(self) -> np.ndarray:
        """Sample times t_i = (i + 1)·T/N, shape (N,)."""
        return self.dt * np.arange(1, self.n_steps + 1)

    def basis(self) -> np.ndarray:
        """The forcing basis at the sample times: f_j(t_i) = Σ_d basis[i, j, d] θ_{j,d}; (N, J, D)."""
        return self.kernels(self.times)[:, None, :] * self.scale[None, :, None]

    def check_theta(self, theta, *, name: str = "theta") -> tuple[np.ndarray, bool]:
        """θ as (K, J, D) or (K, N, J, D); the flag says whether it varies per time step."""
        arr = np.asarray(theta, dtype=float)
        P, N = self.n_params, self.n_steps
        if arr.ndim == 1:
            arr = arr[None]
        if arr.ndim == 2 and arr.shape[1] == P:
            return arr.reshape(arr.shape[0], self.n_dofs, self.n_kernels), False
        if arr.ndim == 3 and arr.shape[1:] == (N, P):
            return arr.reshape(arr.shape[0], N, self.n_dofs, self.n_kernels), True
        raise ValueError(
            f"{name} must have shape (P,), (K, P) or (K, N, P) with P = J·D = {P} and N = {N}, got shape {arr.shape}"
        )

    # -- reference integration ---------------------------------------------------------------
    def _stage_times(self) -> np.ndarray:
        """Times of the RK4 stages, shape (N, substeps, 3): start, middle and end of each substep."""
        h = self.dt / self.substeps
        t0 = np.arange(self.n_steps)[:, None] * self.dt + np.arange(self.substeps)[None, :] * h
        return t0[..., None] + np.array([0.0, 0.5 * h, h])

    def _rk4(self, forcing, y: np.ndarray, z: np.ndarray, goal: np.ndarray):
        """Integrate with forcing(i, m, stage) -> array like y; returns (y, z, ż) at the samples."""
        h, tau, a, b = self.dt / self.substeps, self.tau, self.alpha_y, self.beta

        def deriv(y, z, f):
            return z / tau, (a * (b * (goal - y) - z) + f) / tau

        ys, zs, zds = [], [], []
        for i in range(self.n_steps):
            for m in range(self.substeps):
                f0, f1, f2 = forcing(i, m, 0), forcing(i, m, 1), forcing(i, m, 2)
                k1y, k1z = deriv(y, z, f0)
                k2y, k2z = deriv(y + 0.5 * h * k1y, z + 0.5 * h * k1z, f1)
                k3y, k3z = deriv(y + 0.5 * h * k2y, z + 0.5 * h * k2z, f1)
                k4y, k4z = deriv(y + h * k3y, z + h * k3z, f2)
                y = y + h / 6.0 * (k1y + 2 * k2y + 2 * k3y + k4y)
                z = z + h / 6.0 * (k1z + 2 * k2z + 2 * k3z + k4z)
            ys.append(y)
            zs.append(z)
            zds.append(deriv(y, z, f2)[1])
        return np.stack(ys, 1), np.stack(zs, 1), np.stack(zds, 1)

    def initial_velocity(self) -> np.ndarray:
        """ẏ(0), shape (J,); at rest unless a subclass says otherwise."""
        return np.zeros(self.n_dofs)

    def check_goals(self, goal, k: int) -> np.ndarray:
        """A goal per rollout as (K, J) finite values; ValueError naming the shape otherwise."""
        arr = np.asarray(goal, dtype=float)
        if arr.ndim == 1:
            arr = arr[None]
        if arr.shape != (k, self.n_dofs) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"goal must be {k} rows of {self.n_dofs} finite values (one per DOF), got shape {arr.shape}"
            )
        return arr

    def integrate(self, theta, goal=None) -> Rollouts:
        """Step-by-step RK4 integration of K rollouts (the reference for the fast path).

        theta: (P,), (K, P) constant over the movement, or (K, N, P) one θ per time step.
        goal: None (the DMP's goal) or (K, J), one goal per rollout.
        """
        th, per_step = self.check_theta(theta)
        K = th.shape[0]
        stages = self._stage_times()
        b = self.kernels(stages)  # (N, M, 3, D)
        g = self.goal if goal is None else self.check_goals(goal, K)
        s = self.scale_for(g)  # (J,) or (K, J)
        o = self.goal_forcing(stages)  # (N, M, 3) or None
        amp = g - self.start

        def forcing(i, m, stage):
            w = th[:, i] if per_step else th  # (K, J, D)
            f = s * np.einsum("kjd,d->kj", w, b[i, m, stage])
            return f if o is None else f + amp * o[i, m, stage]

        y = np.broadcast_to(self.start, (K, self.n_dofs)).copy()
        z = np.broadcast_to(self.tau * self.initial_velocity(), (K, self.n_dofs)).copy()
        y, z, zd = self._rk4(forcing, y, z, g)
        return Rollouts(y, z / self.tau, zd / self.tau)

    # -- affine fast path --------------------------------------------------------------------
    @cached_property
    def free_motion(self) -> np.ndarray:
        """y_free: (3, N, J), position, velocity, acceleration of the θ = 0 movement (integrated once;
        every rollout is y_free + s ⊙ Φθ, see the module docstring)."""
        r = self.integrate(np.zeros(self.n_params))
        return np.stack([r.positions[0], r.velocities[0], r.accelerations[0]])

    @cached_property
    def goal_response(self) -> np.ndarray:
        """u: (3, N), position, velocity, acceleration of the θ = 0 movement from 0 at rest to the goal 1
        (with the θ-free forcing o(t) of one unit of g − y0); y_free = y0 + (g − y0) u for any goal."""
        o = self.goal_forcing(self._stage_times())

        def forcing(i, m, stage):
            return np.zeros((1, 1)) if o is None else np.full((1, 1), o[i, m, stage])

        if np.any(self.initial_velocity() != 0):
            raise ValueError("a goal per rollout needs a movement that starts at rest")
        y, z, zd = self._rk4(forcing, np.zeros((1, 1)), np.zeros((1, 1)), 1.0)
        return np.stack([y[0, :, 0], z[0, :, 0] / self.tau, zd[0, :, 0] / self.tau])

    def _unit_responses(self, per_step: bool) -> np.ndarray:
        """Responses of a unit-scale, zero-goal, at-rest system to unit kernel weights.

        per_step=False: (3, N, D), [:, i, d] the response at t_i to kernel d over the whole movement.
        per_step=True: (3, N, N, D), [:, i, j, d] the response at t_i to kernel d active in step j.
        """
        N, D = self.n_steps, self.n_kernels
        b = self.kernels(self._stage_times())  # (N, M, 3, D)
        if per_step:

            def forcing(i, m, stage):  # batch row j: the input is on only during step j
                f = np.zeros((N, D))
                f[i] = b[i, m, stage]
                return f

            zero = np.zeros((N, D))
        else:

            def forcing(i, m, stage):
                return b[i, m, stage][None]

            zero = np.zeros((1, D))
        y, z, zd = self._rk4(forcing, zero, zero, 0.0)  # each (batch, N_out, D)
        out = np.stack([y, z / self.tau, zd / self.tau])
        if per_step:
            return np.ascontiguousarray(out.transpose(0, 2, 1, 3))  # (3, N_out, N_in, D)
        return np.ascontiguousarray(out[:, 0])  # (3, N, D)

    @cached_property
    def response(self) -> np.ndarray:
        """Φ: (3, N, D), unit-scale responses of position, velocity, acceleration to each kernel."""
        return self._unit_responses(per_step=False)

    @cached_property
    def step_response(self) -> np.ndarray:
        """H: (3, N_out, N_in, D), unit-scale responses at t_i to kernel d active in step j."""
        return self._unit_responses(per_step=True)

    @cached_property
    def _response_matrix(self) -> np.ndarray:
        """Φ as a (D, 3·N) matrix for one product with θ reshaped to (K·J, D)."""
        return np.ascontiguousarray(self.response.transpose(2, 0, 1).reshape(self.n_kernels, -1))

    @cached_property
    def _step_response_matrix(self) -> np.ndarray:
        """H as an (N_in·D, 3·N_out) matrix for one product with θ reshaped to (K·J, N·D)."""
        H = self.step_response.transpose(2, 3, 0, 1)  # (N_in, D, 3, N_out)
        return np.ascontiguousarray(H.reshape(self.n_steps * self.n_kernels, -1))

    @cached_property
    def _free_kj(self) -> np.ndarray:
        """The θ = 0 movement as (J, 3, N), the layout of the fast path."""
        return np.ascontiguousarray(self.free_motion.transpose(2, 0, 1))

    def rollouts(self, theta, goal=None) -> Rollouts:
        """Fast affine evaluation of K rollouts, equal to :meth:`integrate` to rounding.

        theta: (P,), (K, P) or (K, N, P); goal: None (the DMP's goal) or (K, J), one goal per
        rollout.  Returns arrays of shape (K, N, J).
        """
        th, per_step = self.check_theta(theta)
        K, J = th.shape[0], self.n_dofs
        if goal is None:
            s = self.scale[None, :]
        else:
            g = self.check_goals(goal, K)
            s = self.scale_for(g) * np.ones((K, J))
        # the scale s_j goes on θ (a small array), the free movement is added in place.
        if per_step:
            rows = (th * s[:, None, :, None]).transpose(0, 2, 1, 3).reshape(K * J, -1)
            lin = _rowwise_matmul(rows, self._step_response_matrix)  # (K·J, 3·N)
        else:
            rows = (th * s[:, :, None]).reshape(K * J, -1)
            lin = _rowwise_matmul(rows, self._response_matrix)
        total = lin.reshape(K, J, 3, self.n_steps)
        if goal is None:
            total += self._free_kj
        else:  # y0 + (g_k − y0) u, elementwise per rollout
            amp = (g - self.start)[:, :, None, None]
            total += amp * self.goal_response[None, None]
            total[:, :, 0, :] += self.start[None, :, None]
        out = total.transpose(2, 0, 3, 1)  # (3, K, N, J)
        return Rollouts(out[0], out[1], out[2])


def _rowwise_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b with every row of the result independent of the other rows (bit for bit).

    One matrix product sums each row in an order that depends on the row's place in BLAS's
    micro-kernel tiles (with an inner dimension of 100 or more a row's bits change with its
    position), and numpy hands one-row products to gemv.  Here every row is a product
    of its own, all of the same shape (a batch of (1 × n) @ (n × m)), so a rollout's numbers do
    not depend on how many rollouts share the call.  (Asserted for every batch size by the tests.)
    """
    return np.matmul(np.ascontiguousarray(a)[:, None, :], b)[:, 0]

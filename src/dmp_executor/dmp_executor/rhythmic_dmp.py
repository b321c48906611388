"""Rhythmic (limit-cycle) DMP, Ijspeert et al. 2013, with the paper's constants.

    φ(t) = ω t / τ                                 (phase oscillator, ω = 6π: 3 Hz at τ = 1)
    τ ż = α_y (β (g − y) − z) + f,  τ ẏ = z        (α_y = 25/3, β = 25/4)
    f_j = r_j Σ_d ψ_d θ_{j,d} / Σ_d ψ_d,   ψ_d = exp(h (cos(φ − c_d) − 1))   (von Mises kernels)

g is the baseline of the oscillation, r the amplitude scaling (1 by default), c_d = 2π d / D and
h = D.  The movement starts at rest on its baseline, y(0) = g, so a zero-weight DMP stays at g.

Width convention.  The paper and Ijspeert et al. 2013 leave h open.  We use h = D (the ``width``
argument overrides it): near its centre a von Mises kernel is a Gaussian of standard deviation
1/√h in φ, so with h = D it shrinks with the spacing 2π/D, and neighbours cross at
exp(D (cos(π/D) − 1)) ≈ 0.61 of their peak at D = 10.  Measured on the paper's rhythmic tasks
(D = 10), both h = D/2 and h = 2D give a higher J* (+0.2 %, +0.4 %); all results in README.md
are with h = D, which test/test_dmp_definition.py pins.
"""

from __future__ import annotations

import numpy as np

from .transformation_system import TransformationSystem, _vector

__all__ = ["RhythmicDmp"]


class RhythmicDmp(TransformationSystem):
    """A J-DOF rhythmic DMP oscillating about ``goal`` (the baseline g, length J)."""

    def __init__(
        self,
        *,
        goal,
        amplitude_scale=None,
        n_kernels: int = 10,
        n_steps: int = 100,
        duration: float = 1.0,
        tau: float = 1.0,
        omega: float = 6.0 * np.pi,
        alpha_y: float = 25.0 / 3.0,
        beta: float = 25.0 / 4.0,
        width: float | None = None,
        substeps: int = 10,
    ) -> None:
        goal = np.asarray(goal, dtype=float)
        super().__init__(
            n_dofs=goal.size,
            n_kernels=n_kernels,
            n_steps=n_steps,
            duration=duration,
            tau=tau,
            alpha_y=alpha_y,
            beta=beta,
            goal=goal,
            start=goal,
            substeps=substeps,
        )
        if not np.isfinite(omega) or float(omega) <= 0:
            raise ValueError(f"omega must be a finite number > 0, got {omega!r}")
        self.omega = float(omega)
        r = np.ones(self.n_dofs) if amplitude_scale is None else amplitude_scale
        self.amplitude_scale = _vector("amplitude_scale", r, self.n_dofs)
        self.centers = 2.0 * np.pi * np.arange(self.n_kernels) / self.n_kernels
        self.width = float(self.n_kernels if width is None else width)

    @property
    def period(self) -> float:
        """2π τ / ω."""
        return 2.0 * np.pi * self.tau / self.omega

    def phase(self, t):
        """φ(t) = ω t / τ (not wrapped)."""
        return self.omega * np.asarray(t, dtype=float) / self.tau

    def kernels(self, t):
        phi = self.phase(t)[..., None]
        psi = np.exp(self.width * (np.cos(phi - self.centers) - 1.0))
        return psi / psi.sum(axis=-1, keepdims=True)

    def scale_for(self, goal: np.ndarray) -> np.ndarray:
        """r: the amplitude scaling, whatever the baseline."""
        return self.amplitude_scale

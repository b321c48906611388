"""PI^BB-CMA (André, Santos, Costa): PI^BB's update of the mean, with PI²-CMA's covariance
matrix adaptation in place of the decay.

    θ_new = θ + Σ_k P_k ε_k
    Σ_new = Σ_k P_k ε_k ε_kᵀ            (ε_k = θ_k − θ, around the old mean)
    eigenvalues of Σ_new bounded below by max(a, r·λ_max) so that exploration cannot collapse in
    some directions while it stays large in others: r = ``eigenvalue_floor_relative`` (0.01, as in
    Stulp & Sigaud's PI²-CMA) relative to the largest eigenvalue, a = ``eigenvalue_floor`` an
    absolute guard (1e-9·λ_init); see ``learner.DEFAULT_RELATIVE_FLOOR`` for the measurement.

With ``covariance_learning_rate`` c < 1 (1 by default: the equations above), the bounded matrix is
(1 − c)·Σ + c·Σ_new: with few rollouts per update (K ≈ 10 for P = 20-30) Σ_new alone has rank < P
and its estimate is noisy; bench/bench_rollouts.py measures the gain.

With ``quadratic_model`` (off by default: the equations above, bit for bit) the rollouts told are
kept (θ_k, J_k; the most recent MODEL_ROWS·n, n = 1 + P + P(P+1)/2 the coefficients of a full
quadratic in θ), and once there are MODEL_FIT_MIN·n of them each update ends with a model step: the
quadratic fitted by least squares to the best half of them (:mod:`.quadratic_model`, in the
coordinates z of the updated Σ), the mean moved to its minimum within a trust region of radius
r·max(MODEL_RADIUS·√P, the farthest fitted rollout's ‖z‖), r ∈ (0, 1].  The next iteration's
noiseless rollout judges the step: no worse than every rollout of the last iteration not rejected,
r doubles (up to 1); worse, r halves and the step is taken back with the update it led to (mean and
Σ as before the step; that iteration's rollouts only join the model's data), and the next iteration
is PI^BB-CMA's own from there.  The global surrogate of lq-CMA-ES (Hansen
2019; MORE, Abdolmaleki et al. 2015, fits the same quadratic to a PI^BB-like search distribution)
with a trust region as in Powell's NEWUOA, on PI^BB-CMA's sampling.  For the paper's tasks the
trajectory is affine in θ and the costs quadratic (discrete) in it, so the model is exact there;
the rhythmic tasks' limits are squared hinges weighted 10^10, active near the optimum, which a
single quadratic fits poorly (many steps are rejected).  The judgement by one rollout assumes a
noise-free cost: bench/results/lq_cma_es.md measures what noise on the costs does.

With ``trajectory_model`` (off by default) the model step is the same, with the model of
:mod:`.trajectory_model` in place of the full quadratic in θ: one quadratic per time step in the
DMP's state at that step, fitted to the per-step costs of the most recent TRAJECTORY_ROWS·n rollouts
(all of them; n = 2 + 3J + 3·J(J+1)/2 one step's coefficients), summed through the DMP's
linearity in θ (``state_map``, which :func:`~.learning_run.learner_for_task` makes from the task's
DMP; with task.learn_goal the run gives each update's goals, :meth:`set_goals`, and the model takes
the rollouts' states at their own goals and maps θ at the goal's mean).  A step is judged against
the median of the last iteration's costs (not their minimum),
which a measured cost's noise does not bias.  The two models exclude each other.  A model step no
rollout has judged yet (after the last update) is not the run's end: :attr:`final_mean` is the mean
it started from.
"""

from __future__ import annotations

import numpy as np

from .learner import (
    DEFAULT_RELATIVE_FLOOR,
    Learner,
    blend_covariance,
    floor_eigenvalues,
    probabilities,
    resolve_floor,
    resolve_learning_rate,
    resolve_relative_floor,
)
from .quadratic_model import fit_quadratic, model_step, n_coefficients
from .trajectory_model import StateMap, fit_trajectory_model, n_step_coefficients

__all__ = ["PiBbCma", "MODEL_RADIUS", "MODEL_ROWS", "MODEL_FIT_MIN", "TRAJECTORY_ROWS"]

MODEL_RADIUS = 2.0  # the model step's smallest full trust region: ‖z*‖ ≤ MODEL_RADIUS·√P (z in Σ's standard deviations)
MODEL_ROWS = 3.0  # the most recent MODEL_ROWS·(1 + P + P(P+1)/2) rollouts are kept for the model
MODEL_FIT_MIN = 1.2  # it is fitted to the best half of them, at least MODEL_FIT_MIN·(1 + P + P(P+1)/2)
TRAJECTORY_ROWS = 10.0  # trajectory_model: the most recent TRAJECTORY_ROWS·(one step's coefficients) rollouts


class PiBbCma(Learner):
    variant = "pibb-cma"

    def __init__(
        self,
        *,
        eigenvalue_floor: float | None = None,
        eigenvalue_floor_relative: float | None = DEFAULT_RELATIVE_FLOOR,
        covariance_learning_rate: float = 1.0,
        quadratic_model: bool = False,
        trajectory_model: bool = False,
        state_map: StateMap | None = None,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        for name, value in (("quadratic_model", quadratic_model), ("trajectory_model", trajectory_model)):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be true or false, got {value!r}")
        if quadratic_model and trajectory_model:
            raise ValueError("quadratic_model and trajectory_model exclude each other: set one of them")
        if trajectory_model and (state_map is None or state_map.gain.shape[2] != self.n_params):
            raise ValueError(
                f"trajectory_model needs state_map, the DMP's states affine in θ (P = {self.n_params}): "
                "learner_for_task makes it from the task"
            )
        self.quadratic_model = bool(quadratic_model)
        self.trajectory_model = bool(trajectory_model)
        self.state_map = state_map if self.trajectory_model else None
        self.per_step_costs = self.trajectory_model  # the model is fitted to C (K, N), not the totals alone
        self._modelled = self.quadratic_model or self.trajectory_model
        self._model_theta = np.zeros((0, self.n_params))  # the rollouts the model is fitted to
        self._model_cost = np.zeros(0)
        self._model_steps = np.zeros((0, self.n_steps))  # their per-step costs (trajectory_model)
        self._model_goals: np.ndarray | None = None  # their goals, where the task learns its goal
        self._goals: np.ndarray | None = None  # the goals of the rollouts told next (set_goals)
        self._radius = 1.0  # the trust region, a fraction of MODEL_RADIUS·√P
        self._model_stepped = False  # the last update ended with a model step
        self._last_best = np.inf
        self._reject = False  # the last model step made the mean worse: take it back
        self._step_from = self.mean.copy()  # where the last model step started
        self._cov_from = self.covariance.copy()  # and Σ then
        self.eigenvalue_floor = resolve_floor(eigenvalue_floor, self.lambda_init)
        self.eigenvalue_floor_relative = resolve_relative_floor(eigenvalue_floor_relative)
        self.covariance_learning_rate = resolve_learning_rate(covariance_learning_rate)

    def set_goals(self, goals: np.ndarray, goal_mean: np.ndarray) -> None:
        """trajectory_model: keep the goals (K, J) of the rollouts told next, and map θ to the DMP's
        states at the goal's mean (J,)."""
        if not self.trajectory_model:
            return
        self._goals = np.asarray(goals, dtype=float)
        self.state_map = self.state_map.at_goal(goal_mean)

    @property
    def final_mean(self) -> np.ndarray:
        """The mean, or, after a model step no rollout has judged yet, the mean it started from."""
        return self._step_from if self._model_stepped else self.mean

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        if self._modelled:  # the K new rollouts (kept ones, with reuse, are in already)
            self._keep_for_model(self.mean + eps[: self.n_rollouts], costs[: self.n_rollouts])
            if self._reject:  # the step made the mean worse: back to mean and Σ before it
                self.mean, self.covariance = self._step_from.copy(), self._cov_from.copy()
                self._model_stepped = False  # the next iteration: PI^BB-CMA's own, from there
                return
        p, informative = probabilities(costs.sum(axis=1), self.h)
        if not informative:
            return
        self.mean = self.mean + p @ eps
        new = blend_covariance(self.covariance, (eps * p[:, None]).T @ eps, self.covariance_learning_rate)
        self.covariance = floor_eigenvalues(new, self.eigenvalue_floor, self.eigenvalue_floor_relative)
        if self._modelled:
            self._model_step()

    def _keep_for_model(self, theta: np.ndarray, step_costs: np.ndarray) -> None:
        """Keep the rollouts; judge the last model step by the new mean's cost (row 0): no worse than
        every rollout of the last iteration not rejected (trajectory_model: than their median), the
        trust region doubles (up to its start); worse, it halves and the step is taken back (mean
        and Σ return to where the step started; this iteration's rollouts, sampled around the
        rejected mean, update nothing but the model's data and do not become the reference)."""
        totals = step_costs.sum(axis=1)
        self._reject = False
        if self._model_stepped:
            ok = totals[0] <= self._last_best
            self._radius = min(2.0 * self._radius, 1.0) if ok else 0.5 * self._radius
            self._reject = not ok
        if not self._reject:
            self._last_best = float(np.median(totals) if self.trajectory_model else totals.min())
        if self.trajectory_model:
            cap = int(TRAJECTORY_ROWS * n_step_coefficients(self.state_map.n_features))
            self._model_steps = np.concatenate([self._model_steps, step_costs])[-cap:]
            if self._goals is not None:
                kept = self._model_goals if self._model_goals is not None else np.zeros((0, self._goals.shape[1]))
                self._model_goals = np.concatenate([kept, self._goals[: len(theta)]])[-cap:]
                self._goals = None
        else:
            cap = int(MODEL_ROWS * n_coefficients(self.n_params))
        self._model_theta = np.concatenate([self._model_theta, theta])[-cap:]
        self._model_cost = np.concatenate([self._model_cost, totals])[-cap:]

    def _fit(self, L: np.ndarray):
        """The model in z = L⁻¹(θ − m) and the kept rollouts' z it was fitted to (None: no model yet)."""
        if self.trajectory_model:
            states = None
            if self._model_goals is not None:  # each rollout's own goal
                states = self.state_map.states(self._model_theta, self._model_goals)
            fit = fit_trajectory_model(self._model_theta, self._model_steps, self.mean, L, self.state_map, states)
            return fit, np.linalg.solve(L, (self._model_theta - self.mean).T).T
        n = n_coefficients(self.n_params)
        m = len(self._model_cost)
        if m < int(np.ceil(MODEL_FIT_MIN * n)):
            return None, None
        best = np.argsort(self._model_cost, kind="stable")[: max(int(np.ceil(MODEL_FIT_MIN * n)), m // 2)]
        Z = np.linalg.solve(L, (self._model_theta[best] - self.mean).T).T
        return fit_quadratic(Z, self._model_cost[best]), Z

    def _model_step(self) -> None:
        """The mean to the minimum of the model fitted to the kept rollouts, within the trust region
        (no step without a model)."""
        self._model_stepped = False
        L = np.linalg.cholesky(self.covariance)
        fit, Z = self._fit(L)
        if fit is None:
            return
        span = float(np.sqrt((Z**2).sum(axis=1).max()))  # the model's data reach this far
        z = model_step(fit, self._radius * max(MODEL_RADIUS * np.sqrt(self.n_params), span))
        self._step_from, self._cov_from = self.mean.copy(), self.covariance.copy()
        self.mean = self.mean + L @ z
        self._model_stepped = True

    def state_dict(self) -> dict:
        state = super().state_dict()
        if self._modelled:
            state["model_rows"] = {
                "theta": self._model_theta.tolist(),
                "cost": self._model_cost.tolist(),
                "step_costs": self._model_steps.tolist(),
                "goals": None if self._model_goals is None else self._model_goals.tolist(),
                "radius": self._radius,
                "stepped": self._model_stepped,
                "last_best": self._last_best,
                "step_from": self._step_from.tolist(),
                "cov_from": self._cov_from.tolist(),
            }
        return state

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        if self._modelled:
            rows = state["model_rows"]
            self._model_cost = np.asarray(rows["cost"], dtype=float).reshape(-1)
            steps = rows.get("step_costs", [])
            self._model_steps = np.asarray(steps, dtype=float).reshape(len(steps), self.n_steps)
            goals = rows.get("goals")
            self._model_goals = None if goals is None else np.asarray(goals, dtype=float).reshape(len(steps), -1)
            self._model_theta = np.asarray(rows["theta"], dtype=float).reshape(len(self._model_cost), self.n_params)
            self._radius, self._model_stepped = float(rows["radius"]), bool(rows["stepped"])
            self._last_best = float(rows["last_best"])
            self._step_from = np.asarray(rows["step_from"], dtype=float)
            self._cov_from = np.asarray(rows["cov_from"], dtype=float).reshape(self.n_params, self.n_params)

"""The ask/tell contract shared by every learner, and the pieces the PI² family has in common.

Notation (André, Santos, Costa; Theodorou et al. 2010; Stulp & Sigaud 2012):
K rollouts per update, rollout 0 noiseless (the mean θ itself); N time steps; P = J·D parameters;
costs C (K, N) per step; cost-to-go S_{k,i} = Σ_{j≥i} C_{k,j}; probabilities

    P_{k,i} = exp(−h (S_{k,i} − min_k S_{·,i}) / (max_k S_{·,i} − min_k S_{·,i}))  /  Σ_k (…)

with h = 10.  Where all K costs are equal (max = min) they carry no information: that step (or,
for the black-box variants, the whole update) leaves the mean unchanged.

    learner = make_learner("pibb-cma", n_params=P, n_steps=N, lambda_init=...)
    samples = learner.ask()            # (K, P), or (K, N, P) for pi2 (noise per time step)
    learner.tell(samples, costs)       # costs (K, N)

Reuse of earlier rollouts (``reuse`` = R ≥ 0, the PI² variants; 0 by default, the paper's protocol).
Each update asks for K new rollouts (the robot executes K per update, whatever R) and updates from
those K and the R best rollouts kept from earlier updates, never re-executed: their θ_k (and, for
pi2, θ_{k,i} per step) and per-step costs C_k are stored, and their noise is re-expressed against
the current mean, ε_k = θ_k − θ.  The K + R rows enter each variant's update exactly as the K rows
do without reuse (the same probabilities, normalised over all K + R; no importance weights), so
R = 0 is the paper's update, bit for bit.  After the update the buffer holds the R lowest total
costs Σ_i C_{k,i} among those K + R (ties: new before kept, then in order), each with its origin
(update, rollout) for the recording (:attr:`Learner.reused_origins`).  (Elite reuse as in Stulp &
Sigaud's PI²-CMA and USC-CLMC's policy_improvement ``num_reused_rollouts``.)
"""

from __future__ import annotations

import inspect
import sys

import numpy as np

from pi2_msgs_py.params import integer_at_least, positive

__all__ = [
    "Learner",
    "cost_to_go",
    "probabilities",
    "floor_eigenvalues",
    "resolve_floor",
    "resolve_relative_floor",
    "resolve_learning_rate",
    "blend_covariance",
]

# The CMA variants' covariance bound: Σ's eigenvalues ≥ max(a, r·λ_max), a = DEFAULT_FLOOR·λ_init the absolute
# floor, r = DEFAULT_RELATIVE_FLOOR the relative one (Stulp & Sigaud's default r); the absolute floor is only a
# guard (Σ positive definite) once the relative bound is on.  How a and r compare on the paper's tasks:
# bench/results/covariance_bound.md (bench/bench_covariance_bound.py).
DEFAULT_FLOOR = 1e-9  # absolute eigenvalue floor, as a fraction of λ_init
DEFAULT_RELATIVE_FLOOR = 0.01  # eigenvalue bound relative to the largest eigenvalue


def cost_to_go(costs: np.ndarray) -> np.ndarray:
    """S_{k,i} = Σ_{j ≥ i} C_{k,j}, shape (K, N)."""
    return np.cumsum(costs[:, ::-1], axis=1)[:, ::-1]


def probabilities(S: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """P over rollouts (axis 0) for every column of S; and which columns are informative.

    S: (K,) or (K, N).  Uninformative columns (all equal) get uniform weights and False.
    """
    lo, hi = S.min(axis=0), S.max(axis=0)
    span = hi - lo
    informative = span > 0
    scaled = np.where(informative, (S - lo) / np.where(informative, span, 1.0), 0.0)
    w = np.exp(-h * scaled)
    return w / w.sum(axis=0), informative


def floor_eigenvalues(cov: np.ndarray, floor: float, relative: float = 0.0) -> np.ndarray:
    """The symmetric matrix nearest to cov whose eigenvalues are all ≥ max(floor, relative·λ_max).

    ``floor`` is an absolute bound, ``relative`` a bound relative to the largest eigenvalue λ_max
    (Stulp & Sigaud's covariance bounds: eigenvalues no smaller than a fraction, 0.01 in their
    code, of the largest, optionally with an absolute bound too).  A matrix already within the
    bounds is returned as it is (symmetrised).
    """
    cov = 0.5 * (cov + cov.T)
    if relative == 0.0:
        try:  # all eigenvalues above the floor: Σ − floor·I is positive definite (cheap to check)
            np.linalg.cholesky(cov - floor * np.eye(cov.shape[0]))
            return cov
        except np.linalg.LinAlgError:
            pass
    vals, vecs = np.linalg.eigh(cov)
    bound = max(floor, relative * vals[-1])
    if vals[0] >= bound:
        return cov
    vals = np.maximum(vals, bound)
    out = (vecs * vals) @ vecs.T
    return 0.5 * (out + out.T)


def resolve_floor(eigenvalue_floor: float | None, lambda_init: float) -> float:
    """The absolute eigenvalue floor: as given, or DEFAULT_FLOOR·λ_init (at least the smallest normal
    float, so that a λ_init the option table allows never gives a floor of 0); must be finite and > 0."""
    floor = max(DEFAULT_FLOOR * lambda_init, sys.float_info.min) if eigenvalue_floor is None else eigenvalue_floor
    try:
        floor = float(floor)
    except (TypeError, ValueError):
        floor = float("nan")
    if not np.isfinite(floor) or floor <= 0:
        raise ValueError(f"eigenvalue_floor must be a finite number > 0, got {eigenvalue_floor!r}")
    return floor


def resolve_relative_floor(eigenvalue_floor_relative: float | None) -> float:
    """The relative eigenvalue bound: as given, or DEFAULT_RELATIVE_FLOOR; must be in [0, 1)."""
    r = DEFAULT_RELATIVE_FLOOR if eigenvalue_floor_relative is None else eigenvalue_floor_relative
    try:
        r = float(r)
    except (TypeError, ValueError):
        r = float("nan")
    if not (0.0 <= r < 1.0):
        raise ValueError(
            f"eigenvalue_floor_relative must be a number in [0, 1) (0: absolute floor only), "
            f"got {eigenvalue_floor_relative!r}"
        )
    return r


def resolve_learning_rate(covariance_learning_rate: float | None) -> float:
    """The CMA variants' covariance learning rate c ∈ (0, 1] (default 1: the paper's Σ_new)."""
    c = 1.0 if covariance_learning_rate is None else covariance_learning_rate
    try:
        c = float(c)
    except (TypeError, ValueError):
        c = float("nan")
    if not (0.0 < c <= 1.0):
        raise ValueError(
            "covariance_learning_rate must be a number in (0, 1] (1: the paper's update), "
            f"got {covariance_learning_rate!r}"
        )
    return c


def blend_covariance(old: np.ndarray, new: np.ndarray, rate: float) -> np.ndarray:
    """(1 − c)·Σ_old + c·Σ_new (Stulp & Sigaud's covariance learning rate; dmpbbo's
    ``learning_rate``); c = 1 returns ``new`` itself, so the paper's update is unchanged bit for bit."""
    return new if rate == 1.0 else (1.0 - rate) * old + rate * new


class Learner:
    """Base of the ask/tell learners: a Gaussian N(mean, covariance) over θ, K samples per update.

    Subclasses implement :meth:`_sample_noise` (the exploration) and :meth:`_update` (the step).
    """

    variant = ""  # its name in VARIANTS (pi2_learner.variants) and in a run's configuration
    per_step_noise = False  # exploration drawn at every time step: samples (K, N, P)
    needs_basis = False  # built with the DMP's forcing basis g (N, J, D)
    per_step_costs = False  # the update uses the per-step costs C (K, N), not only the totals J_k = Σ_i C_{k,i}
    #: attributes set in __init__ that are not options (the options are the keyword parameters of __init__)
    _NOT_OPTIONS = ("n_params", "n_steps", "basis", "state_map", "kwargs")

    def __init__(
        self,
        *,
        n_params: int,
        n_steps: int = 100,
        n_rollouts: int = 100,
        lambda_init: float,
        h: float = 10.0,
        theta_init=None,
        seed: int | np.random.Generator | None = None,
        reuse: int = 0,
    ) -> None:
        self.n_params = integer_at_least("n_params (P = J·D)", n_params, 1)
        self.n_steps = integer_at_least("n_steps (N)", n_steps, 1)
        self.n_rollouts = integer_at_least("n_rollouts (K)", n_rollouts, 2)
        self.lambda_init = positive("lambda_init", lambda_init)
        self.h = positive("h", h)
        self.reuse = integer_at_least("reuse (R, rollouts kept from earlier updates)", reuse, 0)
        if theta_init is None:
            mean = np.zeros(self.n_params)
        else:
            mean = np.asarray(theta_init, dtype=float).reshape(-1)
            if mean.size != self.n_params or not np.all(np.isfinite(mean)):
                raise ValueError(
                    f"theta_init must have P = J·D = {self.n_params} finite values, got "
                    f"{np.asarray(theta_init).size} ({np.asarray(theta_init).shape})"
                )
        self.mean = mean
        self.covariance = self.lambda_init * np.eye(self.n_params)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.updates = 0
        self._asked: np.ndarray | None = None
        # the reuse buffer: R' ≤ R kept rollouts (θ, per-step costs, origin (update, rollout))
        self._kept_samples = np.zeros((0,) + self.sample_shape[1:])
        self._kept_costs = np.zeros((0, self.n_steps))
        self._kept_origins = np.zeros((0, 2), dtype=np.int64)
        #: origins (update, rollout) and total costs of the rollouts the last update reused, (R', 2), (R',)
        self.reused_origins = np.zeros((0, 2), dtype=np.int64)
        self.reused_totals = np.zeros(0)

    # -- the options ---------------------------------------------------------------------------
    @classmethod
    def option_defaults(cls) -> dict[str, object]:
        """The options this learner takes and their defaults (``inspect.Parameter.empty``: required),
        read from the keyword parameters of ``__init__`` along the class hierarchy: the one source."""
        out: dict[str, object] = {}
        for klass in reversed([k for k in cls.__mro__ if issubclass(k, Learner)]):
            for name, p in inspect.signature(klass.__init__).parameters.items():
                if p.kind is p.KEYWORD_ONLY and name not in cls._NOT_OPTIONS:
                    out[name] = p.default
        return out

    def option_values(self) -> dict[str, object]:
        """The options as this learner resolved them (``seed`` and ``theta_init`` as given are not kept)."""
        return {name: getattr(self, name) for name in self.option_defaults() if name not in ("seed", "theta_init")}

    # -- the contract --------------------------------------------------------------------------
    @property
    def sample_shape(self) -> tuple[int, ...]:
        K, N, P = self.n_rollouts, self.n_steps, self.n_params
        return (K, N, P) if self.per_step_noise else (K, P)

    @property
    def exploration(self) -> float:
        """Exploration magnitude λ = trace(Σ)/P (λ_init at the start)."""
        return float(np.trace(self.covariance)) / self.n_params

    @property
    def final_mean(self) -> np.ndarray:
        """The θ a run ends with (its final evaluation): the mean."""
        return self.mean

    def set_goals(self, goals: np.ndarray, goal_mean: np.ndarray) -> None:
        """With a learned goal (task.learn_goal): the goals (K, J) of the rollouts told next and the
        goal's mean (J,), which the run gives before every tell; a learner whose update does not
        depend on them ignores them."""

    def ask(self) -> np.ndarray:
        """K parameter samples; sample 0 is the mean (the noiseless rollout)."""
        noise = self._sample_noise()
        noise[0] = 0.0
        samples = self.mean + noise
        self._asked = samples
        return samples.copy()

    def tell(self, samples: np.ndarray, costs: np.ndarray) -> None:
        """Update from the K samples and their per-step costs C (K, N)."""
        samples = np.asarray(samples, dtype=float)
        costs = np.asarray(costs, dtype=float)
        if samples.shape != self.sample_shape:
            raise ValueError(f"samples must have shape {self.sample_shape}, got {samples.shape}")
        if costs.shape != (self.n_rollouts, self.n_steps):
            raise ValueError(f"costs must have shape (K, N) = {(self.n_rollouts, self.n_steps)}, got {costs.shape}")
        if not (np.all(np.isfinite(costs)) and np.all(np.isfinite(samples))):
            raise ValueError("samples and costs must be finite (no NaN or inf)")
        if self.reuse:
            samples, costs, origins = self._with_kept(samples, costs)
        self._update(samples - self.mean, costs)
        if self.reuse:
            self._keep_best(samples, costs, origins)
        self.updates += 1
        self._asked = None

    # -- reuse of earlier rollouts -------------------------------------------------------------
    @property
    def kept(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reuse buffer: θ (R', …), per-step costs (R', N), origins (update, rollout) (R', 2)."""
        return self._kept_samples.copy(), self._kept_costs.copy(), self._kept_origins.copy()

    def _with_kept(self, samples: np.ndarray, costs: np.ndarray):
        """The K new rows followed by the R' kept ones, and every row's origin."""
        new = np.stack([np.full(len(samples), self.updates), np.arange(len(samples))], axis=1).astype(np.int64)
        self.reused_origins = self._kept_origins.copy()
        self.reused_totals = self._kept_costs.sum(axis=1)
        return (
            np.concatenate([samples, self._kept_samples]),
            np.concatenate([costs, self._kept_costs]),
            np.concatenate([new, self._kept_origins]),
        )

    def _keep_best(self, samples: np.ndarray, costs: np.ndarray, origins: np.ndarray) -> None:
        best = np.argsort(costs.sum(axis=1), kind="stable")[: self.reuse]
        self._kept_samples, self._kept_costs, self._kept_origins = samples[best], costs[best], origins[best]

    # -- helpers for subclasses ----------------------------------------------------------------
    def _gaussian(self, shape: tuple[int, ...]) -> np.ndarray:
        """Samples of N(0, Σ) of the given leading shape, last axis P."""
        z = self.rng.standard_normal(shape + (self.n_params,))
        try:
            root = np.linalg.cholesky(self.covariance)
        except np.linalg.LinAlgError:  # numerically semi-definite: use the eigendecomposition
            vals, vecs = np.linalg.eigh(0.5 * (self.covariance + self.covariance.T))
            root = vecs * np.sqrt(np.maximum(vals, 0.0))
        return z @ root.T

    def _sample_noise(self) -> np.ndarray:
        return self._gaussian(self.sample_shape[:-1])

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        raise NotImplementedError

    # -- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to continue exactly where this learner is (JSON-able); with reuse, the
        reuse buffer too (floats round-trip exactly through JSON)."""
        state = {
            "variant": self.variant,
            "updates": self.updates,
            "mean": self.mean.tolist(),
            "covariance": self.covariance.tolist(),
            "rng": self.rng.bit_generator.state,
        }
        if self.reuse:
            state["kept"] = {
                "samples": self._kept_samples.tolist(),
                "costs": self._kept_costs.tolist(),
                "origins": self._kept_origins.tolist(),
            }
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get("variant") != self.variant:
            raise ValueError(f"state is of variant {state.get('variant')!r}, this learner is {self.variant!r}")
        self.updates = int(state["updates"])
        self.mean = np.asarray(state["mean"], dtype=float)
        self.covariance = np.asarray(state["covariance"], dtype=float)
        self.rng.bit_generator.state = state["rng"]
        if self.reuse:
            kept = state["kept"]
            n = len(kept["costs"])
            self._kept_samples = np.asarray(kept["samples"], dtype=float).reshape((n,) + self.sample_shape[1:])
            self._kept_costs = np.asarray(kept["costs"], dtype=float).reshape(n, self.n_steps)
            self._kept_origins = np.asarray(kept["origins"], dtype=np.int64).reshape(n, 2)

"""CMA-ES (Hansen) from the pycma library behind the same ask/tell interface: the baseline a
user would otherwise pick.  pycma is used as it is, not re-implemented.

Sample 0 is the current mean (the noiseless rollout, as for the PI² variants); the other K − 1
samples are one pycma generation (popsize K − 1) drawn with this learner's numpy Generator, so
a seed reproduces a run bit for bit.  pycma ranks the K − 1 total costs J_k = Σ_i C_{k,i}.
σ0 = √λ_init, so the initial covariance is λ_init·I like the others'.  When all K − 1 costs
are equal they rank nothing; pycma would still move its mean (by the recombination of equal-rank
samples), so this adapter skips that generation's ``tell``, as every PI² variant leaves its mean
unchanged then.
"""

from __future__ import annotations

import base64
import pickle

import numpy as np

from .learner import Learner

__all__ = ["CmaEs", "pycma_options"]


class _Randn:
    """pycma's ``randn`` option drawing from our Generator (a class, so that the learner pickles)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def pycma_options(rng: np.random.Generator, popsize: int | None) -> dict:
    """pycma's options for a learner: its seed and samples from ``rng`` (one draw here, then its
    ``randn``), quiet, never stopping on its own (the run decides); ``popsize`` None: pycma's default."""
    opts = {
        "seed": int(rng.integers(1, 2**31 - 1)),
        "randn": _Randn(rng),
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "tolfun": 0,
        "tolx": 0,
        "tolfunhist": 0,
        "tolflatfitness": 10**9,
        "tolstagnation": 10**9,
        "tolconditioncov": False,
        "maxiter": np.inf,
        "CMA_mirrors": 0,
    }
    if popsize is not None:
        opts["popsize"] = popsize
    return opts


class CmaEs(Learner):
    variant = "cma-es"
    _NOT_OPTIONS = (*Learner._NOT_OPTIONS, "reuse")  # pycma's update takes its own generation only

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        if self.n_rollouts < 4:
            raise ValueError(
                f"n_rollouts (K) must be an integer >= 4 for cma-es (pycma needs a population "
                f"of at least 3 besides the noiseless rollout), got {self.n_rollouts}"
            )
        import cma

        self.es = cma.CMAEvolutionStrategy(
            self.mean.copy(), np.sqrt(self.lambda_init), pycma_options(self.rng, self.n_rollouts - 1)
        )
        self._generation: list[np.ndarray] | None = None

    @property
    def covariance(self) -> np.ndarray:
        es = self.es
        return es.sigma**2 * np.asarray(es.C) if hasattr(self, "es") else self._cov0

    @covariance.setter
    def covariance(self, value) -> None:
        if hasattr(self, "es"):  # the base class sets λ_init·I before pycma's strategy exists
            raise AttributeError("cma-es's covariance is pycma's σ²·C: it cannot be set (give lambda_init)")
        self._cov0 = np.asarray(value)

    @property
    def exploration(self) -> float:
        return float(self.es.sigma**2 * np.mean(self.es.sm.variances))

    def ask(self) -> np.ndarray:
        self.mean = np.asarray(self.es.mean, dtype=float).copy()
        self._generation = self.es.ask()
        samples = np.vstack([self.mean[None], np.asarray(self._generation)])
        self._asked = samples
        return samples.copy()

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        if self._generation is None:
            raise RuntimeError("tell() without a preceding ask()")
        totals = costs[1:].sum(axis=1)
        if totals.max() > totals.min():  # rank the samples given back, in the order given
            self.es.tell(list(eps[1:] + self.mean), totals.tolist())
        self._generation = None
        self.mean = np.asarray(self.es.mean, dtype=float).copy()

    def state_dict(self) -> dict:
        """The base state plus pycma's strategy, pickled (base64): pycma has no other exact
        serialisation.  Its sampler draws from this learner's Generator, pickled with it, so a
        loaded state continues the same random stream.  Load only states of your own."""
        state = super().state_dict()
        del state["covariance"]  # pycma's C and σ, inside "es"
        state["es"] = base64.b64encode(pickle.dumps(self.es)).decode("ascii")
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get("variant") != self.variant:
            raise ValueError(f"state is of variant {state.get('variant')!r}, this learner is {self.variant!r}")
        es = pickle.loads(base64.b64decode(state["es"]))
        randn = es.opts["randn"]
        if not isinstance(randn, _Randn):
            raise ValueError("state of cma-es: its pycma strategy does not draw from a learner's Generator")
        self.es, self.rng = es, randn.rng
        self.rng.bit_generator.state = state["rng"]
        self.updates = int(state["updates"])
        self.mean = np.asarray(state["mean"], dtype=float)
        self._generation = None

"""lq-CMA-ES (Hansen 2019, "A global surrogate assisted CMA-ES"): pycma's surrogate-assisted
CMA-ES, ``cma.fmin_lq_surr2`` without restarts, behind the ask/tell interface of the pipeline.
pycma's own pieces are used as they are: ``CMAEvolutionStrategy``, ``SurrogatePopulation`` (its
settings, its ``EvaluationManager``) and ``LQModel`` (a linear, then diagonal, then full quadratic
model of the cost, fitted to the evaluated points with rank weights).

One CMA generation of λ points (pycma's default λ = 4 + ⌊3 ln P⌋) is ranked on the surrogate:
pycma evaluates the points in the model's order, a few at a time, until the model ranks them with
Kendall τ ≥ 0.85; the rest get model values; then ``tell`` and the injection of the model's
optimum.  Which points are evaluated next depends on the costs of the points before, so one
iteration of the pipeline (K rows) holds one such batch:

    row 0       the CMA mean (the noiseless rollout, as for every variant; not told to pycma)
    rows 1 …    the batch's points, in pycma's order; a batch longer than K − 1 rows spans
                several iterations; a shorter one is followed by the generation's next
                unevaluated points in the model's order (evaluated ahead: when pycma asks for one
                of them later its cost is already known, and it is not executed again)

A point evaluated ahead that pycma never asks for is wasted, but it was executed, so it counts
(the pipeline counts every row of every iteration: u·K + 1).  pycma's decisions see only the costs
it asked for, in its order, so the sequence of points pycma evaluates is the one of its own loop
(``X = es.ask(); es.tell(X, SurrogatePopulation(f)(X)); es.inject([model.xopt])``) bit for bit.
The costs told are the totals J_k = Σ_i C_{k,i} (a black box).  σ0 = √λ_init as for cma-es; K ≥ 2.

lq-CMA-ES assumes a smooth cost whose ranking a quadratic model can learn; with noisy costs the
model's Kendall τ stays low, so pycma evaluates most of each generation (it falls back towards
plain CMA-ES, paying the mean's row on top).  Where all K costs of an iteration are equal they
carry no information (as for every variant): the open generation is dropped untold (pycma's mean
and σ²C stay) and a new one is drawn.  K beyond 1 + λ only repeats the mean.
"""

from __future__ import annotations

import base64
import pickle

import numpy as np

from .cma_es import CmaEs, pycma_options
from .learner import Learner

__all__ = ["LqCmaEs"]


class LqCmaEs(CmaEs):
    variant = "lq-cma-es"

    def __init__(self, **kwargs) -> None:
        Learner.__init__(self, **kwargs)
        import cma
        from cma import fitness_models

        self.es = cma.CMAEvolutionStrategy(
            self.mean.copy(), np.sqrt(self.lambda_init), pycma_options(self.rng, popsize=None)
        )
        self.surrogate = fitness_models.SurrogatePopulation(None)
        self._generation = None
        self._gen: dict | None = None  # the open generation (see _start_generation)
        self._rows: list[int] = []  # indices into the generation's X of rows 1 … K−1 asked
        self._start_generation()

    # -- pycma's SurrogatePopulation.__call__, as a state machine that stops where it needs costs --
    def _start_generation(self) -> None:
        model, s = self.surrogate.model, self.surrogate.settings
        X = self.es.ask()
        self.surrogate.count += 1
        if s.model_max_size_factor * len(X) > model.settings.max_absolute_size:
            if model.settings.max_absolute_size:
                model.reset()
            model.settings.max_absolute_size = s.model_max_size_factor * len(X)
        from cma.fitness_models import SurrogatePopulation

        evals = SurrogatePopulation.EvaluationManager(X)
        self.surrogate.evals = evals
        number = int(1 + max((len(X) * s.min_evals_percent / 100, 3 / model.settings.truncation_ratio - model.size)))
        self._gen = {"X": X, "evals": evals, "number": number, "known": {}, "order": None}
        self._plan()

    def _plan(self) -> None:
        """The model's order of the generation at the start of one pass of pycma's loop."""
        g, model = self._gen, self.surrogate.model
        g["order"] = (
            [int(i) for i in np.argsort([model.eval(x) for x in g["X"]])]
            if model.size > 1
            else list(range(len(g["X"])))
        )

    def _batch(self) -> list[int]:
        """The indices pycma's ``eval_sequence(number, …, order)`` evaluates in this pass, in order."""
        g = self._gen
        evaluated = g["evals"].evaluated
        todo = [i for i in g["order"] if not evaluated[i]]
        return todo[: max(0, g["number"] - sum(evaluated))]

    def _advance(self) -> None:
        """Run pycma's loop on as far as the costs known allow (passes whose points are all known,
        the generation's end: tell, injection, the next generation)."""
        s = self.surrogate.settings
        while True:
            g = self._gen
            batch = self._batch()
            if any(i not in g["known"] for i in batch):
                return
            evals, model, known = g["evals"], self.surrogate.model, g["known"]
            X = g["X"]
            lookup = {id(X[i]): known[i] for i in batch}
            evals.eval_sequence(g["number"], lambda x, lookup=lookup: lookup[id(x)], model.add_data_row, g["order"])
            model.sort(g["number"])
            tau = model.kendall(s.n_for_tau(len(X), evals.evaluations))
            if evals.remaining and tau < s.tau_truth_threshold - (
                s.tau_truth_threshold_correction * evals.evaluation_fraction
            ):
                g["number"] += int(np.ceil(g["number"] / 2))
                self._plan()
                continue
            model.sort(s.model_sort_globally or evals.evaluations)
            model.adapt_max_relative_size(tau)
            self.surrogate.evaluations += evals.evaluations
            F = evals.surrogate_values(model.eval, s.return_true_fitnesses)
            self.es.tell(X, F)
            self.es.countevals = self.surrogate.evaluations
            self.es.inject([model.xopt])
            self._start_generation()

    # -- the contract -----------------------------------------------------------------------------
    def ask(self) -> np.ndarray:
        g = self._gen
        need = [i for i in self._batch() if i not in g["known"]]
        ahead = [i for i in g["order"] if not g["evals"].evaluated[i] and i not in g["known"] and i not in need]
        self._rows = (need + ahead)[: self.n_rollouts - 1]
        self.mean = np.asarray(self.es.mean, dtype=float).copy()
        rows = [self.mean] + [np.asarray(g["X"][i], dtype=float) for i in self._rows]
        while len(rows) < self.n_rollouts:  # fewer points left in the generation than K − 1: the mean again
            rows.append(self.mean)
        samples = np.vstack(rows)
        self._asked = samples
        return samples.copy()

    def tell(self, samples: np.ndarray, costs: np.ndarray) -> None:
        """As :meth:`Learner.tell`; each cost is matched to the point asked by the sample's value
        (bit for bit), so the rows may come back in any order."""
        self._told = np.asarray(samples, dtype=float)
        super().tell(samples, costs)

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        if self._asked is None:
            raise RuntimeError("tell() without a preceding ask()")
        totals = costs.sum(axis=1)
        where = {self._asked[row].tobytes(): i for row, i in enumerate(self._rows, start=1)}
        known, mean = {}, self._asked[0].tobytes()
        for sample, total in zip(self._told, totals):
            key = sample.tobytes()
            if key in where:
                known[where[key]] = float(total)
            elif key != mean:
                raise ValueError("lq-cma-es was told a sample it did not ask for")
        self._rows = []
        if totals.max() == totals.min():  # no information: this generation is dropped, the mean stays
            self._start_generation()
            return
        self._gen["known"].update(known)
        self._advance()
        self.mean = np.asarray(self.es.mean, dtype=float).copy()

    @property
    def evaluations_used(self) -> int:
        """The costs pycma has asked for so far (its ``countevals``, plus the open generation's)."""
        return int(self.surrogate.evaluations + self._gen["evals"].evaluations)

    def state_dict(self) -> dict:
        """The base state plus pycma's strategy, surrogate and open generation, pickled (base64):
        pycma has no other exact serialisation.  Load only states of your own."""
        state = Learner.state_dict(self)
        del state["covariance"]
        settings, self.surrogate.settings = self.surrogate.settings, None  # pycma's defaults (lambdas)
        try:
            blob = pickle.dumps((self.es, self.surrogate, self._gen))
        finally:
            self.surrogate.settings = settings
        state["es"] = base64.b64encode(blob).decode("ascii")
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get("variant") != self.variant:
            raise ValueError(f"state is of variant {state.get('variant')!r}, this learner is {self.variant!r}")
        es, surrogate, gen = pickle.loads(base64.b64decode(state["es"]))
        from .cma_es import _Randn

        randn = es.opts["randn"]
        if not isinstance(randn, _Randn):
            raise ValueError("state of lq-cma-es: its pycma strategy does not draw from a learner's Generator")
        from cma.fitness_models import SurrogatePopulation

        surrogate.settings = SurrogatePopulation(None).settings
        self.es, self.surrogate, self._gen, self.rng = es, surrogate, gen, randn.rng
        self.rng.bit_generator.state = state["rng"]
        self.updates = int(state["updates"])
        self.mean = np.asarray(state["mean"], dtype=float)
        self._rows = []
        self._asked = None

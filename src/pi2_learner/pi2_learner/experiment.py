"""The in-process experiment: task × variant × seed × updates → the noiseless cost of every update.

Iteration u (u = 0 … U−1) evaluates K rollouts around the mean θ_u (rollout 0 is θ_u itself) and
updates to θ_{u+1}; after the last update θ_U is evaluated once more.  ``costs[u]`` is the
noiseless cost S_{0,1} of θ_u, so ``costs`` has U + 1 entries: ``costs[0]`` the initial cost,
``costs[U]`` the final one.  The ROS pipeline runs the same loop over topics and gives the same
numbers.
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from dmp_executor.optimum import known_optimum
from dmp_executor.task import Task

from .convergence import convergence, first_within
from .learner import Learner
from .variants import make_learner

__all__ = ["RunResult", "convergence_fields", "learner_for_task", "run_experiment", "write_results"]


@dataclass
class RunResult:
    task: str
    variant: str
    seed: int | None
    updates: int
    n_rollouts: int
    lambda_init: float
    costs: list[float]  # noiseless cost after u updates, u = 0 … U
    exploration: list[float]  # λ = trace(Σ)/P before update u
    best_rollout_cost: list[float]  # lowest total cost among the K rollouts of iteration u (u < U)
    final_theta: list[float]
    constraints: dict[str, float]  # via-point distance or amplitude limits of the final movement
    optimum: float | None = None  # J*
    wall_time: float = 0.0
    convergence: dict = field(default_factory=dict)

    def summary(self) -> dict:
        c = self.costs
        s = {"task": self.task, "variant": self.variant, "seed": self.seed, "updates": self.updates,
             "initial_cost": c[0], "final_cost": c[-1], **self.constraints, **self.convergence}
        if self.optimum is not None:
            s.update(optimum=self.optimum, final_over_optimum=c[-1] / self.optimum)
        return s


def learner_for_task(task: Task, variant: str, *, n_rollouts: int = 100, lambda_init: float,
                     seed=None, **kwargs) -> Learner:
    """A learner of ``variant`` sized for ``task`` (P = J·D, N, and pi2's basis)."""
    return make_learner(variant, n_params=task.n_params, n_steps=task.n_steps, n_rollouts=n_rollouts,
                        lambda_init=lambda_init, seed=seed, basis=task.dmp.basis(), **kwargs)


def run_experiment(
    task: Task,
    variant: str,
    *,
    seed: int | None = 0,
    updates: int = 1000,
    n_rollouts: int = 100,
    lambda_init: float,
    with_optimum: bool = True,
    progress: Callable[[str], None] | None = None,
    progress_every: int = 100,
    **learner_kwargs,
) -> RunResult:
    """Run ``updates`` updates of ``variant`` on ``task`` in this process."""
    if isinstance(updates, bool) or int(updates) != updates or updates < 1:
        raise ValueError(f"updates must be an integer >= 1, got {updates!r}")
    learner = learner_for_task(task, variant, n_rollouts=n_rollouts, lambda_init=lambda_init,
                               seed=seed, **learner_kwargs)
    costs, expl, best = [], [], []
    t0 = time.perf_counter()
    for u in range(int(updates)):
        samples = learner.ask()
        _, c = task.evaluate(samples)
        totals = c.sum(axis=1)
        costs.append(float(totals[0]))
        best.append(float(totals.min()))
        expl.append(learner.exploration)
        learner.tell(samples, c)
        if progress and (u % progress_every == 0 or u == updates - 1):
            progress(f"{task.name} {variant} seed={seed} update {u + 1}/{updates} "
                     f"cost={totals[0]:.6g} exploration={expl[-1]:.4g}")
    final, c = task.evaluate(learner.mean[None])
    costs.append(float(c.sum()))
    expl.append(learner.exploration)
    result = RunResult(task=task.name, variant=variant, seed=seed, updates=int(updates),
                       n_rollouts=n_rollouts, lambda_init=float(lambda_init), costs=costs,
                       exploration=expl, best_rollout_cost=best, final_theta=learner.mean.tolist(),
                       constraints=task.constraint_report(final.positions[0]),
                       wall_time=time.perf_counter() - t0)
    result.convergence = convergence_fields(costs)
    if with_optimum and (opt := known_optimum(task)) is not None:  # J*: only for the paper's costs
        result.optimum = opt
        result.convergence.update(within_5pct_at=first_within(costs, result.optimum, 0.05),
                                  within_1pct_at=first_within(costs, result.optimum, 0.01))
    return result


def convergence_fields(costs) -> dict:
    """The paper's convergence updates of a cost curve, as stored in a result file."""
    conv = convergence(costs)
    return {"converged_at": conv.update, "decrease_95_at": conv.decrease_95, "settled_1pct_at": conv.settled_1pct}


def write_results(results: list[RunResult], path: str | Path) -> Path:
    """Write runs as JSON: ``{"runs": [RunResult as a dict, …]}`` (see README for the fields)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"runs": [asdict(r) for r in results]}, indent=1))
    return path

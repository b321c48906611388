"""Learning the DMP goal beside θ (``task.learn_goal``): the goal update of PI²-SEQ (Stulp,
Theodorou, Schaal 2012, "Reinforcement learning with sequences of motion primitives for robust
manipulation", IEEE Transactions on Robotics 28(6)), for any variant.

Notation: K rollouts, rollout 0 noiseless; the goal mean g (J,); its exploration σ_g (J,).

    g_k = g + ε_{g,k},   ε_{g,k} ~ N(0, diag(σ_g²)),  ε_{g,0} = 0    (one goal per rollout)
    P_k = exp(−h (S_k − min S)/(max S − min S)) / Σ (…)               S_k = Σ_i C_{k,i}
    g ← g + Σ_k P_k ε_{g,k}
    σ_g² ← γ_g σ_g²                                                   (γ_g = 1: fixed)

S_k is the total cost of rollout k, the cost-to-go at t = 0: the goal acts on the whole movement,
so PI²-SEQ weights its exploration with the probabilities of the first time step, also for the
per-step variants; h is the learner's.  All K costs equal: the goal stays.  The goal noise has a
random stream of its own (seeded from the run's seed), so θ's samples are those of a run without
goal learning until the costs differ.  The update uses the K new rollouts only: a run that learns
its goal takes no ``reuse``.
"""

from __future__ import annotations

import numpy as np

from .learner import probabilities

__all__ = ["GoalLearner", "GOAL_STREAM"]

#: the goal noise's stream: numpy's generator seeded with [GOAL_STREAM, seed]
GOAL_STREAM = 27


class GoalLearner:
    """The goal's ask/tell: :meth:`ask` K goals (row 0 the mean), :meth:`tell` the update above."""

    def __init__(
        self, *, goal, exploration, n_rollouts: int, h: float = 10.0, decay: float = 1.0, seed: int | None = None
    ) -> None:
        self.mean = np.array(goal, dtype=float).reshape(-1)
        self.variance = np.asarray(exploration, dtype=float).reshape(-1) ** 2
        if self.variance.shape != self.mean.shape:
            raise ValueError(f"goal exploration must have {self.mean.size} values, got {self.variance.size}")
        self.n_rollouts, self.h, self.decay = int(n_rollouts), float(h), float(decay)
        self.rng = np.random.default_rng(None if seed is None else [GOAL_STREAM, int(seed)])

    @property
    def exploration(self) -> np.ndarray:
        """σ_g (J,), the standard deviation of the next samples."""
        return np.sqrt(self.variance)

    def ask(self) -> np.ndarray:
        """K goals (K, J); goal 0 is the mean."""
        noise = self.rng.standard_normal((self.n_rollouts, self.mean.size)) * self.exploration
        noise[0] = 0.0
        return self.mean + noise

    def tell(self, goals: np.ndarray, costs: np.ndarray) -> None:
        """g ← g + Σ_k P_k (g_k − g) with P_k from the total costs; then the variance decays."""
        p, informative = probabilities(np.asarray(costs, dtype=float).sum(axis=1), self.h)
        if informative:
            self.mean = self.mean + p @ (np.asarray(goals, dtype=float) - self.mean)
        self.variance = self.decay * self.variance

    def state_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "variance": self.variance.tolist(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.mean = np.asarray(state["mean"], dtype=float)
        self.variance = np.asarray(state["variance"], dtype=float)
        self.rng.bit_generator.state = state["rng"]

"""learner: the ask/tell learner of one variant, driven over topics.

Publishes ``rollouts`` (latched θ samples of the current iteration), ``progress`` (per update:
noiseless cost, exploration λ = trace(Σ)/P, best rollout cost) and ``run_status`` (latched JSON);
subscribes ``iteration_costs`` (the K × N costs the coordinator closed).  Iteration u = 0 … U−1
samples K rollouts around θ_u and updates; iteration U evaluates the final mean alone.  It
starts once ``expected_subscribers`` nodes subscribe to ``rollouts`` and a coordinator
publishes ``iteration_costs`` (after ``start_timeout`` s it starts with the coordinator and the
watchers alone: executors pull their work, so one that comes late, or never, only makes the run
slower), then exits 0 after the last update.

    ros2 run pi2_learner learner --ros-args -p variant:=pi2-cma
    ros2 run pi2_learner learner --ros-args --params-file config/rhythmic_2d.yaml -p updates:=200
"""
from __future__ import annotations

import json
import os
import pickle
import secrets
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter

from dmp_executor.task_params import declare_task
from pi2_msgs_py import contract as c
from pi2_msgs_py import topics as t
from pi2_msgs_py.ros_io import DropCounter, LatchedPublisher, flush, StartupError, declare, publisher, run_node, subscription

from .convergence import convergence
from .learner import DEFAULT_FLOOR, DEFAULT_RELATIVE_FLOOR
from .experiment import RunResult, convergence_fields, learner_for_task
from .variants import VARIANTS


class LearnerNode(Node):
    def __init__(self) -> None:
        super().__init__("learner")
        self.variant = declare(self, "variant", "pibb-cma", f"learner: {', '.join(VARIANTS)}",
                               choices=tuple(VARIANTS))
        self.task = declare_task(self)
        self.updates = declare(self, "updates", 1000, "number of updates U", low=1, high=10**8)
        k = declare(self, "n_rollouts", 100, "K rollouts per update (one noiseless)", low=2, high=10**6)
        lam = declare(self, "lambda_init", 100.0, "initial exploration: Σ_init = λ_init·I", low=1e-300, high=1e300)
        h = declare(self, "h", 10.0, "eliteness h of the probabilities exp(−h·normalised cost)", low=1e-9, high=1e9)
        decay = declare(self, "decay", 0.99, "pibb: exploration decay Σ ← decay·Σ per update", low=1e-9, high=1.0)
        floor = declare(self, "eigenvalue_floor", 0.0,
                        f"pi2-cma, pibb-cma: absolute lower bound of Σ's eigenvalues (0: {DEFAULT_FLOOR:g}·λ_init)",
                        low=0.0, high=1e300)
        floor_rel = declare(self, "eigenvalue_floor_relative", DEFAULT_RELATIVE_FLOOR,
                            "pi2-cma, pibb-cma: lower bound of Σ's eigenvalues relative to its largest "
                            "(Stulp & Sigaud; 0: the absolute floor only)", low=0.0, high=0.999)
        seed = declare(self, "seed", 1, "seed of the numpy Generator (same seed, same costs)", low=0, high=2**63 - 1)
        theta = declare(self, "theta_init", None, "initial mean θ, J·D values (default zeros)",
                        type_=Parameter.Type.DOUBLE_ARRAY)
        self.run_id = declare(self, "run_id", "", "run id in every message (default: random)") or secrets.token_hex(4)
        self.expected = declare(self, "expected_subscribers", 2,
                                "start when this many nodes subscribe to rollouts (executors + coordinator + recorder)",
                                low=1, high=10**6)
        self.start_timeout = declare(self, "start_timeout", 30.0,
                                     "seconds to wait for expected_subscribers before starting with those there "
                                     "(the coordinator and the watchers are always waited for; 0: no limit)",
                                     low=0.0, high=10.0**6)
        self.watchers = declare(self, "watchers", 0,
                                "nodes that must see the whole run (a recorder, monitors): the run starts when they "
                                "subscribe to every output topic too", low=0, high=10**6)
        self.progress_every = declare(self, "progress_every", 50, "log progress every this many updates", low=1, high=10**8)
        self.result_file = declare(self, "result_file", "", "write the run's costs as JSON here at the end")
        self.checkpoint = declare(self, "checkpoint", "",
                                  "save the learner's state here after every update (a pickle and <file>.json)")
        resume = declare(self, "resume", False, "continue from the checkpoint (same run id, same random stream)")
        try:
            self.learner = learner_for_task(self.task, self.variant, n_rollouts=k, lambda_init=lam, h=h,
                                            seed=seed, theta_init=None if theta is None else list(theta),
                                            decay=decay, eigenvalue_floor=floor or None,
                                            eigenvalue_floor_relative=floor_rel)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self.seed = seed
        self.config = {"variant": self.variant, "task": self.task.to_params(), "n_rollouts": k,
                       "updates": self.updates, "lambda_init": lam, "h": h, "decay": decay,
                       "eigenvalue_floor": getattr(self.learner, "eigenvalue_floor", None),
                       "eigenvalue_floor_relative": getattr(self.learner, "eigenvalue_floor_relative", None),
                       "seed": seed, "theta_init": None if theta is None else list(theta), "run_id": self.run_id}
        self.drops = DropCounter(self)
        self._rollouts = LatchedPublisher(self, t.ROLLOUTS)
        self._progress = publisher(self, t.PROGRESS)
        self._status = LatchedPublisher(self, t.RUN_STATUS)
        subscription(self, t.ITERATION_COSTS, self._on_costs)
        self.iteration = -1  # the open iteration, -1 before the start
        self.samples: np.ndarray | None = None
        self.costs: list[float] = []
        self.exploration: list[float] = []
        self.best: list[float] = []
        self.finished = False
        self._done_at: float | None = None
        if resume:
            self._resume()
        self._waiting_since = self._wait_started = time.monotonic()
        self._iteration_sent = time.monotonic()
        self._t0 = 0.0
        self._send_status("waiting")
        self._timer = self.create_timer(0.2, self._wait_for_peers)
        self.get_logger().info(
            f"run {self.run_id}: {self.variant} on {self.task.name}, K={k}, U={self.updates}, "
            f"λ_init={lam:g}, seed={seed}; waiting for {self.expected} subscriber(s) of "
            f"'{t.ROLLOUTS.name}' and a coordinator")

    # -- checkpoints ----------------------------------------------------------------------------
    def _save_checkpoint(self) -> None:
        """The state after the update of iteration ``self.iteration``: pickle, then a JSON sidecar."""
        path = Path(self.checkpoint)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {"config": self.config, "iteration": self.iteration, "learner": self.learner,
                 "costs": self.costs, "exploration": self.exploration, "best": self.best}
        tmp = path.with_name(path.name + ".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)  # the user's only: a pickle
        with open(fd, "wb") as f:
            f.write(pickle.dumps(state))
        os.replace(tmp, path)  # atomic: a kill leaves the previous checkpoint or this one
        side = path.with_name(path.name + ".json")
        side.with_name(side.name + ".tmp").write_text(json.dumps(
            {"run_id": self.run_id, "completed_iteration": self.iteration, "updates": self.updates}))
        os.replace(side.with_name(side.name + ".tmp"), side)

    def _resume(self) -> None:
        """Continue after the last completed iteration of ``checkpoint`` (a trusted local file)."""
        if not self.checkpoint:
            raise StartupError("parameter 'resume' needs parameter 'checkpoint' (the file to resume from)")
        try:
            state = pickle.loads(Path(self.checkpoint).read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError) as exc:
            raise StartupError(f"parameter 'checkpoint': cannot resume from {self.checkpoint!r}: {exc}") from None
        saved = dict(state["config"])
        mine = {k: v for k, v in self.config.items() if k != "run_id"}
        diff = sorted(k for k in mine if saved.get(k) != mine[k])
        if diff:
            raise StartupError(f"parameter 'resume': the checkpoint is of another run configuration "
                               f"(differs in {', '.join(diff)})")
        self.learner = state["learner"]
        self.run_id = self.config["run_id"] = saved["run_id"]
        self.costs, self.exploration, self.best = state["costs"], state["exploration"], state["best"]
        self.resume_from = state["iteration"]
        self.get_logger().info(f"resuming run {self.run_id} after iteration {self.resume_from} "
                               f"({self.resume_from + 1} of {self.updates} updates done)")

    # -- start ----------------------------------------------------------------------------------
    def _wait_for_peers(self) -> None:
        if self._done_at is not None:  # linger so that the last messages are delivered
            if time.monotonic() - self._done_at > 0.5:
                flush(self._rollouts, self._status, self._progress)
                self.finished = True
            return
        if self._t0:
            waited = time.monotonic() - self._iteration_sent
            if waited > 10.0 and time.monotonic() - self._waiting_since > 10.0:
                self._waiting_since = time.monotonic()
                self.get_logger().warning(f"iteration {self.iteration}: no costs for {waited:.0f} s; waiting "
                                          f"({self._rollouts.get_subscription_count()} subscriber(s) of "
                                          f"'{t.ROLLOUTS.name}': is an executor running?)")
            return
        subs = self._rollouts.get_subscription_count()
        coord = self.count_publishers(t.ITERATION_COSTS.name)
        watched = min([self.count_subscribers(tp.name) for tp in (t.LEARNED_TRAJECTORY, t.LEARNED_COST)]
                      + [self._progress.get_subscription_count(), self._status.get_subscription_count(),
                         self.count_subscribers(t.ITERATION_COSTS.name) - 1])
        late = 0 < self.start_timeout < time.monotonic() - self._wait_started
        if (subs >= self.expected or late) and coord >= 1 and watched >= self.watchers:
            if subs < self.expected:
                self.get_logger().warning(
                    f"starting with {subs}/{self.expected} subscriber(s) of '{t.ROLLOUTS.name}' after "
                    f"{self.start_timeout:g} s (start_timeout); executors that join later pull their work")
            self._t0 = time.perf_counter()
            self.iteration = getattr(self, "resume_from", -1)
            self._send_status("running")
            self._next_iteration()
        elif time.monotonic() - self._waiting_since > 5.0:
            self._waiting_since = time.monotonic()
            self.get_logger().info(f"waiting: {subs}/{self.expected} subscriber(s) of '{t.ROLLOUTS.name}', "
                                   f"{coord} coordinator(s), {max(watched, 0)}/{self.watchers} watcher(s)")

    # -- the loop -------------------------------------------------------------------------------
    def _next_iteration(self) -> None:
        self.iteration += 1
        if self.iteration < self.updates:
            self.samples = self.learner.ask()
        else:  # the final evaluation: the mean alone
            self.samples = self.learner.mean[None].copy()
        self._rollouts.publish(c.encode_rollouts(run=self.run_id, iteration=self.iteration, samples=self.samples))
        self._iteration_sent = time.monotonic()

    def _on_costs(self, data: bytes) -> None:
        try:
            msg = c.decode_iteration_costs(data, n_steps=self.task.n_steps)
        except c.MessageError as exc:
            return self.drops.drop(t.ITERATION_COSTS.name, "malformed", str(exc))
        if msg.run != self.run_id or msg.iteration != self.iteration or self.samples is None:
            return self.drops.drop(t.ITERATION_COSTS.name, "stale or unknown iteration",
                                   f"{msg.run}/{msg.iteration}, open: {self.run_id}/{self.iteration}")
        if msg.costs.shape[0] != self.samples.shape[0]:
            return self.drops.drop(t.ITERATION_COSTS.name, "wrong number of rollouts")
        totals = msg.costs.sum(axis=1)
        u = self.iteration
        self.costs.append(float(totals[0]))
        self.exploration.append(self.learner.exploration)
        self._progress.publish(c.encode_progress(run=self.run_id, iteration=u, cost=totals[0],
                                                 exploration=self.exploration[-1], best_cost=float(totals.min())))
        if u < self.updates:
            self.best.append(float(totals.min()))
            try:
                self.learner.tell(self.samples, msg.costs)
            except ValueError as exc:  # non-finite costs: never part of an update
                return self.drops.drop(t.ITERATION_COSTS.name, "invalid costs", str(exc))
            if self.checkpoint:
                self._save_checkpoint()
            if (u + 1) % self.progress_every == 0 or u == 0:
                self.get_logger().info(f"update {u + 1}/{self.updates}: cost {totals[0]:.6g}, "
                                       f"exploration {self.exploration[-1]:.4g}, best rollout {totals.min():.6g}")
            self._next_iteration()
        else:
            self._finish()

    def _finish(self) -> None:
        wall = time.perf_counter() - self._t0
        conv = convergence(self.costs)
        self.get_logger().info(
            f"run {self.run_id} done: {self.updates} updates in {wall:.1f} s, cost {self.costs[0]:.6g} -> "
            f"{self.costs[-1]:.6g}, converged at update {conv.update}; dropped messages: {self.drops.total}")
        if self.result_file:
            final, _ = self.task.evaluate(self.learner.mean[None])
            result = asdict(RunResult(
                task=self.task.name, variant=self.variant, seed=self.seed, updates=self.updates,
                n_rollouts=self.learner.n_rollouts, lambda_init=self.learner.lambda_init, costs=self.costs,
                exploration=self.exploration, best_rollout_cost=self.best, final_theta=self.learner.mean.tolist(),
                constraints=self.task.constraint_report(final.positions[0]), wall_time=wall,
                convergence=convergence_fields(self.costs)))
            result.update(run_id=self.run_id, dropped=self.drops.as_dict())
            Path(self.result_file).parent.mkdir(parents=True, exist_ok=True)
            Path(self.result_file).write_text(json.dumps({"runs": [result]}, indent=1))
        self._send_status("done")
        self._done_at = time.monotonic()

    def _send_status(self, state: str) -> None:
        status = {"run": self.run_id, "state": state, "variant": self.variant, "task": self.task.name,
                  "iteration": max(self.iteration, 0), "updates": self.updates, "config": self.config}
        if self.costs:
            status["cost"] = self.costs[-1]
        self._status.publish(c.encode_status(status))


def main(args=None) -> int:
    return run_node(LearnerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

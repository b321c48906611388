#!/usr/bin/env python3
"""A test tool: write a synthetic run recording (one MCAP file) in the recorder's layout.

The in-process learner runs the real loop (``learner.ask()`` → ``task.evaluate`` → ``tell``) and
every message the ROS pipeline would carry is written with :class:`pi2_recording.BagWriter` and
the contract's encoders, so the expected numbers are known exactly:

* per iteration u = 0 … U−1: /rollouts, /rollout_costs (``executors`` chunks), /noiseless_trajectory,
  /iteration_costs, /progress [cost, λ, best], /learned_trajectory, /learned_cost; then the final
  evaluation of the mean alone as iteration U (K = 1);
* /run_status (waiting, running, then done | interrupted | failed), every one carrying ``config``;
* metadata ``pi2_run`` (written at the start with config null, again once the config is known, and
  a final one with ``ended_at``/``end``: the last one counts, as in the recorder) and
  ``parameters:<ns>/learner``.

``stop_after=m`` writes only iterations 0 … m−1 (an interrupted run); ``crash=True`` leaves the file
as a SIGKILLed recorder would (no final metadata, no summary, no footer: a copy of the file taken
after the last finished chunk).  ``namespace='/ns'`` stores every topic as ``/ns/<name>``.

    python test/tools/make_recording.py OUT.mcap [--task discrete_2d] [--variant pibb-cma] [--updates 50]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dmp_executor.task import Task
from pi2_learner.experiment import learner_for_task
from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import encode_costs, encode_iteration_costs, encode_rollouts
from pi2_msgs_py.qos import qos_for
from pi2_msgs_py.report_msgs import encode_learned_cost, encode_progress, encode_robot_time
from pi2_msgs_py.run_status import encode_status
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_recording import BagWriter

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # test/: the suite's shared helpers
from core_helpers import TASK_PARAMS  # noqa: E402

# The paper's reference tasks (the values of config/*.yaml), as Task.from_params takes them.
TASKS: dict[str, dict] = TASK_PARAMS

T0_NS = 1_700_000_000_000_000_000  # log times: from here, 1 µs per message
STARTED_AT, ENDED_AT = "2024-05-01T12:00:00.000+00:00", "2024-05-01T12:05:00.000+00:00"  # pi2_run


@dataclass
class Expected:
    """What was written: the numbers a reader must find again."""

    path: Path
    run_id: str
    config: dict
    task: Task
    iterations: list[int] = field(default_factory=list)
    costs: list[float] = field(default_factory=list)  # noiseless cost per written iteration
    exploration: list[float] = field(default_factory=list)
    best_rollout_cost: list[float] = field(default_factory=list)
    positions: dict[int, np.ndarray] = field(default_factory=dict)  # learned trajectory per iteration
    final_constraints: dict[str, float] = field(default_factory=dict)  # of the last learned trajectory
    end: str | None = None
    messages: int = 0


def make_recording(
    path: str | Path,
    *,
    task: str | dict = "discrete_2d",
    variant: str = "pibb-cma",
    updates: int = 20,
    n_rollouts: int = 10,
    lambda_init: float = 100.0,
    seed: int = 1,
    run_id: str = "synthetic",
    namespace: str = "",
    stop_after: int | None = None,
    end: str | None = None,
    crash: bool = False,
    rollout_trajectories: bool = False,
    executed: bool = False,
    robot_time: tuple[float, float] | None = None,
    executors: int = 2,
    chunk_size: int = 1 << 20,
    compression: str = "zstd",
) -> Expected:
    """Write the recording of one run to ``path``; returns what was written (see module doc).

    ``executed``: also rollout 0's ``executed_trajectories`` as a stand-in robot measures it (the
    planned positions one step late).  ``robot_time`` = (reset s, movement s): every rollout's
    ``robot_time`` row, each chunk's on robot ``arm<i>``, measured.

    ``end``: the final ``pi2_run`` end value (default: 'completed' for a full run, 'interrupted' when
    ``stop_after`` is set); ignored with ``crash``.
    """
    path = Path(path)
    params = TASKS[task] if isinstance(task, str) else dict(task)
    tk = Task.from_params(params)
    learner = learner_for_task(tk, variant, n_rollouts=n_rollouts, lambda_init=lambda_init, seed=seed)
    config = _config(
        tk,
        learner,
        variant=variant,
        n_rollouts=n_rollouts,
        updates=updates,
        lambda_init=lambda_init,
        seed=seed,
        run_id=run_id,
    )
    n_iter = updates + 1 if stop_after is None else min(int(stop_after), updates + 1)
    if end is None:
        end = "completed" if n_iter == updates + 1 else "interrupted"
    exp = Expected(path=path, run_id=run_id, config=config, task=tk, end=None if crash else end)
    names = [tp for tp in t.ALL_TOPICS if tp is not t.ROLLOUT_TRAJECTORIES or rollout_trajectories]

    target = path
    tmpdir = None
    if crash:  # write elsewhere, copy what is on disk before the end: a SIGKILLed recorder's file
        tmpdir = tempfile.mkdtemp(prefix="make_recording_")
        target = Path(tmpdir) / path.name
    rec = _Recording(BagWriter(target, compression=compression, chunk_size=chunk_size), exp, names, namespace, end)
    try:
        rec.start()
        for u in range(n_iter):
            _write_iteration(
                rec,
                learner,
                u,
                executors=executors,
                rollout_trajectories=rollout_trajectories,
                executed=executed,
                robot_time=robot_time,
            )
        if exp.iterations:
            exp.final_constraints = tk.constraint_report(exp.positions[exp.iterations[-1]])
        if crash:
            rec.bag.flush()
            shutil.copyfile(target, path)  # what the kernel has: finished chunks, no summary/footer
        else:
            rec.status({"completed": "done", "failed": "failed"}.get(end, "interrupted"), n_iter - 1)
            rec.run_meta(config, run_id, final=True)
    finally:
        rec.bag.close()
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
    return exp


def _config(tk: Task, learner, *, variant, n_rollouts, updates, lambda_init, seed, run_id) -> dict:
    """The run's configuration, as the learner reports it (``config`` of /run_status and ``pi2_run``)."""
    return {
        "variant": variant,
        "task": tk.to_params(),
        "n_rollouts": n_rollouts,
        "updates": updates,
        "lambda_init": lambda_init,
        "h": 10.0,
        "decay": 0.99,
        "eigenvalue_floor": getattr(learner, "eigenvalue_floor", None),
        "seed": seed,
        "theta_init": None,
        "run_id": run_id,
    }


class _Recording:
    """The file being written: every message under its topic (``/ns/<name>`` with a namespace) at the
    next log time, 1 µs apart, counted in ``exp.messages``; the ``pi2_run`` metadata and /run_status."""

    def __init__(self, bag: BagWriter, exp: Expected, topics: list, namespace: str, end: str) -> None:
        self.bag, self.exp, self.topics, self.end = bag, exp, topics, end
        self.ns = namespace.rstrip("/")
        self.full = {tp.name: f"{self.ns}/{tp.name}" for tp in topics}
        self.recorded = json.dumps(list(self.full.values()))
        self.clock = T0_NS

    def write(self, name: str, data: bytes) -> None:
        self.clock += 1000
        self.bag.write(self.full[name], data, log_time_ns=self.clock)
        self.exp.messages += 1

    def run_meta(self, cfg, rid: str, final: bool) -> None:
        data = {
            "run_id": rid,
            "config": json.dumps(cfg),
            "started_at": STARTED_AT,
            "versions": json.dumps({"pi2_learner": "0.0.0", "numpy": np.__version__}),
            "recorded_topics": self.recorded,
        }
        if final:
            data.update(ended_at=ENDED_AT, end=self.end)
        self.bag.add_metadata("pi2_run", data)

    def status(self, state: str, it: int) -> None:
        exp = self.exp
        s = {
            "run": exp.run_id,
            "state": state,
            "variant": exp.config["variant"],
            "task": exp.task.name,
            "iteration": it,
            "updates": exp.config["updates"],
            "config": exp.config,
        }
        if exp.costs:
            s["cost"] = exp.costs[-1]
        self.write("run_status", encode_status(s))

    def start(self) -> None:
        """The topics, then what the recorder has before the first iteration: its first ``pi2_run``
        (nothing known yet), waiting, the configuration, the learner's parameters, running."""
        config = self.exp.config
        for tp in self.topics:
            self.bag.add_topic(self.full[tp.name], tp.type_name, qos=qos_for(tp))
        self.run_meta(None, "", final=False)
        self.status("waiting", 0)
        self.run_meta(config, self.exp.run_id, final=False)
        self.bag.add_metadata(
            f"parameters:{self.ns}/learner",
            {
                key: json.dumps(config[key])
                for key in ("variant", "updates", "n_rollouts", "lambda_init", "seed", "run_id")
            },
        )
        self.status("running", 0)


def _write_iteration(rec: _Recording, learner, u: int, **contents) -> None:
    """Iteration ``u``: its samples (the mean alone as the final evaluation, iteration U), their
    costs in chunks, the iteration's costs and progress, the learned trajectory and cost; the
    learner is told the costs (but of the final evaluation) and ``rec.exp`` gets the numbers.
    ``contents``: what else is written (_write_chunks)."""
    exp, tk, run_id = rec.exp, rec.exp.task, rec.exp.run_id
    final_eval = u == exp.config["updates"]
    samples = learner.mean[None].copy() if final_eval else learner.ask()
    rollouts, costs = tk.evaluate(samples)
    totals = costs.sum(axis=1)
    rec.write("rollouts", encode_rollouts(run=run_id, iteration=u, samples=samples))
    stamp = T0_NS + u * 1_000_000
    _write_chunks(rec, u, stamp, rollouts, costs, **contents)
    rec.write("iteration_costs", encode_iteration_costs(run=run_id, iteration=u, costs=costs))
    expl = learner.exploration
    rec.write(
        "progress",
        encode_progress(
            run=run_id, iteration=u, cost=float(totals[0]), exploration=expl, best_cost=float(totals.min())
        ),
    )
    rec.write("learned_trajectory", _traj(tk, run_id, u, 0, stamp, rollouts, 0))
    rec.write("learned_cost", encode_learned_cost(run=run_id, iteration=u, cost=float(totals[0])))
    exp.iterations.append(u)
    exp.costs.append(float(totals[0]))
    exp.exploration.append(float(expl))
    exp.best_rollout_cost.append(float(totals.min()))
    exp.positions[u] = rollouts.positions[0].copy()
    if not final_eval:
        learner.tell(samples, costs)


def _write_chunks(
    rec: _Recording, u: int, stamp: int, rollouts, costs, *, executors, rollout_trajectories, executed, robot_time
) -> None:
    """The K rollouts of iteration ``u`` split among ``executors``, as each executor sends its chunk:
    its rollout trajectories and robot-time rows (when asked for), its costs; and with the chunk of
    rollout 0 the noiseless trajectory (and what the robot executed, with ``executed``)."""
    tk, run_id = rec.exp.task, rec.exp.run_id
    k = costs.shape[0]
    bounds = np.linspace(0, k, min(executors, k) + 1).astype(int)
    for chunk, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if rollout_trajectories:
            for r in range(a, b):
                rec.write("rollout_trajectories", _traj(tk, run_id, u, r, stamp, rollouts, r))
        if robot_time is not None:
            for r in range(a, b):
                rec.write("robot_time", _robot_time_row(run_id, u, r, f"arm{chunk}", robot_time))
        rec.write("rollout_costs", encode_costs(run=run_id, iteration=u, first=int(a), costs=costs[a:b]))
        if a == 0:
            rec.write("noiseless_trajectory", _traj(tk, run_id, u, 0, stamp, rollouts, 0))
            if executed:
                rec.write("executed_trajectories", _traj(tk, run_id, u, 0, stamp, _one_step_late(rollouts), 0))


def _robot_time_row(run: str, u: int, r: int, executor: str, robot_time: tuple[float, float]) -> bytes:
    """One rollout's robot time, measured: (reset s, movement s)."""
    return encode_robot_time(
        run=run,
        iteration=u,
        rollout=r,
        executor=executor,
        reset=robot_time[0],
        movement=robot_time[1],
        measured=True,
    )


def _one_step_late(rollouts):
    """What a stand-in robot executes: the planned positions, velocities and accelerations one step late."""
    return type(rollouts)(
        *(
            np.concatenate([x[:, :1], x[:, :-1]], axis=1)
            for x in (rollouts.positions, rollouts.velocities, rollouts.accelerations)
        )
    )


def _traj(tk: Task, run: str, u: int, r: int, stamp: int, rollouts, row: int) -> bytes:
    return encode_trajectory(
        run=run,
        iteration=u,
        rollout=r,
        stamp_ns=stamp,
        joint_names=tk.joint_names,
        times=tk.dmp.times,
        positions=rollouts.positions[row],
        velocities=rollouts.velocities[row],
        accelerations=rollouts.accelerations[row],
    )


def make_foreign(path: str | Path) -> Path:
    """A valid MCAP file that is not a recording of this project (unrelated topics, no pi2_run)."""
    path = Path(path)
    with BagWriter(path) as bag:
        bag.add_topic("/chatter", t.STRING)
        bag.add_topic("/camera/points", t.FLOAT64_MULTIARRAY)
        for i in range(5):
            bag.write("/chatter", encode_status({"run": "x", "state": "running"}), log_time_ns=T0_NS + i)
        bag.add_metadata("something_else", {"key": "value"})
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--task", default="discrete_2d", choices=sorted(TASKS))
    ap.add_argument("--variant", default="pibb-cma")
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--rollouts", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stop-after", type=int, default=None)
    ap.add_argument("--crash", action="store_true")
    args = ap.parse_args(argv)
    exp = make_recording(
        args.out,
        task=args.task,
        variant=args.variant,
        updates=args.updates,
        n_rollouts=args.rollouts,
        seed=args.seed,
        stop_after=args.stop_after,
        crash=args.crash,
        run_id=f"{args.task}-{args.variant}-{args.seed}".replace("_", "-"),
    )
    print(f"{exp.path}: {exp.messages} messages, {len(exp.iterations)} iterations, final cost {exp.costs[-1]:.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

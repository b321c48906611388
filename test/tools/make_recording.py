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
    config = {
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
    n_iter = updates + 1 if stop_after is None else min(int(stop_after), updates + 1)
    if end is None:
        end = "completed" if n_iter == updates + 1 else "interrupted"
    exp = Expected(path=path, run_id=run_id, config=config, task=tk, end=None if crash else end)
    ns = namespace.rstrip("/")
    names = [tp for tp in t.ALL_TOPICS if tp is not t.ROLLOUT_TRAJECTORIES or rollout_trajectories]
    full = {tp.name: f"{ns}/{tp.name}" for tp in names}
    recorded = json.dumps(list(full.values()))
    started = "2024-05-01T12:00:00.000+00:00"

    target = path
    tmpdir = None
    if crash:  # write elsewhere, copy what is on disk before the end: a SIGKILLed recorder's file
        tmpdir = tempfile.mkdtemp(prefix="make_recording_")
        target = Path(tmpdir) / path.name
    bag = BagWriter(target, compression=compression, chunk_size=chunk_size)
    clock = [T0_NS]

    def write(name: str, data: bytes) -> None:
        clock[0] += 1000
        bag.write(full[name], data, log_time_ns=clock[0])
        exp.messages += 1

    def run_meta(cfg, rid: str, final: bool) -> None:
        data = {
            "run_id": rid,
            "config": json.dumps(cfg),
            "started_at": started,
            "versions": json.dumps({"pi2_learner": "0.0.0", "numpy": np.__version__}),
            "recorded_topics": recorded,
        }
        if final:
            data.update(ended_at="2024-05-01T12:05:00.000+00:00", end=end)
        bag.add_metadata("pi2_run", data)

    def status(state: str, it: int) -> None:
        s = {
            "run": run_id,
            "state": state,
            "variant": variant,
            "task": tk.name,
            "iteration": it,
            "updates": updates,
            "config": config,
        }
        if exp.costs:
            s["cost"] = exp.costs[-1]
        write("run_status", encode_status(s))

    try:
        for tp in names:
            bag.add_topic(full[tp.name], tp.type_name, qos=qos_for(tp))
        run_meta(None, "", final=False)  # the recorder's first record: nothing known yet
        status("waiting", 0)
        run_meta(config, run_id, final=False)
        bag.add_metadata(
            f"parameters:{ns}/learner",
            {
                "variant": json.dumps(variant),
                "updates": json.dumps(updates),
                "n_rollouts": json.dumps(n_rollouts),
                "lambda_init": json.dumps(lambda_init),
                "seed": json.dumps(seed),
                "run_id": json.dumps(run_id),
            },
        )
        status("running", 0)
        for u in range(n_iter):
            final_eval = u == updates
            samples = learner.mean[None].copy() if final_eval else learner.ask()
            rollouts, costs = tk.evaluate(samples)
            totals = costs.sum(axis=1)
            write("rollouts", encode_rollouts(run=run_id, iteration=u, samples=samples))
            k = samples.shape[0]
            bounds = np.linspace(0, k, min(executors, k) + 1).astype(int)
            stamp = T0_NS + u * 1_000_000
            for chunk, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
                if rollout_trajectories:
                    for r in range(a, b):
                        write("rollout_trajectories", _traj(tk, run_id, u, r, stamp, rollouts, r))
                if robot_time is not None:
                    for r in range(a, b):
                        row = encode_robot_time(
                            run=run_id,
                            iteration=u,
                            rollout=r,
                            executor=f"arm{chunk}",
                            reset=robot_time[0],
                            movement=robot_time[1],
                            measured=True,
                        )
                        write("robot_time", row)
                write("rollout_costs", encode_costs(run=run_id, iteration=u, first=int(a), costs=costs[a:b]))
                if a == 0:
                    write("noiseless_trajectory", _traj(tk, run_id, u, 0, stamp, rollouts, 0))
                    if executed:
                        late = type(rollouts)(
                            *(
                                np.concatenate([x[:, :1], x[:, :-1]], axis=1)
                                for x in (rollouts.positions, rollouts.velocities, rollouts.accelerations)
                            )
                        )
                        write("executed_trajectories", _traj(tk, run_id, u, 0, stamp, late, 0))
            write("iteration_costs", encode_iteration_costs(run=run_id, iteration=u, costs=costs))
            expl = learner.exploration
            write(
                "progress",
                encode_progress(
                    run=run_id, iteration=u, cost=float(totals[0]), exploration=expl, best_cost=float(totals.min())
                ),
            )
            write("learned_trajectory", _traj(tk, run_id, u, 0, stamp, rollouts, 0))
            write("learned_cost", encode_learned_cost(run=run_id, iteration=u, cost=float(totals[0])))
            exp.iterations.append(u)
            exp.costs.append(float(totals[0]))
            exp.exploration.append(float(expl))
            exp.best_rollout_cost.append(float(totals.min()))
            exp.positions[u] = rollouts.positions[0].copy()
            if not final_eval:
                learner.tell(samples, costs)
        if exp.iterations:
            exp.final_constraints = tk.constraint_report(exp.positions[exp.iterations[-1]])
        if crash:
            bag.flush()
            shutil.copyfile(target, path)  # what the kernel has: finished chunks, no summary/footer
        else:
            status({"completed": "done", "failed": "failed"}.get(end, "interrupted"), n_iter - 1)
            run_meta(config, run_id, final=True)
    finally:
        bag.close()
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
    return exp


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

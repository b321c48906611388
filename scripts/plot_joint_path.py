#!/usr/bin/env python3
"""Plot a 2-joint task's movement in joint space: the initial and the learned path, the task's
position limits and the forbidden region of its ``terms`` cost; and the joint speeds against the
speed limits.  θ comes from a result JSON (run_experiment.py --out, run_pipeline.py --result), or
the run is made in process.  A run measured on a robot also shows what the robot did with the learned
θ (executed, from the recording: --recording, default the .mcap beside --result) beside the plan.

    python scripts/plot_joint_path.py --task config/reach_around_2d.yaml --updates 300 \
        --out docs/own_task/reach_around_2d.png
    python scripts/plot_joint_path.py --task config/reach_around_2d.yaml --result runs/reach.json --out reach.png
    python scripts/plot_joint_path.py --task config/reach_around_2d.yaml --result runs/robot.json \
        --recording runs/robot.mcap --out robot.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for pkg in ("dmp_executor", "pi2_msgs_py", "pi2_learner"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import numpy as np  # noqa: E402

from dmp_executor.task import TaskError, load_task  # noqa: E402
from pi2_learner.variants import DEFAULT_LAMBDA_INIT, learner_settings  # noqa: E402


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", required=True, help="a task file with two joints")
    ap.add_argument("--result", type=Path, help="a result JSON (its first run's final_theta)")
    ap.add_argument("--variant", default="pibb-cma")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--recording",
        type=Path,
        help="the run's recording (default: the .mcap beside --result, if there is one): on a robot, the "
        "executed movement of the learned θ is drawn beside the planned one",
    )
    ap.add_argument("--out", type=Path, required=True)
    return ap


def _limits_and_region(ax, lim, cost) -> None:
    """The position limits (dashed) and the cost's forbidden region with its margin, in joint space."""
    from matplotlib.patches import Ellipse, Rectangle

    finite = lim.position_min is not None and lim.position_max is not None
    if finite and np.all(np.isfinite(lim.position_min[:2])) and np.all(np.isfinite(lim.position_max[:2])):
        lo, hi = lim.position_min, lim.position_max
        ax.add_patch(Rectangle(lo, *(hi - lo), fill=False, linestyle="--", color="0.3", label="position limits"))
    region = getattr(cost, "region", None)
    if region is not None:
        c, r, m = region
        ax.add_patch(Ellipse(c, 2 * r[0], 2 * r[1], color="#d62728", alpha=0.3, label="forbidden region"))
        if m > 0:
            ax.add_patch(
                Ellipse(
                    c,
                    2 * r[0] * (1 + m),
                    2 * r[1] * (1 + m),
                    fill=False,
                    color="#d62728",
                    linestyle=":",
                    label="its margin",
                )
            )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.recording is None and args.result is not None and args.result.with_suffix(".mcap").is_file():
        args.recording = args.result.with_suffix(".mcap")
    if args.recording is not None and not args.recording.is_file():
        print(f"error: --recording: the file {str(args.recording)!r} does not exist", file=sys.stderr)
        return 2
    try:
        task = load_task(args.task)
        params = {"lambda_init": DEFAULT_LAMBDA_INIT, **learner_settings(args.task)}
    except TaskError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if task.dmp.n_dofs != 2:
        print(f"error: {task.name} has {task.dmp.n_dofs} joints; this plot is for 2", file=sys.stderr)
        return 2
    theta0 = np.asarray(params.get("theta_init") or np.zeros(task.n_params), dtype=float)
    if args.result:
        run = json.loads(args.result.read_text())["runs"][0]
        theta, costs = np.asarray(run["final_theta"]), run["costs"]
        label = f"{run['variant']}, {run['updates']} updates"
    else:
        from pi2_learner.experiment import run_experiment

        params.pop("n_rollouts", None)
        res = run_experiment(task, args.variant, seed=args.seed, updates=args.updates, **params)
        theta, label, costs = np.asarray(res.final_theta), f"{args.variant}, {args.updates} updates", res.costs
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first, learned = task.dmp.rollouts(theta0), task.dmp.rollouts(theta)
    executed = _executed(args.recording) if args.recording else None
    names, lim, cost = task.joint_names, task.limits, task.cost
    fig, (ax, av) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]})
    _limits_and_region(ax, lim, cost)
    start = task.dmp.start
    ax.plot(
        *np.vstack([start, first.positions[0]]).T,
        color="0.55",
        linestyle="--",
        label="initial (θ_init)" if params.get("theta_init") else "initial (θ = 0)",
    )
    planned = "learned, planned" if executed is not None else "learned"
    ax.plot(*np.vstack([start, learned.positions[0]]).T, color="#1f77b4", linewidth=2, label=f"{planned} ({label})")
    if executed is not None:
        ax.plot(*np.vstack([start, executed.positions]).T, color="k", linewidth=1, label="executed on the robot")
    ax.plot(*task.dmp.start, "o", color="k")
    ax.plot(*task.dmp.goal, "s", color="k", markerfacecolor="none", label="start, goal")
    ax.set_xlabel(f"{names[0]}")
    ax.set_ylabel(f"{names[1]}")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper left")
    ax.set_title(f"{task.name}: joint space", fontsize="medium")
    t = task.dmp.times
    for j, color in enumerate(("#1f77b4", "#ff7f0e")):
        av.plot(t, learned.velocities[0, :, j], color=color, label=f"{names[j]} (learned)")
        av.plot(t, first.velocities[0, :, j], color=color, linestyle="--", alpha=0.5, label=f"{names[j]} (initial)")
        if executed is not None:
            av.plot(
                t, executed.velocities[:, j], color=color, linewidth=0.8, linestyle=":", label=f"{names[j]} (executed)"
            )
    if lim.velocity_max is not None:
        for sign in (1, -1):
            av.axhline(sign * lim.velocity_max.max(), color="0.3", linestyle="--", linewidth=1)
    av.set_xlabel("time (s)")
    av.set_ylabel("joint velocity")
    av.grid(alpha=0.3)
    av.legend(fontsize="x-small")
    report = task.constraint_report(learned.positions[0])
    av.set_title(
        f"cost {costs[0]:.4g} → {costs[-1]:.4g}\n" + ", ".join(f"{k} {v:.3g}" for k, v in report.items()),
        fontsize="small",
    )
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}; {report}")
    return 0


def _executed(recording: Path):
    """The executed (measured) movement of the recorded run's last iteration, or None (not on a robot)."""
    from pi2_analysis import load_run

    run = load_run(recording)
    return run.executed_trajectory(int(run.iterations[-1])) if len(run.iterations) else None


if __name__ == "__main__":
    sys.exit(main())

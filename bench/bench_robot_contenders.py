#!/usr/bin/env python3
"""The few-rollout contenders on the simulated arm, side by side: plain pycma (``cma-es``), lq-CMA-ES
(``lq-cma-es``, K = 3), the former robot preset (PI^BB-CMA, K = 20, c = 0.3, h = 30) and
``--preset robot`` (the same with ``trajectory_model``), each through ROS 2 with run_pipeline.py
``--robot sim`` (one arm, as fast as it can, seed 1), its costs measured on the arm.

- discrete_2d (2 joints): the rollouts and the robot time until the measured cost of the mean is
  within 1 % of the best measured cost of robot.json's K = 100 run (as ``bench_robot.py
  --preset-only``), within ``--rollouts-2d`` rollouts;
- reach_around_7d (the 7-joint arm, config/reach_around_7d.yaml; no J*): the measured cost after
  ``--rollouts-7d`` rollouts, and the rollouts and robot time until within 1 % of the best measured
  cost any contender reached here.

Robot time: the robot executor's, on the simulated arm's clock (reset + movement of every rollout).
``--joint-state-noise S``: the arm publishes its joint positions with Gaussian noise of S rad
(sim_arm's ``joint_state_noise``, seeded), so the costs are measured from noisy joint states.

    nice -n 10 .venv/bin/python bench/bench_robot_contenders.py [--rollouts-2d 2000] [--rollouts-7d 400]
    nice -n 10 .venv/bin/python bench/bench_robot_contenders.py --joint-state-noise 0.001 --tasks discrete_2d

Writes bench/results/robot_contenders.{json,md} (with noise: robot_contenders_noise.{json,md}).  It
measures; it asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
from bench_common import FORMER_PRESET  # noqa: E402

from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.presets import PRESETS  # noqa: E402

TASKS = {"discrete_2d": "discrete_2d", "reach_around_7d": str(ROOT / "config" / "reach_around_7d.yaml")}


def contenders(n_params: int) -> dict[str, list[str]]:
    """name → run_pipeline.py arguments."""
    pycma_k = 4 + int(3 * np.log(n_params)) + 1  # pycma's default population + the mean
    former = [a for k, v in FORMER_PRESET.items() for a in ("-p", f"{k}:={v:g}")]
    return {
        f"cma-es (K={pycma_k})": ["--variant", "cma-es", "-p", f"n_rollouts:={pycma_k}"],
        "lq-cma-es K=3": ["--variant", "lq-cma-es", "-p", "n_rollouts:=3"],
        "former preset (PI^BB-CMA K=20, c=0.3, h=30)": ["--variant", "pibb-cma", *former],
        "--preset robot (former + trajectory_model)": ["--variant", "pibb-cma", "--preset", "robot"],
    }


def _k(args: list[str]) -> int:
    for a in args:
        if a.startswith("n_rollouts:="):
            return int(a.split(":=")[1])
    return PRESETS["robot"]["n_rollouts"]


def run(task: str, args: list[str], rollouts: int, noise: float = 0.0) -> dict:
    k = _k(args)
    updates = max(1, (rollouts - 1) // k)
    with tempfile.TemporaryDirectory() as tmp:
        res = Path(tmp) / "r.json"
        t0 = time.monotonic()
        cmd = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), "--task", task, "--robot", "sim"]
        cmd += ["--updates", str(updates), "--seed", "1", "--no-record", "--publish-trajectories", "none"]
        if noise:
            cmd += ["--sim-param", f"joint_state_noise:={noise:g}", "--sim-param", "noise_seed:=1"]
        p = subprocess.run([*cmd, *args, "--result", str(res)], capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(p.stdout[-3000:] + p.stderr[-3000:])
        r = json.loads(res.read_text())["runs"][0]
    return {
        "K": k,
        "updates": updates,
        "costs": r["costs"],
        "cumulative_robot_time": r["cumulative_robot_time"],
        "wall_s": time.monotonic() - t0,
    }


def _within(costs, target):
    return next((u for u, c in enumerate(costs) if c <= target), None)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rollouts-2d", type=int, default=2000)
    ap.add_argument("--rollouts-7d", type=int, default=400)
    ap.add_argument("--joint-state-noise", type=float, default=0.0, help="rad, on the published joint positions")
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    name = "robot_contenders_noise" if args.joint_state_noise else "robot_contenders"
    load_before = os.getloadavg()
    recorded = json.loads((args.out / "robot.json").read_text())["learned"]
    budgets = {"discrete_2d": args.rollouts_2d, "reach_around_7d": args.rollouts_7d}
    n_params = {"discrete_2d": 20, "reach_around_7d": 70}
    runs: dict[str, dict[str, dict]] = {}
    for task in args.tasks:
        for who, cargs in contenders(n_params[task]).items():
            r = run(TASKS[task], cargs, budgets[task], args.joint_state_noise)
            runs.setdefault(task, {})[who] = r
            print(f"{task} {who}: {r['costs'][0]:.4g} -> {r['costs'][-1]:.4g}, {r['wall_s']:.0f} s", flush=True)
    targets = {"discrete_2d": 1.01 * min(recorded["costs"])}
    if "reach_around_7d" in runs:
        targets["reach_around_7d"] = 1.01 * min(min(r["costs"]) for r in runs["reach_around_7d"].values())
    rows = []
    for task, by_name in runs.items():
        for who, r in by_name.items():
            u = _within(r["costs"], targets[task])
            rows.append(
                {
                    "task": task,
                    "contender": who,
                    "K": r["K"],
                    "rollouts_run": r["updates"] * r["K"] + 1,
                    "rollouts_to_target": None if u is None else u * r["K"] + 1,
                    "robot_s_to_target": None if u is None else r["cumulative_robot_time"][u],
                    "final_cost": r["costs"][-1],
                    "robot_s": r["cumulative_robot_time"][-1],
                    "wall_s": r["wall_s"],
                }
            )
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    head = f"{machine_line()}; load average before {load[:3]}, after {load[3:]}"
    (args.out / f"{name}.json").write_text(
        json.dumps({"machine": head, "targets": targets, "rows": rows, "runs": runs}, indent=1)
    )

    def f(x, spec):
        return "-" if x is None else format(x, spec)

    md = [
        "# bench_robot_contenders",
        "",
        head,
        "",
        "One simulated arm, as fast as it can, seed 1, costs measured on the arm"
        + (
            f", its joint positions published with noise of {args.joint_state_noise:g} rad. "
            if args.joint_state_noise
            else ". "
        )
        + "Target: discrete_2d within 1 % of the best measured cost of robot.json's noise-free K = 100 run "
        f"(≤ {targets['discrete_2d']:.6g}); reach_around_7d within 1 % of the best measured cost any contender "
        "reached here. Robot time: the robot executor's, on the arm's clock (reset + movement of every rollout).",
        "",
        "| task | contender | K | rollouts run | rollouts to target | robot time to target | final measured cost | "
        "wall time (s) |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r['task']} | {r['contender']} | {r['K']} | {r['rollouts_run']:,} | "
            f"{f(r['rollouts_to_target'], ',')} | "
            f"{f(r['robot_s_to_target'] and r['robot_s_to_target'] / 60, '.1f')} min | {r['final_cost']:.5g} | "
            f"{r['wall_s']:.0f} |"
        )
    (args.out / f"{name}.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())

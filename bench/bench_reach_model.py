#!/usr/bin/env python3
"""``--preset robot`` (with ``trajectory_model``) against the former preset (without it) on the
workspace reach tasks, whose costs are of the hand's pose through the arm's kinematics: in process
(the kinematic cost of the DMP), seeds 1–3, the noiseless cost of the mean after 20, 30 and 80
updates of K = 20, and the ratio preset / former preset.

    nice -n 10 .venv/bin/python bench/bench_reach_model.py [--updates 20 30 80] [--seeds 1 2 3]

Writes bench/results/reach_model.{md,json}.  It measures; it asserts nothing.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from bench_common import FORMER_PRESET  # noqa: E402

from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.learning_run import LearningRun  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.presets import PRESETS  # noqa: E402
from pi2_learner.variants import task_file_options  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("reach_around_2d", "reach_pose_6d", "reach_around_7d")
CONFIGS = {
    "former preset": dict(FORMER_PRESET),
    "--preset robot": dict(PRESETS["robot"]),
}


def costs(task_name: str, options: dict, seed: int, updates: int) -> list[float]:
    path = ROOT / "config" / f"{task_name}.yaml"
    task = load_task(path)
    opts = {**task_file_options(path, "pibb-cma"), **options, "seed": seed}
    run = LearningRun(task, "pibb-cma", updates=updates, options=opts)
    while not run.done:
        run.tell(task.evaluate(run.next_samples())[1])
    return run.costs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, nargs="+", default=[20, 30, 80])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    t0, load_before = time.perf_counter(), os.getloadavg()
    runs = {}
    for t in TASKS:
        for name, options in CONFIGS.items():
            for s in args.seeds:
                for u in args.updates:  # a run of u updates ends with its own final evaluation
                    runs[f"{t}|{name}|{s}|{u}"] = costs(t, options, s, u)[-1]
    head = (
        f"{machine_line()}; OPENBLAS_NUM_THREADS=1; load average before {[round(x, 2) for x in load_before]}, "
        f"after {[round(x, 2) for x in os.getloadavg()]}; wall time {time.perf_counter() - t0:.0f} s"
    )
    md = [
        "# bench_reach_model",
        "",
        head,
        "",
        "In process, PI^BB-CMA K = 20, c = 0.3, h = 30, each task file's λ_init; the noiseless cost of the mean at the "
        "run's end; ratio: --preset robot (with trajectory_model) / the former preset (without), per seed.",
        "",
        "| task | updates | former preset (median) | --preset robot (median) | ratio per seed | median ratio |",
        "|---|---:|---:|---:|---|---:|",
    ]
    for t in TASKS:
        for u in args.updates:
            old = [runs[f"{t}|former preset|{s}|{u}"] for s in args.seeds]
            new = [runs[f"{t}|--preset robot|{s}|{u}"] for s in args.seeds]
            ratios = [n / o for n, o in zip(new, old)]
            md.append(
                f"| {t} | {u} | {statistics.median(old):.4g} | {statistics.median(new):.4g} | "
                f"{' '.join(f'{r:.3f}' for r in ratios)} | {statistics.median(ratios):.3f} |"
            )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "reach_model.json").write_text(json.dumps({"header": head, "final_costs": runs}, indent=1))
    (args.out / "reach_model.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()

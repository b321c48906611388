#!/usr/bin/env python3
"""PI²'s time weights: the basis reading the code uses against the raw-kernel reading.

    .venv/bin/python bench/bench_pi2_time_weights.py            # pi2 and pi2-cma, 4 tasks, seed 1, 1000 updates

PI² averages the per-step updates δθ_i over time with weights (N − i)·w_{d,i} (Theodorou et al. 2010).
``pi2_learner.pi2`` takes w_{d,i} = |g_{i,j,d}|, the coefficient of θ_{j,d} in the forcing at step i
(normalised kernels, phase-gated for a discrete DMP); the other reading is the raw Gaussian (von Mises)
activation ψ_{d,i}.  Both runs of a pair share seed and samples up to the first update; the table gives
c_U/J* and the first update within 5 % of J*.  Writes bench/results/pi2_time_weights.{md,json}.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"

import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.discrete_dmp import DiscreteDmp  # noqa: E402
from dmp_executor.optimum import exact_optimum  # noqa: E402
from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.convergence import first_within  # noqa: E402
from pi2_learner.experiment import learner_for_task  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TASKS = ["discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d"]


def raw_kernels(dmp) -> np.ndarray:
    """ψ_{d,i} (N, D), unnormalised, at the sample times."""
    phase = dmp.phase(dmp.times)[:, None]
    if isinstance(dmp, DiscreteDmp):
        return np.exp(-dmp.widths * (phase - dmp.centers) ** 2)
    return np.exp(dmp.width * (np.cos(phase - dmp.centers) - 1.0))


def _run(job):
    task_name, variant, reading, updates, seed = job
    task = load_task(ROOT / "config" / f"{task_name}.yaml")
    opt = exact_optimum(task).cost
    learner = learner_for_task(task, variant, lambda_init=100.0, seed=seed)
    if reading == "kernel":
        tw = np.arange(task.n_steps, 0, -1, dtype=float)[:, None, None] * raw_kernels(task.dmp)[:, None, :]
        tw = np.broadcast_to(tw, learner._time_weights.shape)
        learner._time_weights = tw / tw.sum(axis=0)
    costs = []
    t0 = time.perf_counter()
    for _ in range(updates):
        s = learner.ask()
        _, c = task.evaluate(s)
        costs.append(float(c[0].sum()))
        learner.tell(s, c)
    costs.append(float(task.evaluate(learner.mean[None])[1].sum()))
    return {
        "task": task_name,
        "variant": variant,
        "reading": reading,
        "final_over_optimum": costs[-1] / opt,
        "within_5pct_at": first_within(costs, opt, 0.05),
        "time": time.perf_counter() - t0,
    }


def main() -> None:
    updates, seed = 1000, 1
    jobs = [(t, v, r, updates, seed) for t in TASKS for v in ("pi2", "pi2-cma") for r in ("basis", "kernel")]
    t0 = time.perf_counter()
    with mp.Pool(2) as pool:
        rows = pool.map(_run, jobs, chunksize=1)
    head = (
        f"{machine_line()}; {updates} updates, K = 100, λ_init = 100, seed {seed}; "
        f"wall {time.perf_counter() - t0:.0f} s."
    )
    lines = [
        "# PI² time weights: (N − i)·|g| (the code) against (N − i)·ψ (raw kernels)",
        "",
        head,
        "",
        "Cells: c_U/J* (first update within 5 % of J*, '-' never).",
        "",
        "| task | pi2, |g| | pi2, ψ | pi2-cma, |g| | pi2-cma, ψ |",
        "|---|---:|---:|---:|---:|",
    ]
    for t in TASKS:
        cell = {(x["variant"], x["reading"]): x for x in rows if x["task"] == t}
        lines.append(
            f"| {t} | "
            + " | ".join(
                f"{cell[(v, r)]['final_over_optimum']:.4f} ({cell[(v, r)]['within_5pct_at'] or '-'})"
                for v in ("pi2", "pi2-cma")
                for r in ("basis", "kernel")
            )
            + " |"
        )
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "pi2_time_weights.md").write_text("\n".join(lines) + "\n")
    (out / "pi2_time_weights.json").write_text(json.dumps({"header": head, "runs": rows}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""How a run scales: executors standing in for slow robots, and K, N, J, D.

(1) Executors.  Every executor waits ``latency`` seconds per rollout (the executor parameter that
stands in for a robot or a simulator) and pulls its work from the coordinator, so n equal
executors should finish an iteration close to n times faster, and executors of unequal speed
should share it in proportion to their speed.  Measured through the ROS 2 pipeline
(scripts/run_pipeline.py, pibb-cma on discrete_3d, K = 100): learning wall time for 1, 2 and 4
equal executors and for a mixed pair (one 5x faster), the speed-up against 1 executor in the same
bench run, the ideal (K / Σ speeds per iteration), and the rollouts each executor was handed
(the coordinator's closing log line).
(2) Problem size, in one process: one iteration (integration + costs of K rollouts, and a
pibb-cma update) against K, N, J and D, as ratios against the paper's K=100, N=100, J=3, D=10.

    .venv/bin/python bench/bench_scaling.py [--latency 0.05] [--updates 6]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.task import Task  # noqa: E402
from pi2_learner.experiment import learner_for_task  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def executors(configs: list[list[float]], updates: int) -> list[dict]:
    """One pipeline run per configuration (a latency per executor)."""
    rows = []
    for lat, domain in zip(configs, range(171, 171 + len(configs))):
        res = Path(tempfile.mkdtemp()) / "r.json"
        cmd = [
            sys.executable,
            str(ROOT / "scripts" / "run_pipeline.py"),
            "--task",
            "discrete_3d",
            "--updates",
            str(updates),
            "--executors",
            str(len(lat)),
            "--no-record",
            "--domain-id",
            str(domain),
            "--publish-trajectories",
            "none",
            "--result",
            str(res),
        ]
        for i, latency in enumerate(lat):
            cmd += ["--executor-param", f"{i}:latency:={latency}"]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        total = time.perf_counter() - t0
        if p.returncode != 0:
            raise SystemExit(p.stdout[-2000:] + p.stderr)
        run = json.loads(res.read_text())["runs"][0]
        handed = re.search(r"rollouts handed out: (.*)", p.stdout + p.stderr)
        shares = dict(re.findall(r"(executor(?:_\d+)?)-\w+ (\d+)", handed.group(1))) if handed else {}
        ideal = (100 * updates + 1) / sum(1 / x for x in lat)
        rows.append(
            {
                "latencies": lat,
                "learning_s": run["wall_time"],
                "command_s": total,
                "ideal_s": ideal,
                "shares": {k: int(v) for k, v in sorted(shares.items())},
                "costs": run["costs"],
            }
        )
    base = rows[0]["learning_s"]
    for r in rows:
        r["speedup"] = base / r["learning_s"]
        r["same_costs_as_1"] = r["costs"] == rows[0]["costs"]
    return rows


def _task(J: int, D: int, N: int) -> Task:
    return Task.from_params(
        {
            "kind": "discrete",
            "start": [0.0] * J,
            "goal": list(np.linspace(0.5, 1.0, J)),
            "via_point": list(np.linspace(0.2, 0.7, J)),
            "via_time": 0.3,
            "n_kernels": D,
            "n_steps": N,
        }
    )


def one_iteration(K: int, N: int, J: int, D: int, repeats: int = 30) -> float:
    task = _task(J, D, N)
    learner = learner_for_task(task, "pibb-cma", n_rollouts=K, lambda_init=100.0, seed=1)
    learner.tell(*(lambda s: (s, task.evaluate(s)[1]))(learner.ask()))  # warm up (caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = learner.ask()
        _, c = task.evaluate(s)
        learner.tell(s, c)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--latency", type=float, default=0.05, help="seconds per rollout in every executor")
    ap.add_argument("--updates", type=int, default=6)
    ap.add_argument("--executors", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    L = args.latency
    configs = [[L] * n for n in args.executors] + [[L / 5, L]]
    ex = executors(configs, args.updates)
    base = dict(K=100, N=100, J=3, D=10)
    t_base = one_iteration(**base)
    sizes = []
    for name, values in (
        ("K", [25, 50, 100, 200, 400]),
        ("N", [50, 100, 200, 400]),
        ("J", [1, 3, 6, 12]),
        ("D", [5, 10, 20, 40]),
    ):
        for v in values:
            p = dict(base, **{name: v})
            t = t_base if p == base else one_iteration(**p)
            sizes.append({"vary": name, **p, "ms": t * 1e3, "ratio": t / t_base})

    def names(r):
        return " + ".join(f"{x * 1e3:g} ms" for x in r["latencies"])

    lines = [
        "# Scaling bench",
        "",
        machine_line() + ".",
        "",
        f"## Executors pulling work (pibb-cma, discrete_3d, K = 100, {args.updates} updates + the final "
        "evaluation, through ROS 2)",
        "",
        "| executors (latency per rollout) | learning (s) | ideal (s) | whole command (s) | rollouts/s "
        "| speed-up vs 1 | rollouts handed to each |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    lines += [
        f"| {names(r)} | {r['learning_s']:.2f} | {r['ideal_s']:.2f} | {r['command_s']:.2f} | "
        f"{(100 * args.updates + 1) / r['learning_s']:.1f} | "
        f"{r['speedup']:.2f}× | {' / '.join(map(str, r['shares'].values()))} |"
        for r in ex
    ]
    lines += [
        "",
        "Costs bit-identical to the 1-executor run: "
        + ", ".join(f"{names(r)}: {'yes' if r['same_costs_as_1'] else 'NO'}" for r in ex),
    ]
    for r in ex:
        r.pop("costs")
    lines += [
        "",
        "Ideal: the rollouts (K per iteration, one in the final one) divided by the executors' summed "
        "speed (1 / latency). A fixed half-and-half partition of the mixed pair would take "
        f"{(50 * args.updates) * L + L:.1f} s (the slow executor's half).",
        "",
        "## One iteration in one process (integration + costs of K rollouts, one pibb-cma update)",
        "",
        f"Baseline K=100, N=100, J=3, D=10: {t_base * 1e3:.2f} ms.",
        "",
        "| vary | K | N | J | D | ms | vs baseline |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {r['vary']} | {r['K']} | {r['N']} | {r['J']} | {r['D']} | {r['ms']:.2f} | {r['ratio']:.2f}× |"
        for r in sizes
    ]
    text = "\n".join(lines) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.md").write_text(text)
    (args.out / "scaling.json").write_text(
        json.dumps({"executors": ex, "sizes": sizes, "latency": args.latency}, indent=1)
    )
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

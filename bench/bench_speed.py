#!/usr/bin/env python3
"""Speed bench, in one process: rollout integration and whole 1000-update runs on discrete 3-D.

    .venv/bin/python bench/bench_speed.py
    .venv/bin/python bench/bench_speed.py --calls 500 --updates 200 --variants pibb-cma cma-es   # quick

(1) Integration of one iteration's K = 100 rollouts × J = 3 DOF × N = 100 steps (θ of shape (100, 30)):
    the affine fast path ``task.dmp.rollouts``, ``task.evaluate`` (fast path + eq. 1 costs), and as the
    in-process baseline the step-by-step RK4 reference ``task.dmp.integrate`` on the same batch; the
    same for pi2's per-step θ of shape (100, 100, 30).  Every call is timed on its own; the figure is the
    median over the calls, and each block is repeated 3 times (median of the 3 medians).
(2) ``pi2_learner.experiment.run_experiment`` (with_optimum=False) for U = 1000 updates per variant on
    discrete 3-D; wall time of the whole call, 3 repetitions interleaved across variants (so background
    load hits all variants alike), median.  pibb-cma is compared with cma-es measured in the same run.

Writes bench/results/speed.md and bench/results/speed.json.  Targets (fast path ≤ 0.2 ms, 1000 pibb-cma
updates ≤ 1 s) are reported, never asserted: absolute times depend on the machine and its load, so
read the ratios against the in-process baselines first.
"""

from __future__ import annotations

import os

# Single-threaded BLAS, set before numpy is imported: the products here are small, BLAS threads only cost.
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.task import load_task, read_params_file  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.variants import VARIANTS  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
TASK = ROOT / "config" / "discrete_3d.yaml"
ALL_VARIANTS = ["pibb-cma", "cma-es", "pibb", "pi2-cma", "pi2"]
TARGET_FAST_MS = 0.2
TARGET_RUN_S = 1.0


def blas_info() -> str:
    """threadpoolctl's view of the BLAS if it is importable, else a short extract of np.show_config."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        pass
    else:
        pools = threadpool_info()
        return (
            "threadpoolctl: "
            + "; ".join(
                f"{p.get('internal_api')} {p.get('version')} threads={p.get('num_threads')} "
                f"({p.get('threading_layer', '?')}, {p.get('architecture', '?')})"
                for p in pools
            )
            if pools
            else "threadpoolctl: no BLAS/OpenMP pool loaded"
        )
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg.get("Build Dependencies", {}).get("blas", {})
        simd = cfg.get("SIMD Extensions", {}).get("found", [])
        return (
            f"threadpoolctl not importable; numpy BLAS: {blas.get('name')} {blas.get('version')} "
            f"({blas.get('openblas configuration', '').strip() or 'no config string'}); "
            f"SIMD found: {', '.join(simd) if simd else '?'}"
        )
    except Exception:  # older numpy: show_config only prints
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            np.show_config()
        lines = [ln.strip() for ln in buf.getvalue().splitlines() if "blas" in ln.lower()]
        return "threadpoolctl not importable; numpy show_config: " + " | ".join(lines[:6])


def per_call(fn, arg, calls: int) -> np.ndarray:
    """Wall time of each of ``calls`` calls, in seconds."""
    out = np.empty(calls)
    pc = time.perf_counter
    for i in range(calls):
        t0 = pc()
        fn(arg)
        out[i] = pc() - t0
    return out


def timed_block(fn, arg, calls: int, repeats: int) -> dict:
    """``repeats`` blocks of ``calls`` timed calls: the median of each block, and their median."""
    fn(arg)  # warm-up (cached responses, first-touch allocations)
    meds, p10, p90 = [], [], []
    for _ in range(repeats):
        t = per_call(fn, arg, calls)
        meds.append(float(np.median(t)))
        p10.append(float(np.percentile(t, 10)))
        p90.append(float(np.percentile(t, 90)))
    return {
        "calls_per_repeat": calls,
        "repeats": repeats,
        "median_s": float(np.median(meds)),
        "repeat_medians_s": meds,
        "p10_s": float(np.median(p10)),
        "p90_s": float(np.median(p90)),
    }


def integration_bench(task, calls: int, ref_calls: int, step_calls: int, repeats: int) -> dict:
    dmp = task.dmp
    rng = np.random.default_rng(0)
    lam = float(read_params_file(TASK).get("lambda_init", 100.0))
    theta = rng.normal(0.0, np.sqrt(lam), (100, dmp.n_params))  # one iteration's K samples at λ_init
    theta_step = rng.normal(0.0, np.sqrt(lam), (100, dmp.n_steps, dmp.n_params))
    res = {"shape_constant": list(theta.shape), "shape_per_step": list(theta_step.shape)}
    # agreement of the fast path with the reference (not a bench figure, a sanity check)
    for key, th in (("constant", theta), ("per_step", theta_step)):
        a, b = dmp.rollouts(th), dmp.integrate(th)
        res[f"max_abs_diff_{key}"] = {
            f: float(np.max(np.abs(getattr(a, f) - getattr(b, f))))
            for f in ("positions", "velocities", "accelerations")
        }
    res["fast"] = timed_block(dmp.rollouts, theta, calls, repeats)
    res["evaluate"] = timed_block(task.evaluate, theta, calls, repeats)
    res["reference"] = timed_block(dmp.integrate, theta, ref_calls, repeats)
    res["fast_per_step"] = timed_block(dmp.rollouts, theta_step, step_calls, repeats)
    res["evaluate_per_step"] = timed_block(task.evaluate, theta_step, step_calls, repeats)
    res["reference_per_step"] = timed_block(dmp.integrate, theta_step, ref_calls, repeats)
    res["ratio_fast_over_reference"] = res["fast"]["median_s"] / res["reference"]["median_s"]
    res["ratio_fast_over_reference_per_step"] = res["fast_per_step"]["median_s"] / res["reference_per_step"]["median_s"]
    return res


def run_bench(task, variants: list[str], updates: int, repeats: int, progress=print) -> dict:
    lam = float(read_params_file(TASK).get("lambda_init", 100.0))
    times: dict[str, list[float]] = {v: [] for v in variants}
    loops: dict[str, list[float]] = {v: [] for v in variants}
    finals: dict[str, float] = {}
    for v in variants:  # warm-up: imports (pycma), cached basis / step responses
        run_experiment(task, v, seed=1, updates=2, lambda_init=lam, with_optimum=False)
    for rep in range(repeats):
        for v in variants:
            t0 = time.perf_counter()
            r = run_experiment(task, v, seed=1, updates=updates, lambda_init=lam, with_optimum=False)
            times[v].append(time.perf_counter() - t0)
            loops[v].append(r.wall_time)
            finals[v] = r.costs[-1]
            progress(f"  repeat {rep + 1}/{repeats} {v:9} {times[v][-1]:7.3f} s", flush=True)
    out = {
        v: {
            "wall_s": times[v],
            "median_s": float(np.median(times[v])),
            "loop_median_s": float(np.median(loops[v])),
            "per_update_ms": 1e3 * float(np.median(times[v])) / updates,
            "final_cost": finals[v],
        }
        for v in variants
    }
    return {"updates": updates, "repeats": repeats, "seed": 1, "lambda_init": lam, "variants": out}


def _ms(s: float) -> str:
    return f"{1e3 * s:.3f}"


def markdown(res: dict) -> str:
    m, ig, rb = res["meta"], res.get("integration"), res.get("runs")
    out = [
        "# Speed bench (discrete 3-D, one process)",
        "",
        machine_line() + ".",
        "",
        f"OPENBLAS_NUM_THREADS={m['openblas_num_threads']} (also OMP/MKL = 1, set before numpy was imported). "
        f"{m['blas']}.",
        "",
        f"numpy {m['numpy']}, Python {m['python']}, {m['machine']}, os.cpu_count() = {m['cpu_count']}; "
        f"load average before/after {m['loadavg_start']} / {m['loadavg_end']}; "
        f"bench wall time {m['total_wall_time']:.1f} s.",
        "",
    ]
    if ig:
        f, e, r = ig["fast"], ig["evaluate"], ig["reference"]
        fs, es, rs = ig["fast_per_step"], ig["evaluate_per_step"], ig["reference_per_step"]
        out += [
            "## (1) One iteration's integration: K = 100 rollouts × 3 DOF × N = 100",
            "",
            f"Median per call (ms); each row: {f['repeats']} blocks of n timed calls, median of the block "
            "medians; p10/p90 within a block (median over blocks). vs reference: this median divided by "
            "the RK4 reference's median for the same θ shape (smaller is faster).",
            "",
            f"| θ | call | n calls × {f['repeats']} | median (ms) | p10 (ms) | p90 (ms) | vs reference |",
            "|---|---|---:|---:|---:|---:|---:|",
        ]
        for label, row, ref in (
            ("(100, 30)", ("dmp.rollouts (fast path)", f), r),
            ("(100, 30)", ("task.evaluate (fast path + costs)", e), r),
            ("(100, 30)", ("dmp.integrate (RK4 reference)", r), r),
            ("(100, 100, 30)", ("dmp.rollouts (fast path)", fs), rs),
            ("(100, 100, 30)", ("task.evaluate (fast path + costs)", es), rs),
            ("(100, 100, 30)", ("dmp.integrate (RK4 reference)", rs), rs),
        ):
            name, t = row
            out.append(
                f"| {label} | {name} | {t['calls_per_repeat']} | {_ms(t['median_s'])} | "
                f"{_ms(t['p10_s'])} | {_ms(t['p90_s'])} | {t['median_s'] / ref['median_s']:.4f} |"
            )
        met = "met" if f["median_s"] <= TARGET_FAST_MS * 1e-3 else "NOT met"
        out += [
            "",
            f"Target fast path ≤ {TARGET_FAST_MS} ms for θ (100, 30): {_ms(f['median_s'])} ms, {met} "
            f"(fast/reference = {ig['ratio_fast_over_reference']:.4f}, i.e. "
            f"{1 / ig['ratio_fast_over_reference']:.0f}× faster). Per-step θ: fast/reference = "
            f"{ig['ratio_fast_over_reference_per_step']:.3f} "
            f"({1 / ig['ratio_fast_over_reference_per_step']:.1f}× faster).",
            "",
            "Fast path vs reference, max |difference| (θ (100, 30) / (100, 100, 30)): "
            + ", ".join(
                f"{k} {ig['max_abs_diff_constant'][k]:.1e} / {ig['max_abs_diff_per_step'][k]:.1e}"
                for k in ("positions", "velocities", "accelerations")
            )
            + ".",
            "",
        ]
    if rb:
        vs = rb["variants"]
        out += [
            f"## (2) {rb['updates']} updates on discrete 3-D (run_experiment, with_optimum=False, seed "
            f"{rb['seed']}, K = 100, λ_init = {rb['lambda_init']:g})",
            "",
            f"Wall time of the whole call; {rb['repeats']} repetitions interleaved across variants, median.",
            "",
        ]
        base = vs.get("cma-es")
        out += ["| variant | median (s) | runs (s) | ms / update | vs cma-es |", "|---|---:|---:|---:|---:|"]
        for v, t in vs.items():
            ratio = f"{t['median_s'] / base['median_s']:.3f}" if base else "-"
            out.append(
                f"| {v} | {t['median_s']:.3f} | {' '.join(f'{x:.3f}' for x in t['wall_s'])} | "
                f"{t['per_update_ms']:.3f} | {ratio} |"
            )
        out.append("")
        p = vs.get("pibb-cma")
        if p:
            met = "met" if p["median_s"] <= TARGET_RUN_S else "NOT met"
            if rb["updates"] != 1000:
                met = "(the target is for 1000 updates)"
            line = (
                f"Target 1000 pibb-cma updates ≤ {TARGET_RUN_S:g} s: {rb['updates']} took {p['median_s']:.3f} s, {met}"
            )
            if base:
                line += f"; pibb-cma / cma-es = {p['median_s'] / base['median_s']:.3f}"
            if ig:
                share = rb["updates"] * ig["evaluate"]["median_s"] / p["median_s"]
                line += (
                    f"; task.evaluate accounts for ≈ {100 * share:.0f} % of it "
                    f"({rb['updates']} × {_ms(ig['evaluate']['median_s'])} ms)"
                )
            out += [line + ".", ""]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000, help="timed fast-path calls per repeat (θ (100, 30))")
    ap.add_argument("--ref-calls", type=int, default=20, help="timed RK4 reference calls per repeat")
    ap.add_argument("--step-calls", type=int, default=100, help="timed per-step fast-path calls per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument(
        "--variants",
        nargs="+",
        default=ALL_VARIANTS,
        choices=list(VARIANTS),
        help="variants for (2); cma-es is the baseline of the ratios",
    )
    ap.add_argument("--skip-integration", action="store_true")
    ap.add_argument("--skip-runs", action="store_true")
    ap.add_argument("--out", type=Path, default=RESULTS, help="directory for speed.md and speed.json")
    args = ap.parse_args(argv)

    info = blas_info()
    print(f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']} (set before importing numpy)")
    print(info, flush=True)
    load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    t_start = time.perf_counter()
    task = load_task(TASK)
    res: dict = {}
    if not args.skip_integration:
        print("(1) integration ...", flush=True)
        res["integration"] = integration_bench(task, args.calls, args.ref_calls, args.step_calls, args.repeats)
    if not args.skip_runs:
        print(f"(2) {args.updates} updates per variant, {args.repeats} repeats ...", flush=True)
        res["runs"] = run_bench(task, args.variants, args.updates, args.repeats)
    res["meta"] = {
        "openblas_num_threads": os.environ["OPENBLAS_NUM_THREADS"],
        "blas": info,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "loadavg_start": load0,
        "loadavg_end": " ".join(f"{x:.2f}" for x in os.getloadavg()),
        "total_wall_time": time.perf_counter() - t_start,
        "task": TASK.name,
    }
    md = markdown(res)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "speed.md").write_text(md)
    (args.out / "speed.json").write_text(json.dumps(res, indent=1))
    print("\n" + md)
    print(json.dumps(res, indent=1))
    print(f"wrote {args.out / 'speed.md'} and {args.out / 'speed.json'}")
    print(f"total wall time {res['meta']['total_wall_time']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Pipeline bench: a full learning run through separate ROS 2 processes, against the in-process runner.

    .venv/bin/python bench/bench_pipeline.py                       # about 3 to 4 min on 2 cores
    .venv/bin/python bench/bench_pipeline.py --updates 100 --repeats 1 --extra-executors 0   # quick

The issue: "A full 1000-update, K = 100 run on discrete 3-D through separate processes, every rollout's
trajectory published: wall time, and the ratio against the in-process runner measured in the same bench
run.  Target: <= 30 s on this 2-core machine."

Measured, each ``--repeats`` times (default 3), repetitions interleaved across the configurations so
that background load hits them all alike; the tables give medians:

* ``scripts/run_pipeline.py --task discrete_3d --updates 1000 --publish-trajectories all`` as a
  subprocess, once with ``--no-record`` and once with the default recording (``--record`` to a file in a
  temporary directory: the recorder's default topics, not the rollout trajectories).  Two figures:
  *learning*, the result JSON's ``wall_time`` (the learner's clock from the first ``rollouts`` message to
  the last update's costs), and *command*, process start to exit (node start-up, discovery, recorder
  finalisation and shutdown included).
* for information, the same without recording and with ``--executors 2`` (``--extra-executors``).
* the in-process runner, ``pi2_learner.experiment.run_experiment`` on the same task, variant pibb-cma,
  seed 1, with the task file's learner parameters (``pi2_learner.variants.learner_settings``) and
  ``with_optimum=False``: its ``wall_time`` (first ``ask`` to the final evaluation, the same span as the
  pipeline's learning figure) and the whole call.

Ratios are pipeline / in-process ``wall_time`` (so > 1 means the pipeline is slower).  Every pipeline run's
costs, exploration and final θ are compared with the in-process run's with ``==`` (bit for bit).

Every child gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` of its own, taken
in turn from ``--domain-ids`` (default 151-165).  Writes bench/results/pipeline.md and pipeline.json,
prints the tables; asserts nothing.
"""

from __future__ import annotations

import os

# Single-threaded BLAS, set before numpy is imported (here and, through the environment, in the nodes).
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.variants import task_file_options  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
RUN_PIPELINE = ROOT / "scripts" / "run_pipeline.py"
TARGET_S = 30.0
VARIANT, SEED = "pibb-cma", 1


def domain_range(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    ids = list(range(int(lo), int(hi or lo) + 1))
    if not ids or ids[0] < 1 or ids[-1] > 232:
        raise argparse.ArgumentTypeError(f"domain ids must lie in 1..232; got {text!r}")
    return ids


def child_env(domain_id: int) -> dict[str, str]:
    """The parent's environment whole (the ROS wheels' bootstrap needs it) plus the run's isolation."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run_pipeline(cfg: dict, args, domain_id: int, workdir: Path, tag: str) -> dict:
    """One ``run_pipeline.py`` subprocess; returns its timings, result and (if any) recording size."""
    result = workdir / f"{tag}.json"
    cmd = [
        sys.executable,
        str(RUN_PIPELINE),
        "--task",
        args.task,
        "--variant",
        VARIANT,
        "--seed",
        str(SEED),
        "--updates",
        str(args.updates),
        "--publish-trajectories",
        "all",
        "--executors",
        str(cfg["executors"]),
        "--domain-id",
        str(domain_id),
        "--discovery-range",
        "LOCALHOST",
        "--result",
        str(result),
        "--progress-every",
        str(max(args.updates, 1)),
    ]
    mcap = None
    if cfg["record"]:
        mcap = workdir / f"{tag}.mcap"
        cmd += ["--record", str(mcap)]
    else:
        cmd += ["--no-record"]
    log = workdir / f"{tag}.log"
    t0 = time.perf_counter()
    with open(log, "w") as out:
        proc = subprocess.run(
            cmd,
            env=child_env(domain_id),
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            timeout=args.timeout,
        )
    command = time.perf_counter() - t0
    row = {"config": cfg["key"], "domain_id": domain_id, "returncode": proc.returncode, "command_s": command}
    if proc.returncode != 0 or not result.exists():
        row["error"] = log.read_text()[-3000:]
        return row
    run = json.loads(result.read_text())["runs"][0]
    row.update(
        learning_s=run["wall_time"],
        costs=run["costs"],
        exploration=run["exploration"],
        final_theta=run["final_theta"],
        dropped=run.get("dropped", {}),
        final_cost=run["costs"][-1],
    )
    if mcap is not None:
        row["record_bytes"] = mcap.stat().st_size
        row["record_topics"] = mcap_counts(mcap)
        mcap.unlink()  # a few MB each; the sizes are what we keep
    return row


def mcap_counts(path: Path) -> dict[str, int]:
    """Messages per topic from the file's summary (empty if it cannot be read)."""
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        channels = summary.channels
        counts = summary.statistics.channel_message_counts
        return {channels[cid].topic: int(n) for cid, n in sorted(counts.items())}
    except Exception as exc:  # informational only
        return {"(unreadable)": str(exc)}


def run_in_process(task, params: dict, updates: int) -> dict:
    t0 = time.perf_counter()
    r = run_experiment(task, VARIANT, seed=SEED, updates=updates, with_optimum=False, **params)
    call = time.perf_counter() - t0
    return {
        "config": "in_process",
        "wall_s": r.wall_time,
        "call_s": call,
        "costs": r.costs,
        "exploration": r.exploration,
        "final_theta": r.final_theta,
        "final_cost": r.costs[-1],
    }


def compare(row: dict, ref: dict) -> dict:
    """Bit-for-bit comparison of a pipeline run with the in-process run."""
    out = {}
    for key in ("costs", "exploration", "final_theta"):
        a, b = row.get(key), ref[key]
        same = a == b
        entry = {"equal": same}
        if not same and a is not None and len(a) == len(b):
            d = np.abs(np.asarray(a) - np.asarray(b))
            entry.update(first_diff=int(np.argmax(d > 0)), max_abs_diff=float(d.max()))
        elif not same:
            entry.update(length=(None if a is None else len(a), len(b)))
        out[key] = entry
    out["all_equal"] = all(v["equal"] for v in out.values())
    return out


def med(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def fmt(v, spec=".2f", none="-"):
    return none if v is None else format(v, spec)


def _arguments(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="discrete_3d")
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--extra-executors",
        type=int,
        default=2,
        help="also run without recording with this many executors, for information (0: skip)",
    )
    ap.add_argument(
        "--domain-ids",
        type=domain_range,
        default=domain_range("151-165"),
        help="ROS_DOMAIN_IDs to use in turn, one per pipeline run (default 151-165)",
    )
    ap.add_argument("--timeout", type=float, default=600.0, help="per pipeline run, seconds")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    return args


def _configs(extra_executors: int) -> list[dict]:
    """The pipeline configurations measured, each against the in-process runner."""
    configs = [
        {"key": "no_record", "label": "pipeline, --no-record", "record": False, "executors": 1},
        {"key": "record", "label": "pipeline, recording (default topics)", "record": True, "executors": 1},
    ]
    if extra_executors > 1:
        configs.append(
            {
                "key": f"no_record_x{extra_executors}",
                "label": f"pipeline, --no-record, --executors {extra_executors} (info)",
                "record": False,
                "executors": extra_executors,
            }
        )
    return configs


def _measure(args, task, params, configs) -> tuple[dict[str, list[dict]], float]:
    """Every configuration and the in-process runner, ``args.repeats`` times, interleaved: the rows of
    each, and the bench's wall time."""
    rows: dict[str, list[dict]] = {c["key"]: [] for c in configs}
    rows["in_process"] = []
    domains = iter(args.domain_ids * (1 + (args.repeats * len(configs)) // len(args.domain_ids)))
    t_bench = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_pipeline_") as tmp:
        workdir = Path(tmp)
        for rep in range(args.repeats):
            ip = run_in_process(task, params, args.updates)
            rows["in_process"].append(ip)
            print(
                f"[{rep + 1}/{args.repeats}] in-process: {ip['wall_s']:.3f} s (call {ip['call_s']:.3f} s)", flush=True
            )
            for cfg in configs:
                row = run_pipeline(cfg, args, next(domains), workdir, f"{cfg['key']}_{rep}")
                rows[cfg["key"]].append(row)
                if row["returncode"] != 0 or "learning_s" not in row:
                    print(
                        f"[{rep + 1}/{args.repeats}] {cfg['label']}: FAILED (exit {row['returncode']})\n"
                        f"{row.get('error', '')}",
                        flush=True,
                    )
                    continue
                extra = f", recording {row['record_bytes'] / 1e6:.2f} MB" if "record_bytes" in row else ""
                print(
                    f"[{rep + 1}/{args.repeats}] {cfg['label']}: learning {row['learning_s']:.2f} s, "
                    f"command {row['command_s']:.2f} s{extra} (domain {row['domain_id']})",
                    flush=True,
                )
    bench_s = time.perf_counter() - t_bench

    return rows, bench_s


def _summarise(rows, configs) -> dict:
    """Bit for bit against the first in-process run, and each configuration's medians."""
    # bit for bit: every pipeline run against the first in-process run (the in-process runs agree too)
    ref = rows["in_process"][0]
    in_process_repeatable = all(compare(r, ref)["all_equal"] for r in rows["in_process"][1:])
    checks = {key: [compare(r, ref) for r in rs if "costs" in r] for key, rs in rows.items() if key != "in_process"}
    all_equal = all(ch["all_equal"] for chs in checks.values() for ch in chs) and all(
        "costs" in r for key, rs in rows.items() for r in rs if key != "in_process"
    )

    ip_wall = med([r["wall_s"] for r in rows["in_process"]])
    ip_call = med([r["call_s"] for r in rows["in_process"]])
    summary = {
        "in_process": {"wall_s": ip_wall, "call_s": ip_call, "wall_all": [r["wall_s"] for r in rows["in_process"]]}
    }
    for cfg in configs:
        rs = rows[cfg["key"]]
        ok = [r for r in rs if "learning_s" in r]
        learn, command = med([r["learning_s"] for r in ok]), med([r["command_s"] for r in ok])
        s = {
            "label": cfg["label"],
            "executors": cfg["executors"],
            "record": cfg["record"],
            "runs_ok": len(ok),
            "runs": len(rs),
            "learning_s": learn,
            "command_s": command,
            "learning_all": [r["learning_s"] for r in ok],
            "command_all": [r["command_s"] for r in ok],
            "learning_ratio": learn / ip_wall if learn else None,
            "command_ratio": command / ip_wall if command else None,
            "startup_shutdown_s": command - learn if learn else None,
            "bit_for_bit": all(ch["all_equal"] for ch in checks[cfg["key"]]) and len(ok) == len(rs),
            "dropped": [r.get("dropped") for r in ok],
        }
        if cfg["record"] and ok:
            b = med([r["record_bytes"] for r in ok])
            s.update(
                record_bytes=b,
                record_MB=b / 1e6,
                record_MiB=b / 2**20,
                record_bytes_all=[r["record_bytes"] for r in ok],
                record_topics=ok[0]["record_topics"],
            )
        summary[cfg["key"]] = s

    return dict(
        summary=summary,
        checks=checks,
        all_equal=all_equal,
        in_process_repeatable=in_process_repeatable,
        ref=ref,
        ip_wall=ip_wall,
        ip_call=ip_call,
    )


def _markdown(
    args, task, load0, configs, bench_s, *, summary, checks, all_equal, in_process_repeatable, ref, ip_wall, ip_call
) -> str:
    """The page bench/results/pipeline.md."""
    # -- the tables ---------------------------------------------------------------------------------------
    head = (
        f"pibb-cma on {task.name}, U = {args.updates}, K = 100, seed {SEED}, every rollout's trajectory "
        f"published (`--publish-trajectories all`); medians of {args.repeats} run(s), interleaved. "
        f"{machine_line()}; load average at start {' '.join(f'{x:.2f}' for x in load0)}."
    )
    lines = [
        "# Pipeline bench: separate ROS 2 processes vs the in-process runner",
        "",
        head,
        "",
        "| configuration | learning (s) | command (s) | start-up + shutdown (s) | learning / in-process "
        "| command / in-process | ≤ 30 s (learning / command) | costs bit for bit |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- | --- |",
    ]
    for cfg in configs:
        s = summary[cfg["key"]]
        tl = "-" if s["learning_s"] is None else ("yes" if s["learning_s"] <= TARGET_S else "no")
        tc = "-" if s["command_s"] is None else ("yes" if s["command_s"] <= TARGET_S else "no")
        lines.append(
            f"| {s['label']} | {fmt(s['learning_s'])} | {fmt(s['command_s'])} | "
            f"{fmt(s['startup_shutdown_s'])} | {fmt(s['learning_ratio'], '.1f')}× | "
            f"{fmt(s['command_ratio'], '.1f')}× | {tl} / {tc} | "
            f"{'yes' if s['bit_for_bit'] else 'NO'} ({s['runs_ok']}/{s['runs']} runs) |"
        )
    lines.append(
        f"| in-process `run_experiment` | {fmt(ip_wall, '.3f')} | (call {fmt(ip_call, '.3f')}) | - | 1.0× | - "
        f"| - | reference |"
    )
    lines += [
        "",
        "*learning*: the learner's `wall_time` in the result JSON, from the first `rollouts` message to "
        "the costs of the final evaluation; *command*: `run_pipeline.py` process start to exit. Ratios are "
        "against the in-process runner's `wall_time` (first `ask` to the final evaluation) measured in "
        "the same bench run.",
    ]
    if "record" in summary and "record_bytes" in summary["record"]:
        s = summary["record"]
        topics = ", ".join(f"{k} {v}" for k, v in s["record_topics"].items())
        lines += [
            "",
            f"Recording (`--record`, default topics; rollout trajectories are not recorded without "
            f"`--record-trajectories`): {s['record_bytes']:,} bytes = {s['record_MB']:.2f} MB = "
            f"{s['record_MiB']:.2f} MiB (median; all runs: "
            f"{', '.join(f'{b:,}' for b in s['record_bytes_all'])} bytes). Messages per topic: {topics}.",
        ]
    lines += [
        "",
        f"Bit for bit: costs, exploration and final θ of every pipeline run `==` the in-process run's: "
        f"**{'yes' if all_equal else 'NO'}** (in-process repeats identical: "
        f"{'yes' if in_process_repeatable else 'NO'}). Final cost {ref['final_cost']!r}.",
        "",
        f"Bench wall time {bench_s:.0f} s; load average at the end "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} (the machine is shared: other work inflates "
        f"every figure, so read the times and ratios with the load); "
        f"Python {platform.python_version()}, {platform.machine()}.",
    ]
    if not all_equal:
        for key, chs in checks.items():
            for i, ch in enumerate(chs):
                if not ch["all_equal"]:
                    lines.append(f"- {key} run {i}: {json.dumps(ch)}")
    md = "\n".join(lines) + "\n"

    return md


def _write(
    args, task, params, load0, bench_s, md, rows, *, summary, checks, all_equal, in_process_repeatable, **_
) -> None:
    """pipeline.md and pipeline.json in ``args.out``."""
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "pipeline.md").write_text(md)
    for rs in rows.values():  # keep the JSON small: the curves are compared above, not stored
        for r in rs:
            for k in ("costs", "exploration", "final_theta"):
                r.pop(k, None)
    meta = {
        "task": task.name,
        "variant": VARIANT,
        "seed": SEED,
        "updates": args.updates,
        "n_rollouts": 100,
        "learner_params": params,
        "repeats": args.repeats,
        "target_s": TARGET_S,
        "load_average_start": load0,
        "load_average_end": os.getloadavg(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "bench_s": bench_s,
        "domain_ids": args.domain_ids,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    (args.out / "pipeline.json").write_text(
        json.dumps(
            {
                "meta": meta,
                "summary": summary,
                "bit_for_bit": {
                    "all_equal": all_equal,
                    "in_process_repeatable": in_process_repeatable,
                    "checks": checks,
                },
                "runs": rows,
            },
            indent=1,
        )
    )
    print("\n" + md)
    print(f"wrote {args.out / 'pipeline.md'} and {args.out / 'pipeline.json'}")


def main(argv=None) -> int:
    args = _arguments(argv)
    task_file = ROOT / "config" / f"{args.task}.yaml"
    task = load_task(task_file)
    params = task_file_options(task_file, "pibb-cma")
    configs = _configs(args.extra_executors)
    load0 = os.getloadavg()
    print(
        f"pipeline bench: {VARIANT} on {task.name}, U={args.updates}, K=100, seed {SEED}, learner params "
        f"{params}; {args.repeats} repeat(s); {os.cpu_count()} CPU(s); load average "
        f"{' '.join(f'{x:.2f}' for x in load0)}",
        flush=True,
    )

    rows, bench_s = _measure(args, task, params, configs)
    result = _summarise(rows, configs)
    md = _markdown(args, task, load0, configs, bench_s, **result)
    _write(args, task, params, load0, bench_s, md, rows, **result)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Step 7, ``report.md``: how it was made, the check against the in-process runner, the figures, the
table, the paper's claims (rendered from ``claims.CLAIMS``: quote, verdict, the numbers of every
case), the claims across λ_init (``sweep``), the differences from the paper and the problems."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from . import sweep as sw
from .claims import CHECKS, CLAIMS, TIE, Case, constraint_text, evaluate, plain, verdict
from .common import NAMES, PAPER_TASKS, ROOT, code, cpu_model, fmt, rel, size, upd
from .figures import shrink_png
from .measure import RISE, success

__all__ = ["write_report", "claims_section", "bench_rows", "sweep_section", "sweep_step"]


def _mark(holds: bool | None) -> str:
    return "✓" if holds else "tie" if holds is None else "✗"


def claims_section(rows: dict, tasks: list[str], results: dict[str, list[Case]]) -> list[str]:
    """Every claim: its quote, then per check the verdict and every case with its numbers, then the notes."""
    out: list[str] = []
    for claim in CLAIMS:
        out.append(f"### Claim {claim.number}\n")
        out.append(f"> {claim.quote}\n")
        for c in claim.checks:
            cases = results.get(c.key, [])
            out.append(f"*{c.name}* — {verdict(cases)}.")
            out += [f"- {x.label}: {x.evidence} — {_mark(x.holds)}" for x in cases]
            out.append("")
        if claim.notes:
            notes = claim.notes(rows, tasks, results)
            if notes:
                out += notes
                out.append("")
    return out


def summary_lines(results: dict[str, list[Case]]) -> list[str]:
    groups: dict[str, list[str]] = {"agrees": [], "partly": [], "neither": [], "does not agree": []}
    for c in CHECKS:
        if results.get(c.key):
            v = plain(verdict(results[c.key]))
            head = next(g for g in groups if v.startswith(g))
            detail = v[len(head) :].strip()
            groups[head].append(f"{c.name} {detail}" if detail else c.name)
    out = [
        "- **Reproduced**: " + ("; ".join(groups["agrees"]) or "none") + ".",
        "- **Partly**: " + ("; ".join(groups["partly"]) or "none") + ".",
    ]
    if groups["neither"]:
        out.append("- **Ties**: " + "; ".join(groups["neither"]) + ".")
    out.append("- **Not reproduced**: " + ("; ".join(groups["does not agree"]) or "none") + ".")
    return out


def bench_rows(updates: int, opt_cons: dict[str, dict[str, float]]) -> dict[int, dict[tuple[str, str], dict]]:
    """The in-process quality bench's runs per seed (only if it ran as many updates)."""
    p = ROOT / "bench" / "results" / "quality.json"
    try:
        runs = json.loads(p.read_text())["runs"]
    except (OSError, ValueError, KeyError):
        return {}
    out: dict[int, dict] = {}
    for r in (r for r in runs if r.get("updates") == updates):
        row = {k: r.get(k) for k in ("final_over_optimum", "converged_at", "within_1pct_at", "final_cost")}
        row.update(r.get("constraints") or {})
        row["success"] = success(row, opt_cons[r["task"]]) if r["task"] in opt_cons else None
        out.setdefault(r["seed"], {})[(r["task"], r["variant"])] = row
    return out


def bench_agreement(results: dict, bench: dict[int, dict]) -> list[str]:
    """The verdict of every check here and in the in-process bench, per seed."""
    seeds = sorted(bench)
    out = [
        "| check | this reproduction | " + " | ".join(f"bench seed {s}" for s in seeds) + " |",
        "|---|---|" + "---|" * len(seeds),
    ]
    for c in CHECKS:
        if c.key not in results:
            continue
        out.append(
            f"| {c.name} | {plain(verdict(results[c.key]))} | "
            + " | ".join(plain(verdict(bench[s][c.key])) if c.key in bench[s] else "-" for s in seeds)
            + " |"
        )
    return out


def _how(args, jobs, rows, timing, tasks, history) -> list[str]:
    # a record of the command that was run, not an instruction (the tutorial gives those, and a test
    # runs them): a text block, so the check that every shell block of the docs is run leaves it out
    L = ["## How it was produced\n", "```text\n" + timing["command"] + "\n```\n"]
    n_done = sum(j.status == "done" for j in jobs)
    n_reused = sum(j.status == "reused" for j in jobs)
    run_total = sum(
        (j.info.get("wall_time") or 0.0) + sum(a.get("wall_time") or 0.0 for a in j.info.get("earlier_attempts") or [])
        for j in jobs
    )
    n_repeated = sum(len(j.info.get("earlier_attempts") or []) for j in jobs)
    L.append(
        f"- seed {args.seed}, {args.updates} updates, tasks {', '.join(tasks)}, variants "
        f"{', '.join(args.variants)}; `--jobs {args.jobs}` (runs at once), ROS domain id"
        + (f" {args.domain_base}" if args.jobs == 1 else f"s {args.domain_base}–{args.domain_base + args.jobs - 1}")
        + ", localhost-only discovery."
    )
    L.append(
        f"- each run: `scripts/run_pipeline.py --task T --variant V --updates {args.updates} --seed {args.seed} "
        "--record RUNS_DIR/T_V.mcap --publish-trajectories none --domain-id D` — recorder, coordinator, one "
        "executor and the learner as four ROS 2 processes. `--publish-trajectories none`: the executor does "
        "not publish every rollout's trajectory (not needed: the analysis reads the learned — noiseless — "
        "trajectory, which is always published, and the costs)."
    )
    L.append(
        f"- machine: {os.cpu_count()} cores ({cpu_model()}), {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__} ({sw.machine()['blas']}), "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; other work ran on the machine at the "
        f"same time (load average {timing['load_start']} at the start, {timing['load_end']} at the end)."
    )
    rec_inv = [h for h in history if h.get("executed")]
    made = (
        [timing]
        if n_done or not rec_inv
        else [{"git_start": h.get("git"), "git_after_runs": h.get("git_after_runs")} for h in rec_inv]
    )
    for m in made:
        g, g2 = m.get("git_start"), m.get("git_after_runs")
        if g:
            L.append(
                f"- code of the runs: {code(g)}"
                + ("" if g2 in (None, g) else f" at the start, {code(g2)} after the last run (see Problems)")
                + "."
            )
    if timing["git_end"] != (made[-1].get("git_after_runs") or made[-1].get("git_start") or timing["git_end"]):
        L.append(
            "- the code changed after the last run, while the recordings were analysed: "
            f"{code(timing['git_end'])} "
            "at the end (the recordings are not affected; the in-process check and the analysis ran on that "
            "tree)."
        )
    if n_reused == 0:
        L.append(
            f"- date {timing['started_at']} – {timing['ended_at']}; **total wall time of the reproduction "
            f"{timing['total']:.0f} s ({timing['total'] / 60:.1f} min)**: runs {timing['runs']:.0f} s, "
            "reading the "
            f"recordings {timing['load']:.0f} s, the in-process check {timing['verify']:.0f} s, figures and "
            f"report {timing['report']:.0f} s"
            + (f", the λ_init sweep {timing['sweep']:.0f} s" if timing.get("sweep") is not None else "")
            + "."
        )
    else:
        L.append(
            f"- this report: {timing['started_at']} – {timing['ended_at']}, {timing['total']:.0f} s "
            f"({n_reused} of {len(jobs)} recordings reused with `--skip-existing`, {n_done} run now; reading "
            f"{timing['load']:.0f} s, in-process check {timing['verify']:.0f} s)."
        )
        for h in rec_inv:
            parts = ", ".join(
                f"{n} {h[k]:.0f} s"
                for n, k in (("runs", "runs"), ("reading", "load"), ("in-process check", "verify"))
                if k in h
            )
            L.append(
                f"- recordings made by the invocation of {h['started_at']} – {h['ended_at']} ({h['executed']} "
                f"run(s)): **total wall time of that reproduction {h['total']:.0f} s ({h['total'] / 60:.1f} min)**"
                + (f" ({parts})" if parts else "")
                + "."
            )
    L.append(
        f"- the {len(jobs)} runs took {run_total:.0f} s ({run_total / 60:.1f} min) in all"
        + (f", {n_repeated} repeated attempt(s) included (see Problems)" if n_repeated else "")
        + " (each: the run_pipeline.py process, start-up and shutdown of its nodes included; the learner's own "
        "loop time is in the table below)."
    )
    sizes = [j.mcap.stat().st_size for j in jobs if j.mcap.exists()]
    L.append(
        f"- recordings: `{rel(Path(args.runs_dir))}/` (not committed), {size(sum(sizes))} in all. The recorder "
        "has no option to leave out the `rollouts` topic (the K θ samples of every iteration), so every file is "
        "a full recording; vanilla PI² explores per time step, so its samples are K × N × P = 100 × 100 × "
        "J·10 doubles per iteration (1.6–2.4 MB) and its files are GBs, and reading one takes seconds (the "
        "reader decompresses every chunk; see the table)."
    )
    L.append("")
    return L


def _verification(args, rows, verify, opt_cons) -> list[str]:
    L = ["### Pipeline = in-process runner\n"]
    if not verify:
        return L + ["Not checked (`--verify none`).", ""]
    same = [k for k, v in verify.items() if v.get("identical")]
    L.append(
        f"For {len(verify)} of the {len(rows)} runs the in-process runner "
        "(`pi2_learner.experiment.run_experiment`, same task file, same learner parameters from "
        "`pi2_learner.variants.learner_settings`, same seed) was run again and its noiseless costs c_0 … c_U, "
        "exploration and best-rollout costs compared with the recording's: "
        f"**{len(same)} of {len(verify)} bit-identical** (`numpy.array_equal`)."
    )
    for k in (k for k in verify if k not in same):
        v = verify[k]
        L.append(
            f"- {k[0]} {k[1]}: NOT identical — "
            + ", ".join(
                f"{n}: max |Δ| {fmt(v[n]['max_abs_diff'], '.3g')} ({v[n]['n']} vs {v[n]['n_in_process']} values)"
                for n in ("costs", "exploration", "best_rollout_cost")
                if not v[n]["identical"]
            )
        )
    bench = bench_rows(args.updates, opt_cons).get(args.seed, {})
    if bench:
        match = [k for k in rows if k in bench and bench[k]["final_cost"] == rows[k]["final_cost"]]
        L.append(
            f"The final costs also equal those of seed {args.seed} in `bench/results/quality.json` (the "
            f"in-process quality bench) for {len(match)} of {sum(k in bench for k in rows)} runs."
        )
    return L + [""]


_CAPTIONS = {
    "fig1": "**Figure 1** (paper's Figure 1): noiseless cost against update, 2-D tasks. Line styles as in the "
    "paper — PI² dashed, PI²-CMA solid, PI^BB dotted, PI^BB-CMA solid (thick, red); CMA-ES "
    "dash-dotted. A dot marks each run's convergence update by the paper's criteria; the grey "
    "line is the exact optimum J*.",
    "fig2": "**Figure 2** (paper's Figure 2): the same for the 3-D tasks.",
    "exploration": "Exploration magnitude λ = trace(Σ)/P against update (not in the paper; it shows the CMA "
    "step's shrinking of Σ).",
    "trajectories": "The learned movement of PI^BB-CMA after the last update per task (grey dashed: the "
    "initial movement, θ = 0 — on the rhythmic tasks it stays at the baseline g), with the "
    "via-point or the amplitude limits q_min/q_max and the phase-0/π samples.",
}


def _figures(figures: dict[str, Any]) -> list[str]:
    L = ["## Figures\n"]
    for key, path in figures.items():
        L.append(_CAPTIONS.get(key, key) + "\n")
        for p in path if isinstance(path, list) else [path]:
            L.append(f"![{p.stem if isinstance(path, list) else key}]({p.name})\n")
    return L


def _results_table(rows: dict, tasks: list[str]) -> list[str]:
    L = [
        "## Results\n",
        "J* is the exact optimum of each task's cost (`dmp_executor.optimum`), so final/J* = 1.000000 is the best "
        "possible. conv: the paper's convergence update (the earlier of −95 %: first update with a 95 % decrease "
        "from c_0, and <1 % Δ: first update from which every later change is below 1 %; "
        "`pi2_learner.convergence`). ≤ 5 % / ≤ 1 % J*: first update within that of J*. Constraint: distance "
        "of the learned movement to the via-point at t_v, or its largest excursion beyond [q_min, q_max] and "
        "its largest error at the phase-0/π samples. Run: wall time of the run_pipeline.py process (learner "
        "loop in brackets); read: time to load the recording.\n",
    ]

    for t in tasks:
        rs = [r for r in rows.values() if r["task"] == t]
        L.append(f"**{t}** — J* = {rs[0]['optimum']:.10g}, initial cost c_0 = {rs[0]['initial_cost']:.6g}\n")
        L.append(
            "| variant | final cost | final/J* | conv (−95 % / <1 % Δ) | ≤ 5 % J* | ≤ 1 % J* | "
            "constraint | "
            "recording | run (loop) | read |"
        )
        L.append("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|")
        for r in rs:
            note = "" if r["complete"] else " (incomplete)"
            L.append(
                f"| {NAMES.get(r['variant'], r['variant'])}{note} | {r['final_cost']:.6g} | "
                f"{r['final_over_optimum']:.6f} | {upd(r['converged_at'])} ({upd(r['decrease_95_at'])} / "
                f"{upd(r['settled_1pct_at'])}) | {upd(r['within_5pct_at'])} | {upd(r['within_1pct_at'])} | "
                f"{constraint_text(r)} | {size(r['recording_bytes'])} | {fmt(r['run_wall_time'], '.1f')} s "
                f"({fmt(r['learner_loop_time'], '.1f')} s) | {fmt(r['read_time'], '.1f')} s |"
            )
        L.append("")
    L.append("The same table, with every digit, is in [summary.csv](summary.csv).\n")
    return L


def _claims(args, rows, tasks, opt_cons) -> list[str]:
    L = [
        "## The paper's claims beside our measurements\n",
        "Each claim from the paper's Results section, quoted verbatim (the paper's own markup: PI^{BB} is "
        "PI^BB), then every testable part of it with its verdict and, case by case, the numbers that decided "
        f"it (✓ holds, ✗ does not, tie: within {TIE_TEXT}) — from our pipeline runs (seed {args.seed}; one seed "
        "per run, as the paper's figures show one curve per variant). The verdicts and the numbers come from "
        "the same checks (`pi2_reproduction.claims`). 'Convergence' is the paper's criterion as "
        "implemented in `pi2_learner.convergence`; because it is relative to c_0 and not to the optimum, a run "
        "can 'converge' far from J*, so the first update within 1 % of J* is given beside it. Rises: updates "
        f"(after update 10) at which the noiseless cost rises by more than {RISE:.0%}.\n",
    ]
    results = evaluate(rows, tasks)
    L += claims_section(rows, tasks, results)
    L.append("### In short, and beside the in-process bench\n")
    L += summary_lines(results)
    L.append("")
    bench = {s: evaluate(r, tasks) for s, r in bench_rows(args.updates, opt_cons).items() if all(k in r for k in rows)}
    if bench:
        same = [
            s
            for s, b in bench.items()
            if all(plain(verdict(b[k])) == plain(verdict(v)) for k, v in results.items() if k in b)
        ]
        L.append(
            f"The pipeline's numbers are the in-process runner's, bit for bit (above), so for seed {args.seed} "
            "these verdicts should be those of the in-process quality bench (`bench/results/quality.md`, "
            "`quality.json`) when it ran on the same code. The same checks on the bench's runs of every seed "
            "(the oscillation check needs the whole cost curve, which the bench does not keep) — verdicts "
            f"identical to ours for seed(s) {', '.join(map(str, same)) or 'none'} of "
            f"{', '.join(map(str, sorted(bench)))}:\n"
        )
        L += bench_agreement(results, bench)
        L.append("")
    return L


TIE_TEXT = f"{TIE:g} J*"


def sweep_section(data: dict, figure: Path | None) -> list[str]:
    """The claims across λ_init: how, the figure, the table, each check's verdict per λ_init, timings."""
    cfg, m, tm = data["config"], data.get("machine") or {}, sw.timings(data)
    lambdas = sorted({float(r["lambda_init"]) for r in data["runs"]})
    L = [
        "## The claims across λ_init\n",
        'The paper: λ_init (Σ_init = λ_init·I) is "the only open parameter of the algorithm"; it gives no value '
        "(the runs above use the task files' λ_init). Here the in-process runner "
        "(`pi2_learner.experiment.run_experiment`, the same code the pipeline runs bit for bit) ran every λ_init "
        f"in {{{', '.join(f'{x:g}' for x in lambdas)}}} × tasks {', '.join(cfg['tasks'])} × variants "
        f"{', '.join(cfg['variants'])} × seeds {', '.join(map(str, cfg['seeds']))}{_slow_seeds(data)}, "
        f"{cfg['updates']} updates, the task files' other parameters (K = 100). Every run's numbers are in "
        f"[{sw.SWEEP_JSON}]({sw.SWEEP_JSON}) (`--skip-existing` re-makes this section from it).",
        "- The CMA variants' absolute eigenvalue floor: **"
        + cfg["floor_scaling"]
        + "** — "
        + (
            "it keeps its ratio to λ_init: the task file's `eigenvalue_floor` (rhythmic tasks) × λ_init / the "
            "file's λ_init; where the file sets none (discrete tasks), the learner's default, itself a fraction of "
            "λ_init. Every λ_init is then the same problem up to the scale of the initial exploration."
            if cfg["floor_scaling"] == "proportional"
            else "the absolute value the task file gives at its own λ_init (or the learner's default there), at every "
            "λ_init."
        )
        + " The relative bound `eigenvalue_floor_relative` is scale-free (the task file's or the learner's "
        "default). The floors used: " + _floors_used(data) + ".",
        f"- code {code(data.get('code'))}; {m.get('cores', '?')} cores ({m.get('cpu', '?')}), numpy "
        f"{m.get('numpy', '?')} ({m.get('blas', '?')}), {cfg['workers']} worker process(es); "
        + (
            f"{data['wall_time']:.0f} s ({data['wall_time'] / 60:.1f} min) wall time for the "
            f"{len(data['runs']) - data.get('reused', 0)} runs made"
            if data.get("wall_time") is not None
            else "wall time not recorded"
        )
        + (f" ({data['reused']} reused)" if data.get("reused") else "")
        + "; the CPU time of all runs "
        + f"{sum(t['cpu_sum'] for t in tm.values()):.0f} s (on 2 idle cores the sweep takes about half that). "
        + "Per run, by variant, wall (CPU) time: "
        + "; ".join(
            f"{NAMES.get(v, v)} median {t['median']:.1f} s ({t['cpu_median']:.1f} s), max {t['max']:.1f} s, "
            f"{t['runs']} runs"
            for v, t in sorted(tm.items(), key=lambda x: -x[1]["median"])
        )
        + ".",
        "",
    ]
    if figure is not None:
        L += [
            "Updates to 1 % of J* (top; × : never) and final/J* − 1 (bottom, log) against λ_init, per variant "
            "and "
            "task: median over the seeds, bars from the best to the worst seed.\n",
            f"![λ_init sweep]({figure.name})\n",
        ]
    L += (
        [
            "Per variant and λ_init, per task: median first update within 1 % of J* over the seeds / the worst "
            "final/J* over the seeds.\n"
        ]
        + sw.table(data)
        + [""]
    )
    L += (
        [
            "Each check of the paper's claims (above) on each λ_init's runs, every seed's cases together "
            "('agrees': in every case of every seed):\n"
        ]
        + sw.claims_table(data)
        + [""]
    )
    return L


def _slow_seeds(data: dict) -> str:
    """Which seeds the slow variant ran, when not all."""
    seeds = sorted({int(r["seed"]) for r in data["runs"]})
    mine = sorted({int(r["seed"]) for r in data["runs"] if r["variant"] == sw.SLOW_VARIANT})
    if not mine or mine == seeds:
        return ""
    return (
        f" ({NAMES[sw.SLOW_VARIANT]}: seed{'s' if len(mine) > 1 else ''} {', '.join(map(str, mine))} only — it "
        "explores per time step and a run takes ~10× the time of the others'; its other seeds are left out, "
        "never shortened, so the checks that compare with it are made on those seeds only)"
    )


def _floors_used(data: dict) -> str:
    seen: dict[tuple[str, float], float] = {}
    for r in data["runs"]:
        if "eigenvalue_floor" in r:
            seen[(r["task"], float(r["lambda_init"]))] = r["eigenvalue_floor"]
            rel_floor = r.get("eigenvalue_floor_relative")
    if not seen:
        return "none (no CMA variant in the sweep)"
    tasks = sorted({t for t, _ in seen}, key=lambda t: (PAPER_TASKS.index(t) if t in PAPER_TASKS else 99, t))
    return (
        "; ".join(
            f"{t}: " + ", ".join(f"{seen[(t, x)]:g} at {x:g}" for x in sorted(x for u, x in seen if u == t))
            for t in tasks
        )
        + f"; relative bound {rel_floor:g}"
    )


def _differences(rows: dict) -> list[str]:
    pc = [r["final_over_optimum"] - 1 for k, r in rows.items() if k[1] == "pi2-cma"]
    pc_range = f"{100 * min(pc):.0f}–{100 * max(pc):.0f} %" if pc else "?"
    pe = [r["final_exploration"] for k, r in rows.items() if k[1] == "pi2-cma"]
    pc_expl = f"{min(pe):.3g}–{max(pe):.3g}" if pe else "?"
    return [
        "## Differences from the paper\n",
        "- **Task values are ours.** The paper gives no start, goal, via-point, baseline or amplitude; the values in "
        "`config/*.yaml` were chosen by us (discrete: start, goal and a via-point at t_v = 0.3 s off the straight "
        "line; rhythmic: baselines and amplitudes per DOF). The paper's DMP constants, Q_e = 1000, R_e = 1, the 10^10 "
        "penalties, K = 100, D = 10, N = 100, 1 s and λ_init as Σ_init = λ_init·I are kept (λ_init = 100 is ours too: "
        "the paper names no value).",
        '- **Our reading of eq. (2).** As printed, its conditions overlap ("φ ≠ 0 or φ ≠ π" is always true). We '
        "read it as: the P_max term at the phase-0 samples and wherever q > q_max, the P_min term at the phase-π "
        "samples and wherever q < q_min, per DOF — so the maximum and minimum are pinned and the limits are "
        "one-sided penalties (`dmp_executor.amplitude_cost`).",
        "- **PI²-CMA's covariance update is time-averaged with the mean's kernel-and-time weights**, not with plain "
        "(N − i) weights (docstring of `pi2_learner/pi2_cma.py`: with the plain weights the covariance grew in "
        "directions the mean does not follow — exploration ×60, costs stalled at 5–30 J* or diverged). Its "
        "eigenvalues are bounded below (`eigenvalue_floor`, `eigenvalue_floor_relative`; the rhythmic task files set "
        f"the absolute floor). Our PI²-CMA ends {pc_range} above J* with its exploration at λ {pc_expl} at the end; "
        "whether this comes from our reading of the time-averaging or from PI²-CMA on these tasks, the paper does "
        "not let us tell.",
        "- **The convergence criterion's second half** (\"a less than 1 % difference between consecutive "
        'iterations") is read as *from here on every change < 1 %* — read literally it fires at the first flat '
        "step, even before learning has started.",
        "- **CMA-ES (pycma) is added** as a baseline; it is not in the paper and not part of the claims' "
        'comparisons ("all of the other variants of the PI² method").',
        "- **J* is available**: the costs are convex in θ, so the exact optimum is computed, and final costs are "
        "judged against it (the paper can only compare variants with each other).",
        "- **One seed** in the pipeline runs (the paper does not say how many trials its curves show); "
        "`bench/results/quality.md` and the λ_init sweep have seeds 1–3 in-process.",
        "- **Through the ROS 2 pipeline**: every rollout travels over DDS (localhost) between separate learner, "
        "coordinator and executor processes; the results are those of the in-process runner (checked above).",
        "",
    ]


_INCOMPLETE = (
    "**The incomplete recordings** (kept in the runs directory as `*.attemptN.mcap` / `.log`): the "
    "learner finished every update (its log says so, and the pipeline exited 0), but the recorder "
    "missed the last `progress` messages — always a tail, never a gap in the middle; seen here only "
    "with vanilla PI², whose 1.6–2.4 MB `rollouts` messages share the learner's DDS participant. A "
    "likely cause: `progress` is reliable, volatile, keep-all (WORK QoS), and the learner lingers "
    "0.5 s after its last publish without waiting for the readers' acknowledgements (only its "
    "latched publishers wait), so a sample whose first delivery failed near the end is not repaired "
    "before the learner exits (Fast DDS repairs on its heartbeat period). A fix belongs in the "
    "learner (wait_for_all_acked on `progress` before finishing); this script only detects it and "
    "runs again (`--retries`).\n"
)


def write_report(
    out: Path,
    args,
    jobs: list,
    rows: dict,
    figures: dict[str, Any],
    verify: dict,
    timing: dict,
    problems: list[str],
    history: list[dict],
    sweep: dict | None = None,
    sweep_figure: Path | None = None,
) -> Path:
    opt_cons = {k[0]: r["optimum_constraints"] for k, r in rows.items()}
    tasks = [t for t in PAPER_TASKS if any(k[0] == t for k in rows)] + sorted({k[0] for k in rows} - set(PAPER_TASKS))
    L = [
        "# Reproduction: Path Integral Learning of Multidimensional Movement Trajectories\n",
        "André, Santos, Costa — PI², PI²-CMA, PI^BB and the proposed PI^BB-CMA learning discrete and "
        "rhythmic 2-D/3-D DMP movements (eqs. 1–2, K = 100 rollouts, D = 10 kernels, N = 100 steps, "
        f"{args.updates} updates), here through the ROS 2 pipeline, with CMA-ES as an added baseline. "
        "Generated by `scripts/reproduce_paper.py`; every number below is computed from the recordings"
        + (" and the λ_init sweep's runs" if sweep else "")
        + ".\n",
    ]
    L += _how(args, jobs, rows, timing, tasks, history)
    L += _verification(args, rows, verify, opt_cons)
    L += _figures(figures)
    L += _results_table(rows, tasks)
    L += _claims(args, rows, tasks, opt_cons)
    if sweep:
        L += sweep_section(sweep, sweep_figure)
    L += _differences(rows)
    if problems:
        L += ["## Problems\n"] + [f"- {p}" for p in problems] + [""]
    if any(j.info.get("earlier_attempts") for j in jobs):
        L.append(_INCOMPLETE)
    path = out / "report.md"
    path.write_text("\n".join(L), encoding="utf-8")
    return path


def sweep_step(cfg: sw.SweepConfig, out: Path, *, reuse: bool = False) -> tuple[dict, Path, Path]:
    """The whole step: run (or reuse) the sweep, then ``lambda_sweep.json``, ``lambda_sweep.png`` and
    ``lambda_sweep.md`` (the report's section on its own) in ``out``.  Returns (data, figure, section)."""
    data = sw.run_sweep(cfg, out, reuse=reuse)
    fig = sw.plot(data, out / sw.SWEEP_FIGURE)
    shrink_png(fig)
    md = out / "lambda_sweep.md"
    md.write_text("\n".join(sweep_section(data, fig)), encoding="utf-8")
    return data, fig, md

#!/usr/bin/env python3
"""Analyse run recordings (the recorder's MCAP files): summary table, per-update CSV, plots.

    python scripts/analyse_runs.py runs/a.mcap runs/b.mcap [--out runs/analysis] [--format md|csv|both]

Prints the summary (markdown) on stdout, then a note per incomplete or damaged run, and for a run
shared by several executors the rollouts the coordinator handed to each. Writes into
--out: summary.md and/or summary.csv (--format, default both), <stem>_updates.csv per run (update,
rollouts, robot time, cost, exploration, best rollout cost, cost/J*), costs.png and exploration.png (all runs, one panel
per task, log scale), <stem>_trajectory.png per run (the last learned trajectory with the
via-point or the amplitude limits). A directory argument stands for the *.mcap files in it.
Files of the same run (same run id: a run resumed into a second recording) are analysed as one run.
A file that cannot be read (missing, not a recording of this project, no configuration) is skipped
and listed, with the reason, on stderr and in summary.md.

Exit status: 0 at least one run analysed (incomplete runs are analysed and noted, unreadable
files skipped); 2 nothing could be analysed (nothing is written) or bad usage.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pi2_analysis import (
    X_AXES,
    has_hand_path,
    load_runs,
    per_update_table,
    plot_costs,
    plot_exploration,
    plot_hand_path,
    plot_trajectory,
    run_notes,
    summary,
    to_csv,
    to_markdown,
    without_robot_time,
)

ROOT = Path(__file__).resolve().parent.parent


def _inputs(args: list[Path]) -> list[Path]:
    out: list[Path] = []
    for a in args:
        out.extend(sorted(a.glob("*.mcap")) if a.is_dir() else [a])
    return out


def _stems(paths: list[Path]) -> list[str]:
    """File stems, made unique (parent directory, then a counter) when two files share one."""
    stems = [p.stem for p in paths]
    out = []
    for p, s in zip(paths, stems):
        if stems.count(s) > 1:
            s = f"{p.parent.name}_{s}" if p.parent.name else s
        base, n = s, 2
        while s in out:
            s, n = f"{base}_{n}", n + 1
        out.append(s)
    return out


def _shares(runs) -> list[str]:
    """One line per run that several executors shared: the rollouts each was handed."""
    lines = []
    for run in runs:
        counts = run.rollouts_per_executor()
        if len(counts) > 1:
            total = sum(counts.values())
            lines.append(f"{run.file}: " + ", ".join(f"{e} {n} ({100 * n / total:.0f}%)" for e, n in counts.items()))
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="exit status: 0 at least one run analysed (unreadable files are skipped "
        "and listed), 2 nothing could be analysed (or bad usage)",
    )
    ap.add_argument(
        "files", nargs="+", type=Path, metavar="FILE.mcap", help="recordings (a directory: its *.mcap files)"
    )
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "analysis", help="output directory")
    ap.add_argument(
        "--format", choices=("md", "csv", "both"), default="both", help="summary file format(s) (default both)"
    )
    ap.add_argument("--no-plots", action="store_true", help="tables only")
    ap.add_argument(
        "--x",
        choices=X_AXES,
        default="update",
        help="x axis of costs.png: the update, the rollouts executed (u·K + 1; runs of different K compare), "
        "or the robot time they took (s; runs on robots only)",
    )
    args = ap.parse_args(argv)

    paths = _inputs(args.files)
    if not paths:
        print(f"analyse_runs: error: no .mcap file in {', '.join(map(str, args.files))}", file=sys.stderr)
        return 2
    runs, skipped = load_runs(paths)
    skipped_lines = [f"{p}: {reason}" for p, reason in skipped]
    for line in skipped_lines:
        print(f"analyse_runs: skipped {line}", file=sys.stderr)
    if not runs:
        print(f"analyse_runs: error: none of the {len(paths)} file(s) could be analysed", file=sys.stderr)
        return 2
    missing = without_robot_time(runs) if args.x == "robot_time" else []
    if missing:
        print(
            f"analyse_runs: error: --x robot_time needs robot time, and {', '.join(missing)} recorded none "
            f"(no robot_time messages: not run on a robot); use --x update or --x rollouts",
            file=sys.stderr,
        )
        return 2

    rows = summary(runs)
    table = to_markdown(rows)
    notes = run_notes(runs)
    shares = _shares(runs)
    print(table, end="")
    if notes:
        print("\nNotes:")
        for n in notes:
            print(f"- {n}")
    if shares:
        print("\nRollouts handed to each executor:")
        for n in shares:
            print(f"- {n}")
    goals = [(r, r.learned_goal) for r in runs if r.task.goal_learning is not None]
    if goals:  # task.learn_goal: the goal the run learned, beside the task's initial one
        print("\nLearned goal (task.learn_goal):")
        for r, g in goals:
            have = "none recorded" if g is None else "[" + ", ".join(f"{v:.6g}" for v in g) + "]"
            print(f"- {r.file}: {have}, from task.goal {r.task.dmp.goal.tolist()}")

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if args.format in ("md", "both"):
        md = table + ("\nNotes:\n\n" + "".join(f"- {n}\n" for n in notes) if notes else "")
        md += "\nRollouts handed to each executor:\n\n" + "".join(f"- {n}\n" for n in shares) if shares else ""
        md += "\nSkipped files:\n\n" + "".join(f"- {n}\n" for n in skipped_lines) if skipped_lines else ""
        (out / "summary.md").write_text(md, encoding="utf-8")
        written.append(out / "summary.md")
    if args.format in ("csv", "both"):
        written.append(to_csv(rows, out / "summary.csv"))
    stems = _stems([run.path for run in runs])
    for run, stem in zip(runs, stems):
        written.append(to_csv(per_update_table(run), out / f"{stem}_updates.csv"))
    if not args.no_plots:
        written.append(plot_costs(runs, out / "costs.png", x=args.x))
        written.append(plot_exploration(runs, out / "exploration.png"))
        for run, stem in zip(runs, stems):
            try:
                written.append(plot_trajectory(run, out / f"{stem}_trajectory.png"))
                if has_hand_path(run):  # task-space terms: the hand's path beside the joints'
                    written.append(plot_hand_path(run, out / f"{stem}_hand_path.png"))
            except LookupError as exc:
                print(f"analyse_runs: {run.file}: no trajectory plot: {exc}", file=sys.stderr)
    print(f"\nwrote {len(written)} files to {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The tool-pose example (config/reach_pose_6d.yaml on the 6-joint arm) learned by the two commands of
docs/howto/reach_a_pose.md: in process (100 PI^BB-CMA updates, K = 100) and on the simulated arm through
ROS 2 (--preset robot, 30 updates, K = 20), each run in a fresh directory, then measured: the tool's
position error (m) and orientation error (rad, the tool axis to straight down) at the end, its distance
to the via-point and the box's clearance (m), of the planned movement (in process: the DMP's) and of the
motion the arm executed (the recording's executed trajectory of the noiseless rollout), the rollouts and
the robot time.

    nice -n 10 python bench/bench_reach_pose.py [--from DIR]

``--from DIR``: measure the runs already in DIR/runs (reach_pose_6d.json, reach_pose_6d_sim.{json,mcap})
instead of running the commands.  Writes bench/results/reach_pose.{json,md} and the figure
docs/howto/reach_pose_6d_errors.png (the executed motion's end errors and clearance per update, against
rollouts and robot time) and docs/howto/reach_pose_6d_hand_path.png (pi2_analysis.plot_hand_path).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "test"))

from doc_commands import command  # noqa: E402

from dmp_executor.task import load_task  # noqa: E402
from pi2_analysis import load_run, plot_hand_path  # noqa: E402
from pi2_learner.machine import machine_line, report_header  # noqa: E402

KEYS = ("hand_goal_distance", "hand_orientation_error", "hand_via_distance", "obstacle_clearance")


def _run_commands(where: Path) -> None:
    for name in ("config", "scripts", "src"):
        (where / name).symlink_to(ROOT / name)
    for marker in ("reach_pose_in_process", "reach_pose_on_sim"):
        p = subprocess.run(["bash", "-c", command(marker)], cwd=where, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"{marker} failed ({p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")


def _report(task, positions) -> dict[str, float]:
    r = task.constraint_report(positions)
    return {k: float(r[k]) for k in KEYS}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from", dest="source", type=Path, default=None)
    args = ap.parse_args()
    load = list(os.getloadavg())
    with tempfile.TemporaryDirectory(prefix="reach_pose_") as tmp:
        where = args.source or Path(tmp)
        if args.source is None:
            _run_commands(where)
        runs = where / "runs"
        task = load_task(ROOT / "config" / "reach_pose_6d.yaml")
        local = json.loads((runs / "reach_pose_6d.json").read_text())["runs"][0]
        sim = json.loads((runs / "reach_pose_6d_sim.json").read_text())["runs"][0]
        rec = load_run(runs / "reach_pose_6d_sim.mcap")
        assert rec.task.params["goal"] == task.params["goal"] == local["solved_pose"]["goal"]["joints"]
        theta = np.array(local["final_theta"])[None]
        planned_local = _report(task, task.dmp.rollouts(theta).positions[0])
        before = _report(task, task.dmp.rollouts(np.zeros_like(theta)).positions[0])
        iterations = list(range(rec.updates_done + 1))
        executed = [_report(task, rec.executed_trajectory(u).positions) for u in iterations]
        planned_sim = _report(task, rec.learned_trajectory(rec.updates_done).positions)
        curve = sim["cumulative_robot_time"]
        k = sim["n_rollouts"]
        out = {
            "machine": machine_line(),
            "load_average_before_after": load + list(os.getloadavg()),
            "solved_goal": local["solved_pose"],
            "theta_0": before,
            "in_process": {
                "updates": local["updates"],
                "rollouts": local["convergence"]["rollouts_executed"],
                "wall_time_s": local["wall_time"],
                "final": planned_local,
            },
            "sim": {
                "updates": sim["updates"],
                "rollouts": sim["convergence"]["rollouts_executed"],
                "robot_time_s": sim["robot_time"],
                "wall_time_s": sim["wall_time"],
                "planned_final": planned_sim,
                "executed_final": executed[-1],
                "executed_per_update": executed,
            },
        }
        (ROOT / "bench" / "results" / "reach_pose.json").write_text(json.dumps(out, indent=1) + "\n")
        _figure(executed, iterations, k, curve, ROOT / "docs" / "howto" / "reach_pose_6d_errors.png")
        plot_hand_path(rec, ROOT / "docs" / "howto" / "reach_pose_6d_hand_path.png")

    def row(name, r, rollouts, robot):
        return (
            f"| {name} | {1e3 * r['hand_goal_distance']:.2f} mm | {r['hand_orientation_error']:.4f} rad | "
            f"{1e3 * r['hand_via_distance']:.1f} mm | {1e2 * r['obstacle_clearance']:.1f} cm | {rollouts} | {robot} |"
        )

    sim_o = out["sim"]
    lines = [
        *report_header("bench_reach_pose", out["machine"], out["load_average_before_after"]),
        f"The goal pose solved into task.goal = {out['solved_goal']['goal']['joints']} (residual "
        f"{out['solved_goal']['goal']['residual'][0]:.2g} m, {out['solved_goal']['goal']['residual'][1]:.2g} rad).",
        "",
        "| movement | tool to goal position | tool axis to down | to via-point | box clearance | rollouts "
        "| robot time |",
        "|---|---|---|---|---|---|---|",
        row("θ = 0 (the DMP to the solved joint goal)", before, "-", "-"),
        row(
            f"in process, {out['in_process']['updates']} updates (planned = executed)",
            planned_local,
            out["in_process"]["rollouts"],
            "-",
        ),
        row(f"on the simulated arm, {sim_o['updates']} updates, planned", sim_o["planned_final"], "", ""),
        row(
            f"on the simulated arm, {sim_o['updates']} updates, executed",
            sim_o["executed_final"],
            sim_o["rollouts"],
            f"{sim_o['robot_time_s'] / 60:.1f} min",
        ),
        "",
    ]
    (ROOT / "bench" / "results" / "reach_pose.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


def _figure(executed, iterations, k, curve, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rollouts = [u * k + 1 for u in iterations]
    fig = Figure(figsize=(13, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 4)
    series = (
        ("tool to its goal position at T (mm)", [1e3 * r["hand_goal_distance"] for r in executed]),
        ("tool axis to straight down at T (rad)", [r["hand_orientation_error"] for r in executed]),
        ("tool to the via-point at t_v (mm)", [1e3 * r["hand_via_distance"] for r in executed]),
        ("box clearance, min over the motion (cm)", [1e2 * r["obstacle_clearance"] for r in executed]),
    )
    for i, (ax, (title, values)) in enumerate(zip(axes, series)):
        ax.plot(rollouts, values, color="black", marker=".", lw=1.0)
        if i < 3:
            ax.set_ylim(bottom=0.0, top=max(values) * 1.15)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("rollouts executed on the arm")
        ax.grid(alpha=0.3)
        top = ax.secondary_xaxis(
            "top",
            functions=(
                lambda r: np.interp(r, rollouts, np.array(curve) / 60),
                lambda t: np.interp(t, np.array(curve) / 60, rollouts),
            ),
        )
        top.set_xlabel("robot time (min)", fontsize=8)
    axes[3].axhline(0.0, color="red", lw=0.8)
    fig.suptitle("reach_pose_6d on the simulated arm: the executed motion of each update's mean θ", fontsize=10)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())

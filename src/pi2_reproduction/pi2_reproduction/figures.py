"""Step 5, the figures of the pipeline's runs: the paper's Figures 1 and 2 (cost against update, 2-D
and 3-D tasks), the exploration, and PI^BB-CMA's learned movement per task; every PNG re-saved with a
256-colour palette and checked to stay under MAX_PNG_BYTES."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from PIL import Image

from pi2_analysis import plot_costs, plot_exploration, plot_trajectory

from .common import PAPER_TASKS, size

__all__ = ["MAX_PNG_BYTES", "shrink_png", "make_figures", "figure_paths"]

MAX_PNG_BYTES = 300_000


def shrink_png(path: Path) -> None:
    """Re-save a plot as a 256-colour palette PNG (line plots look the same; a third of the size)."""
    with Image.open(path) as im:
        q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    q.save(path, optimize=True)


def figure_paths(figures: dict[str, Any]) -> list[Path]:
    return [v for f in figures.values() for v in (f if isinstance(f, list) else [f])]


def make_figures(runs: dict, out: Path, seed: int, problems: list[str]) -> dict[str, Any]:
    """name → path (``trajectories``: a list of paths) of every figure made from ``runs``."""
    figures: dict[str, Any] = {}
    order = {t: i for i, t in enumerate(PAPER_TASKS)}
    ordered = sorted(runs, key=lambda k: (order.get(k[0], 99), k[0]))
    for name, dim, title in (
        ("fig1", "2d", "Figure 1: cost evolution, 2-D discrete and rhythmic trajectories"),
        ("fig2", "3d", "Figure 2: cost evolution, 3-D discrete and rhythmic trajectories"),
    ):
        sel = [runs[k] for k in ordered if k[0].endswith(dim)]
        if sel:
            figures[name] = plot_costs(
                sel, out / f"{name}_costs_{dim}.png", title=f"{title} (seed {seed}, through the ROS 2 pipeline)"
            )
    if runs:
        figures["exploration"] = plot_exploration([runs[k] for k in ordered], out / "exploration.png")
    traj = []
    for k in ordered:
        if k[1] == "pibb-cma":
            try:
                traj.append(plot_trajectory(runs[k], out / f"trajectory_{k[0]}_pibb-cma.png"))
            except LookupError as exc:
                problems.append(f"{k[0]} pibb-cma: no trajectory plot: {exc}")
    if traj:
        figures["trajectories"] = traj
    for p in figure_paths(figures):
        shrink_png(p)
    check_sizes(figure_paths(figures), problems)
    return figures


def check_sizes(paths, problems: list[str]) -> None:
    for p in paths:
        if p.stat().st_size > MAX_PNG_BYTES:
            problems.append(f"{p.name} is {size(p.stat().st_size)} (over {MAX_PNG_BYTES // 1000} kB)")

"""Post-analysis of run recordings: the MCAP files the recorder writes (one per run).

    from pi2_analysis import load_run, summary, to_markdown, plot_costs
    runs = [load_run(p) for p in ["runs/a.mcap", "runs/b.mcap"]]
    print(to_markdown(summary(runs)))
    plot_costs(runs, "costs.png")

What is read (see ``pi2_recording.format`` and ``pi2_msgs_py.topics`` and its codecs):

* topics, matched by their last path component (``/ns/progress`` is the progress topic):
  ``progress`` (per iteration u = 0 … U: noiseless cost, exploration λ, best rollout cost; U is the
  final evaluation of the mean alone), ``run_status`` (JSON; its ``config`` is the learner's
  configuration), ``learned_trajectory`` (fallback ``noiseless_trajectory``), and, when asked
  for, ``robot_time`` (``RecordedRun.robot_time``), ``rollout_requests`` and
  ``executed_trajectories``, and nothing else:
  through the file's index (``iter_raw(path, topics=...)``), only chunks holding these topics are
  decompressed and only their messages decoded (trajectories lazily, when asked for).  The
  recorder's chunks mix all topics, so the cost of a read is mostly decompressing the file.
* metadata ``pi2_run`` (run_id, config, started_at, ended_at, end, versions, recorded_topics; the
  last record counts) and ``parameters:<node>`` (JSON-encoded parameter values).

A file whose recorder died (no footer) is read by scanning up to the damage; a run that was
interrupted or lost its last iterations is analysed as far as it goes and reported incomplete
(``RecordedRun.complete``, ``RecordedRun.notes``).  Plots use matplotlib's Agg canvas directly
(no pyplot, no display, no global backend change).
"""

from __future__ import annotations

from .plots import (
    VARIANT_STYLES,
    X_AXES,
    has_hand_path,
    plot_costs,
    plot_exploration,
    plot_hand_path,
    plot_trajectory,
    variant_label,
    without_robot_time,
)
from .recordings import RecordedRun, RecordingError, load_run, load_runs, merge_resumed
from .tables import SUMMARY_COLUMNS, UPDATE_COLUMNS, per_update_table, run_notes, summary, to_csv, to_markdown

__all__ = [
    "RecordingError",
    "RecordedRun",
    "load_run",
    "load_runs",
    "merge_resumed",
    "per_update_table",
    "summary",
    "run_notes",
    "to_markdown",
    "to_csv",
    "plot_costs",
    "plot_trajectory",
    "plot_hand_path",
    "has_hand_path",
    "plot_exploration",
    "VARIANT_STYLES",
    "X_AXES",
    "variant_label",
    "without_robot_time",
    "SUMMARY_COLUMNS",
    "UPDATE_COLUMNS",
]

"""One resolution of a run's learner options: the task file's, then a preset's, then the command line's.

:func:`resolve_options` is the one place the order is written; ``scripts/run_experiment.py`` (in
process), ``scripts/run_pipeline.py`` (what the launcher passes the learner node), the learner node
itself (its parameters: the params files' values, then its ``-p``) and the λ_init sweep
(``pi2_reproduction.sweep``) all call it.  A task file serves every variant, so its settings for
other variants (a CMA eigenvalue floor) are ignored; an option a preset or the command line gives
that the variant does not take is refused, naming the option.  A task file's ``n_rollouts`` (K) is
honoured like any other of its settings; without one K is the learners' default (100).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .presets import preset_options
from .variants import check_options, task_file_options

__all__ = ["resolve_options"]


def resolve_options(
    variant: str,
    *,
    task_file: str | Path | Mapping[str, Any] | None = None,
    preset: str | None = None,
    command_line: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The learner options of ``variant``: ``task_file``'s (a task file's path, or its learner settings
    as a mapping; λ_init :data:`~pi2_learner.variants.DEFAULT_LAMBDA_INIT` unless it sets one; the
    settings the variant does not take ignored), over them preset ``preset``'s, over those
    ``command_line``'s (option name → value).  Without ``task_file`` only the preset's and the command
    line's (what a launcher passes on; the node adds its task file's).  ValueError naming an option the
    variant does not take (the preset's: ``--preset NAME: option …``) or an unknown preset."""
    out: dict[str, Any] = {}
    if task_file is not None:
        out.update(task_file_options(task_file, variant))
    if preset:
        out.update(preset_options(preset, variant))
    if command_line:
        out.update(check_options(variant, command_line))
    return out

"""Named sets of learner options (``--preset NAME`` of run_pipeline.py and run_experiment.py).

``robot``: learn in few rollouts (what a robot pays), the configuration ``bench/bench_rollouts.py``
finds best (bench/results/rollouts.md) among those at the task's own λ_init (the exploration's scale
in θ's units, which belongs to the task, not to a preset): K = 20 rollouts per update, a covariance
learning rate c = 0.3 and eliteness h = 30; no reuse (the bench finds it adds nothing here).  A
preset's options are checked like any other (:func:`preset_options`): a variant that does not take
one of them (cma-es, pibb and pi2 take no ``covariance_learning_rate``) is refused, naming the
option; options given explicitly (``-p NAME:=VALUE``, ``--rollouts``) override the preset's.
"""

from __future__ import annotations

from typing import Any

from .variants import check_options

__all__ = ["PRESETS", "preset_options"]

PRESETS: dict[str, dict[str, Any]] = {
    "robot": {"n_rollouts": 20, "covariance_learning_rate": 0.3, "h": 30.0},
}


def preset_options(name: str, variant: str) -> dict[str, Any]:
    """The options of preset ``name`` for ``variant``; ValueError for an unknown preset or an option
    the variant does not take."""
    if name not in PRESETS:
        raise ValueError(f"--preset must be one of {', '.join(PRESETS)}; got {name!r}")
    try:
        return check_options(variant, PRESETS[name])
    except ValueError as exc:
        raise ValueError(f"--preset {name}: {exc}") from None

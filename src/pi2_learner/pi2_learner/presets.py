"""Named sets of learner options (``--preset NAME`` of run_pipeline.py and run_experiment.py).

``robot``: learn in few rollouts (what a robot pays), chosen by ``bench/bench_rollouts.py``
(bench/results/rollouts.md): few rollouts per update, the best of earlier updates reused.  A
preset's options are checked like any other (:func:`preset_options`): a variant that does not take
one of them (cma-es takes no ``reuse``) is refused, naming the option; options given explicitly
(``-p NAME:=VALUE``, ``--rollouts``) override the preset's.
"""

from __future__ import annotations

from typing import Any

from .variants import check_options

__all__ = ["PRESETS", "preset_options"]

PRESETS: dict[str, dict[str, Any]] = {
    "robot": {"n_rollouts": 10, "reuse": 5, "covariance_learning_rate": 0.3},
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

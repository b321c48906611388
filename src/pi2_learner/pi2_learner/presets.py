"""Named sets of learner options (``--preset NAME`` of run_pipeline.py and run_experiment.py).

``robot``: learn in few rollouts (what a robot pays): PI^BB-CMA with K = 20 rollouts per update, a
covariance learning rate c = 0.3 and eliteness h = 30 (the configuration ``bench/bench_rollouts.py``
finds best among those at the task's own λ_init, bench/results/rollouts.md), and the model step of
``trajectory_model`` (bench/bench_lq.py, bench/results/lq_cma_es.md: fewer rollouts than
lq-CMA-ES on the paper's tasks, with noise-free costs and with 1 % noise); no reuse.  A preset's
options are checked like any other (:func:`preset_options`): a variant that does not take one of
them (``trajectory_model`` is pibb-cma's) is refused, naming the option; options given explicitly
(``-p NAME:=VALUE``, ``--rollouts``) override the preset's (``-p trajectory_model:=false``: the
preset without the model step).
"""

from __future__ import annotations

from typing import Any

from .variants import check_options

__all__ = ["PRESETS", "preset_options", "presets_help"]

PRESETS: dict[str, dict[str, Any]] = {
    "robot": {"n_rollouts": 20, "covariance_learning_rate": 0.3, "h": 30.0, "trajectory_model": True},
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


def presets_help() -> str:
    """What each preset sets, for the scripts' ``--help``: ``robot: n_rollouts=20, …``."""
    return "; ".join(
        f"{name}: {', '.join(f'{k}={_text(v)}' for k, v in opts.items())}" for name, opts in PRESETS.items()
    )


def _text(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else f"{value:g}"

"""The learners by name, the options each variant takes, and their construction with checked options.

Every variant takes the common options (K, λ_init, h, seed, θ_init); ``decay`` is PI^BB's, the
eigenvalue floors are the CMA variants' (PI²-CMA, PI^BB-CMA), ``reuse`` (R rollouts of earlier
updates, see ``learner``) the PI² family's: not cma-es's, whose pycma update (evolution paths,
step size) assumes the samples it is told are its own generation's.  An option given to a variant that
does not take it is an error naming the options the variant does take (:func:`check_options`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cma_es import CmaEs
from .learner import DEFAULT_FLOOR, DEFAULT_RELATIVE_FLOOR, Learner
from .pi2 import Pi2
from .pi2_cma import Pi2Cma
from .pibb import PiBb
from .pibb_cma import PiBbCma

__all__ = [
    "VARIANTS",
    "DEFAULT_VARIANT",
    "DEFAULT_LAMBDA_INIT",
    "LearnerOption",
    "LEARNER_OPTIONS",
    "options_of",
    "check_options",
    "variant_options",
    "task_file_options",
    "make_learner",
]

VARIANTS: dict[str, type[Learner]] = {
    "pi2": Pi2,
    "pi2-cma": Pi2Cma,
    "pibb": PiBb,
    "pibb-cma": PiBbCma,
    "cma-es": CmaEs,
}
DEFAULT_VARIANT = "pibb-cma"
DEFAULT_LAMBDA_INIT = 100.0  # λ_init of the paper's tasks (Σ_init = λ_init·I); config/*.yaml set it too

_ALL = tuple(VARIANTS)
_CMA = ("pi2-cma", "pibb-cma")
_PI2_FAMILY = ("pi2", "pi2-cma", "pibb", "pibb-cma")


@dataclass(frozen=True)
class LearnerOption:
    """One learner option: its default (None: the learner's own), what it is, the variants that take it."""

    name: str
    default: Any
    description: str
    variants: tuple[str, ...] = _ALL


LEARNER_OPTIONS: dict[str, LearnerOption] = {
    o.name: o
    for o in (
        LearnerOption("n_rollouts", 100, "K rollouts per update (one noiseless)"),
        LearnerOption("lambda_init", DEFAULT_LAMBDA_INIT, "initial exploration: Σ_init = λ_init·I"),
        LearnerOption("h", 10.0, "eliteness h of the probabilities exp(−h·normalised cost)"),
        LearnerOption("decay", 0.99, "pibb: exploration decay Σ ← decay·Σ per update", ("pibb",)),
        LearnerOption(
            "eigenvalue_floor",
            None,
            f"pi2-cma, pibb-cma: absolute lower bound of Σ's eigenvalues (default {DEFAULT_FLOOR:g}·λ_init)",
            _CMA,
        ),
        LearnerOption(
            "eigenvalue_floor_relative",
            DEFAULT_RELATIVE_FLOOR,
            "pi2-cma, pibb-cma: lower bound of Σ's "
            "eigenvalues relative to its largest (Stulp & Sigaud; 0: the absolute floor only)",
            _CMA,
        ),
        LearnerOption(
            "covariance_learning_rate",
            1.0,
            "pi2-cma, pibb-cma: c in (0, 1], Σ ← (1 − c)·Σ + c·Σ_new before the bound (1: the paper's update)",
            _CMA,
        ),
        LearnerOption(
            "reuse",
            0,
            "pi2, pi2-cma, pibb, pibb-cma: R best rollouts of earlier updates reused in each update beside "
            "its K new ones, never re-executed (0: the paper's update; cma-es: pycma's update assumes "
            "samples of its current distribution)",
            _PI2_FAMILY,
        ),
        LearnerOption("seed", None, "seed of the numpy Generator (same seed, same costs)"),
        LearnerOption("theta_init", None, "initial mean θ, J·D values (default zeros)"),
    )
}


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")


def options_of(variant: str) -> tuple[str, ...]:
    """The names of the options ``variant`` takes, in table order."""
    _check_variant(variant)
    return tuple(n for n, o in LEARNER_OPTIONS.items() if variant in o.variants)


def check_options(variant: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` as a dict if ``variant`` takes every one of them; ValueError naming the first that
    it does not take (or that no variant knows) and the options it takes."""
    takes = options_of(variant)
    for name in options:
        if name not in takes:
            who = (
                f"is an option of {', '.join(LEARNER_OPTIONS[name].variants)} only"
                if name in LEARNER_OPTIONS
                else "is not a learner option"
            )
            raise ValueError(f"option {name!r} {who}, not of variant {variant!r}; {variant!r} takes {', '.join(takes)}")
    return dict(options)


def variant_options(variant: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The subset of ``settings`` (a task file's learner settings, shared by all variants) that
    ``variant`` takes: a setting for other variants (a CMA eigenvalue floor) does not apply here."""
    takes = options_of(variant)
    return {k: v for k, v in settings.items() if k in takes}


def make_learner(variant: str, *, n_params: int, n_steps: int = 100, basis=None, **options) -> Learner:
    """A learner of ``variant`` (one of ``VARIANTS``) with ``options`` (see ``LEARNER_OPTIONS``;
    ``lambda_init`` is required).  ``basis`` (N, J, D) is needed by pi2 and pi2-cma."""
    options = check_options(variant, {k: v for k, v in options.items() if v is not None})
    if "lambda_init" not in options:
        raise ValueError("lambda_init (the initial exploration, Σ_init = λ_init·I) is required")
    if variant in ("pi2", "pi2-cma"):
        if basis is None:
            raise ValueError(f"variant {variant!r} needs basis (N, J, D), the DMP's forcing basis")
        options["basis"] = basis
    seed: int | np.random.Generator | None = options.pop("seed", None)
    return VARIANTS[variant](n_params=n_params, n_steps=n_steps, seed=seed, **options)


def task_file_options(path, variant: str) -> dict[str, Any]:
    """The learner options a task file (``config/*.yaml``) sets beside its task, for ``variant``:
    λ_init (default :data:`DEFAULT_LAMBDA_INIT`) and the file's other settings that the variant takes."""
    from dmp_executor.task import learner_params

    return variant_options(variant, {"lambda_init": DEFAULT_LAMBDA_INIT, **learner_params(path)})

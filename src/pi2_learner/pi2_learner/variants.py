"""What a variant is, in one place: :data:`VARIANTS` (its learner, labels, whether it needs the
basis and uses per-step costs), the options it takes (its learner's ``__init__`` keyword
parameters, whose defaults are the only ones) and their construction with checked options.

Every variant takes the common options (K, λ_init, h, seed, θ_init); ``decay`` is PI^BB's, the
eigenvalue floors and ``covariance_learning_rate`` are the CMA variants' (PI²-CMA, PI^BB-CMA),
``reuse`` (R rollouts of earlier updates, see ``learner``) the PI² family's: not cma-es's or
lq-cma-es's, whose pycma update (evolution paths, step size) assumes the samples it is told are its
own generation's.
An option given to a variant that does not take it is an error naming the options the variant
does take (:func:`check_options`).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmp_executor.task import read_params_file
from pi2_msgs_py.params import ParamSpec

from .cma_es import CmaEs
from .learner import DEFAULT_FLOOR, Learner
from .lq_cma_es import LqCmaEs
from .pi2 import Pi2
from .pi2_cma import Pi2Cma
from .pibb import PiBb
from .pibb_cma import PiBbCma

__all__ = [
    "Variant",
    "VARIANTS",
    "DEFAULT_VARIANT",
    "unknown_variant",
    "DEFAULT_LAMBDA_INIT",
    "LEARNER_OPTIONS",
    "TASK_FILE_OPTIONS",
    "options_of",
    "takers_of",
    "check_options",
    "variant_options",
    "learner_settings",
    "task_file_options",
    "make_learner",
]

DEFAULT_LAMBDA_INIT = 100.0  # λ_init of the paper's tasks (Σ_init = λ_init·I); config/*.yaml set it too


@dataclass(frozen=True)
class Variant:
    """What a variant is: its learner (whose ``__init__`` keyword parameters are its options, with
    their defaults, and whose class says whether it needs the basis and uses per-step costs), and
    its labels (``label`` in text, ``math_label`` in plots).  ``in_paper``: one of the paper's four
    (CMA-ES is the baseline)."""

    name: str
    learner: type[Learner]
    label: str
    math_label: str
    in_paper: bool = True

    @property
    def needs_basis(self) -> bool:
        """Built with the DMP's forcing basis g (N, J, D)."""
        return self.learner.needs_basis

    @property
    def per_step_costs(self) -> bool:
        """Its update uses the per-step costs C (K, N); False: only the totals J_k (a black box)."""
        return self.learner.per_step_costs

    @property
    def options(self) -> tuple[str, ...]:
        """The options it takes, in the order of :data:`LEARNER_OPTIONS`."""
        takes = self.learner.option_defaults()
        return tuple(n for n in LEARNER_OPTIONS if n in takes)


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("pi2", Pi2, "PI²", r"PI$^2$"),
        Variant("pi2-cma", Pi2Cma, "PI²-CMA", r"PI$^2$-CMA"),
        Variant("pibb", PiBb, "PI^BB", r"PI$^{BB}$"),
        Variant("pibb-cma", PiBbCma, "PI^BB-CMA", r"PI$^{BB}$-CMA"),
        Variant("cma-es", CmaEs, "CMA-ES", "CMA-ES", in_paper=False),
        Variant("lq-cma-es", LqCmaEs, "lq-CMA-ES", "lq-CMA-ES", in_paper=False),
    )
}
assert all(v.learner.variant == name for name, v in VARIANTS.items())
DEFAULT_VARIANT = "pibb-cma"


def _default(name: str) -> Any:
    """An option's default: the learners' own (``__init__``); λ_init, which a learner requires, the paper's."""
    if name == "lambda_init":
        return DEFAULT_LAMBDA_INIT
    for v in VARIANTS.values():
        takes = v.learner.option_defaults()
        if name in takes:
            return takes[name]
    raise KeyError(name)


def _option(name: str, type_: str, description: str, low=None, high=None, **kw) -> ParamSpec:
    """The option's spec; its description names the variants that take it, unless all do."""
    takers = [n for n, v in VARIANTS.items() if name in v.learner.option_defaults()]
    if len(takers) < len(VARIANTS):
        description = f"{', '.join(takers)}: {description}"
    return ParamSpec(name, type_, _default(name), description, low, high, **kw)


_BIG = 10**6
#: Every learner option, in the order a run's configuration lists them: its type and range (the
#: learner node's parameter, :mod:`.node_params`) and its default (the learners' own).  Which
#: variants take an option is their learners' business (:func:`options_of`, :func:`takers_of`).
LEARNER_OPTIONS: dict[str, ParamSpec] = {
    o.name: o
    for o in (
        _option("n_rollouts", "integer", "K rollouts per update (one noiseless)", 2, _BIG),
        _option("lambda_init", "double", "initial exploration: Σ_init = λ_init·I", 0.0, 1e300, low_open=True),
        _option("h", "double", "eliteness h of the probabilities exp(−h·normalised cost)", 0.0, 1e9, low_open=True),
        _option("decay", "double", "exploration decay Σ ← decay·Σ per update", 0.0, 1.0, low_open=True),
        _option(
            "eigenvalue_floor",
            "double",
            f"absolute lower bound of Σ's eigenvalues (default {DEFAULT_FLOOR:g}·λ_init)",
            0.0,
            1e300,
            low_open=True,
        ),
        _option(
            "eigenvalue_floor_relative",
            "double",
            "lower bound of Σ's eigenvalues relative to its largest (Stulp & Sigaud; 0: the absolute floor only)",
            0.0,
            1.0,
            high_open=True,
        ),
        _option(
            "covariance_learning_rate",
            "double",
            "c in (0, 1]: Σ ← (1 − c)·Σ + c·Σ_new before the bound (1: the paper's update)",
            0.0,
            1.0,
            low_open=True,
        ),
        _option(
            "quadratic_model",
            "bool",
            "after each update, move the mean to the minimum of a quadratic fitted to the rollouts evaluated "
            "so far (within a trust region; off: the paper's update)",
        ),
        _option(
            "trajectory_model",
            "bool",
            "after each update, move the mean to the minimum of a model of the per-time-step costs (a "
            "quadratic per step in the DMP's state there, summed through its linearity in θ; within a trust "
            "region; off: the paper's update)",
        ),
        _option(
            "reuse",
            "integer",
            "R best rollouts of earlier updates reused in each update beside its K new ones, never "
            "executed again (0: the paper's update; not cma-es: pycma's update assumes its own generation)",
            0,
            _BIG,
        ),
        _option("seed", "integer", "seed of the numpy Generator (same seed, same costs)", 0, 2**63 - 1),
        _option("theta_init", "double_array", "initial mean θ, J·D values (default zeros)"),
    )
}
assert all(set(v.learner.option_defaults()) <= set(LEARNER_OPTIONS) for v in VARIANTS.values())
#: the learner options a task file may set beside its task (the seed is the run's)
TASK_FILE_OPTIONS = tuple(n for n in LEARNER_OPTIONS if n != "seed")


def unknown_variant(variant: str, what: str = "variant", extra: tuple[str, ...] = ()) -> str:
    """``"--variant must be one of …; got 'pibbcma' (did you mean 'pibb-cma'?)"``: the message for
    a name that is not a variant (``extra``: other accepted words, such as 'all')."""
    allowed = [*VARIANTS, *extra]
    near = difflib.get_close_matches(variant.lower(), allowed, n=1, cutoff=0.6)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return (
        f"{what} must be one of {', '.join(VARIANTS)}{' or ' + repr(extra[0]) if extra else ''}; got {variant!r}{hint}"
    )


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(unknown_variant(variant))


def options_of(variant: str) -> tuple[str, ...]:
    """The names of the options ``variant`` takes, in table order."""
    _check_variant(variant)
    return VARIANTS[variant].options


def takers_of(option: str) -> tuple[str, ...]:
    """The variants that take ``option``, in the order of :data:`VARIANTS`."""
    return tuple(n for n, v in VARIANTS.items() if option in v.options)


def check_options(variant: str, options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` as a dict if ``variant`` takes every one of them; ValueError naming the first that
    it does not take (or that no variant knows) and the options it takes."""
    takes = options_of(variant)
    for name in options:
        if name not in takes:
            who = (
                f"is an option of {', '.join(takers_of(name))} only"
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


def make_learner(variant: str, *, n_params: int, n_steps: int = 100, basis=None, state_map=None, **options) -> Learner:
    """A learner of ``variant`` (one of ``VARIANTS``) with ``options`` (see ``LEARNER_OPTIONS``;
    ``lambda_init`` is required).  ``basis`` (N, J, D) is needed by the variants whose learner
    ``needs_basis`` (pi2, pi2-cma); ``state_map`` (a :class:`~.trajectory_model.StateMap`) by
    ``trajectory_model``."""
    options = check_options(variant, {k: v for k, v in options.items() if v is not None})
    if "lambda_init" not in options:
        raise ValueError("lambda_init (the initial exploration, Σ_init = λ_init·I) is required")
    if VARIANTS[variant].needs_basis:
        if basis is None:
            raise ValueError(f"variant {variant!r} needs basis (N, J, D), the DMP's forcing basis")
        options["basis"] = basis
    if options.get("trajectory_model"):
        options["state_map"] = state_map
    seed: int | np.random.Generator | None = options.pop("seed", None)
    return VARIANTS[variant].learner(n_params=n_params, n_steps=n_steps, seed=seed, **options)


def learner_settings(path) -> dict[str, Any]:
    """The learner options a task file (``config/*.yaml``) sets beside its task (``lambda_init``,
    ``eigenvalue_floor``, ``theta_init`` …: :data:`TASK_FILE_OPTIONS`), for all variants."""
    flat = read_params_file(path)
    return {k: flat[k] for k in TASK_FILE_OPTIONS if k in flat}


def task_file_options(path, variant: str) -> dict[str, Any]:
    """The learner options a task file (``config/*.yaml``; or its learner settings, a mapping) sets
    beside its task, for ``variant``: λ_init (default :data:`DEFAULT_LAMBDA_INIT`) and the file's other
    settings that the variant takes (the first step of :func:`pi2_learner.options.resolve_options`)."""
    settings = dict(path) if isinstance(path, Mapping) else learner_settings(path)
    return variant_options(variant, {"lambda_init": DEFAULT_LAMBDA_INIT, **settings})

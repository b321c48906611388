"""The learners by name, and their construction with validated arguments."""
from __future__ import annotations

import numpy as np

from .cma_es import CmaEs
from .learner import Learner
from .pi2 import Pi2
from .pi2_cma import Pi2Cma
from .pibb import PiBb
from .pibb_cma import PiBbCma

__all__ = ["VARIANTS", "make_learner"]

VARIANTS: dict[str, type[Learner]] = {
    "pi2": Pi2,
    "pi2-cma": Pi2Cma,
    "pibb": PiBb,
    "pibb-cma": PiBbCma,
    "cma-es": CmaEs,
}


def make_learner(
    variant: str,
    *,
    n_params: int,
    n_steps: int = 100,
    n_rollouts: int = 100,
    lambda_init: float,
    h: float = 10.0,
    theta_init=None,
    seed: int | np.random.Generator | None = None,
    basis=None,
    decay: float = 0.99,
    eigenvalue_floor: float | None = None,
    eigenvalue_floor_relative: float | None = None,
) -> Learner:
    """A learner of ``variant`` (one of ``VARIANTS``).  ``basis`` (N, J, D) is needed by pi2 and pi2-cma."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")
    common = dict(n_params=n_params, n_steps=n_steps, n_rollouts=n_rollouts, lambda_init=lambda_init,
                  h=h, theta_init=theta_init, seed=seed)
    if variant == "pi2":
        if basis is None:
            raise ValueError("variant 'pi2' needs basis (N, J, D), the DMP's forcing basis")
        return Pi2(basis=basis, **common)
    if variant == "pibb":
        return PiBb(decay=decay, **common)
    if variant == "pi2-cma":
        if basis is None:
            raise ValueError("variant 'pi2-cma' needs basis (N, J, D), the DMP's forcing basis")
        return Pi2Cma(basis=basis, eigenvalue_floor=eigenvalue_floor,
                      eigenvalue_floor_relative=eigenvalue_floor_relative, **common)
    if variant == "pibb-cma":
        return PiBbCma(eigenvalue_floor=eigenvalue_floor, eigenvalue_floor_relative=eigenvalue_floor_relative,
                       **common)
    return CmaEs(**common)

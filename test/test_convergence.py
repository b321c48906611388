"""pi2_learner/convergence.py: the paper's convergence of a cost curve and the first update within a
tolerance of a reference, against their definitions."""

from __future__ import annotations

import numpy as np

from pi2_learner.convergence import convergence, first_within


def _settled_by_definition(c, change=0.01):
    for u in range(1, len(c)):
        if all(abs(c[v] - c[v - 1]) < change * abs(c[v - 1]) for v in range(u, len(c))):
            return u
    return None


def test_convergence_geometric_then_flat():
    """c_u = 100·0.9^u for u ≤ 40, flat after: 95 % reached at u = 29 (0.9^29 = 0.047 ≤ 0.05 <
    0.9^28 = 0.052); the 10 % steps stop after u = 40, so it has settled from u = 41."""
    c = [100 * 0.9 ** min(u, 40) for u in range(80)]
    r = convergence(c)
    assert r.decrease_95 == 29 == next(u for u in range(80) if c[u] <= 0.05 * c[0])
    assert r.settled_1pct == 41 == _settled_by_definition(c)
    assert r.update == 29


def test_convergence_settles_without_95_percent():
    """A rhythmic-like curve: rises, then decays slowly toward 60 % of the start, settling."""
    u = np.arange(300)
    c = 100 * (0.6 + 0.8 * np.exp(-u / 10.0) - 0.4 * np.exp(-u / 2.0))
    r = convergence(c)
    assert r.decrease_95 is None
    want = _settled_by_definition(list(c))
    assert want is not None and r.settled_1pct == want and r.update == want
    # the 1 % changes stop exactly there
    rel = np.abs(np.diff(c)) / c[:-1]
    assert rel[want - 2] >= 0.01 and np.all(rel[want - 1 :] < 0.01)


def test_convergence_never():
    c = [100.0 * (1 + 0.5 * (-1) ** u) for u in range(50)]  # oscillates by ±50 %
    r = convergence(c)
    assert r == type(r)(None, None, None)
    # a curve whose last step is a big change has not settled
    c2 = [100.0] * 20 + [50.0]
    assert convergence(c2).settled_1pct is None


def test_convergence_takes_the_earlier_criterion():
    c = [100.0] + [100.0 * 0.5**u for u in range(1, 6)] + [1.0] * 10  # 95 % at u = 5 (3.125)
    r = convergence(c)
    assert r.decrease_95 == 5
    assert r.settled_1pct == _settled_by_definition(c) == 7  # the change into u = 6 is 3.125 → 1
    assert r.update == 5
    flat_early = [100.0, 99.5, 99.2, 99.0]
    r = convergence(flat_early)
    assert r.settled_1pct == 1 and r.decrease_95 is None and r.update == 1


def test_convergence_thresholds_are_parameters():
    c = [100.0, 80.0, 59.5, 59.0, 58.9]
    assert convergence(c, decrease=0.4).decrease_95 == 2
    assert convergence(c, change=0.02).settled_1pct == 3


def test_first_within():
    c = [10.0, 5.0, 2.2, 2.05, 2.01, 2.0]
    assert first_within(c, 2.0, 0.05) == 3
    assert first_within(c, 2.0, 0.01) == 4
    assert first_within(c, 2.0, 0.0) == 5
    assert first_within(c, 1.0, 0.5) is None

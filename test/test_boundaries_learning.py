"""The learning side at its edges, from the definitions:

* one learning run (learning_run.py) of U updates is exactly U + 1 iterations, the last the mean
  alone; U ≥ 1; a cost matrix one row short, or with one non-finite row, is refused and changes
  nothing (the iteration stays open, the learner untouched);
* the learners' options at the edges of their ranges: K ≥ 2 (≥ 4 for cma-es), decay in (0, 1],
  the relative eigenvalue bound in [0, 1), the absolute floor > 0;
* Σ's eigenvalue bound max(a, r·λ_max): an eigenvalue on the bound is kept, one just below raised;
* convergence (convergence.py): c_u ≤ 0.05·c_0 counts, a change of exactly 1 % does not settle,
  c_u ≤ (1 + tol)·J* counts as within;
* reuse (learner.py): the kept rollouts are the R lowest totals of the last update's K + R, at one
  step either side of the R-th lowest (ties: the earlier row), never more than R.
"""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest

from pi2_learner import make_learner
from pi2_learner.convergence import convergence, first_within
from pi2_learner.learner import floor_eigenvalues
from pi2_learner.learning_run import LearningRun


def _run(updates, variant="pibb-cma", K=4):
    task = H.cached_task("discrete_2d")
    return task, LearningRun(task, variant, updates=updates, options={"n_rollouts": K, "lambda_init": 10.0, "seed": 3})


@pytest.mark.parametrize("updates", [0, -1, 1.5, True])
def test_a_run_of_fewer_than_one_update_is_refused(updates):
    with pytest.raises(ValueError, match="updates must be an integer >= 1"):
        _run(updates)


@pytest.mark.parametrize("updates", [1, 2])
def test_a_run_of_u_updates_is_u_plus_one_iterations_the_last_the_mean_alone(updates):
    task, run = _run(updates)
    shapes = []
    while not run.done:
        s = run.next_samples()
        shapes.append(s.shape)
        if len(shapes) == updates + 1:
            np.testing.assert_array_equal(s, run.learner.mean[None])
        run.tell(task.evaluate(s)[1])
    assert shapes == [(4, task.n_params)] * updates + [(1, task.n_params)]
    assert run.completed_updates == updates and len(run.costs) == updates + 1
    with pytest.raises(RuntimeError, match="the run is done"):
        run.next_samples()


@pytest.mark.parametrize("bad", ["one row short", "one row more", "a NaN row", "an inf entry"])
def test_an_incomplete_or_non_finite_cost_matrix_changes_nothing(bad):
    task, run = _run(3)
    s = run.next_samples()
    costs = task.evaluate(s)[1]
    mean, cov = run.learner.mean.copy(), run.learner.covariance.copy()
    wrong = {
        "one row short": costs[:-1],
        "one row more": np.vstack([costs, costs[:1]]),
        "a NaN row": np.vstack([costs[:-1], np.full((1, costs.shape[1]), np.nan)]),
        "an inf entry": np.where(np.arange(costs.size).reshape(costs.shape) == 7, np.inf, costs),
    }[bad]
    with pytest.raises(ValueError, match="costs must"):
        run.tell(wrong)
    np.testing.assert_array_equal(run.learner.mean, mean)
    np.testing.assert_array_equal(run.learner.covariance, cov)
    assert run.costs == [] and run.completed_updates == 0
    step = run.tell(costs)  # the iteration is still open: the complete matrix closes it
    assert step.iteration == 0 and run.completed_updates == 1


# -- the learners' options -----------------------------------------------------------------------
def _make(variant, **options):
    kwargs = {"lambda_init": 1.0, **options}
    return make_learner(variant, n_params=4, n_steps=5, basis=np.ones((5, 2, 2)), **kwargs)


@pytest.mark.parametrize(
    "variant, options, ok",
    [
        ("pibb", {"n_rollouts": 1}, False),
        ("pibb", {"n_rollouts": 2}, True),
        ("cma-es", {"n_rollouts": 3}, False),
        ("cma-es", {"n_rollouts": 4}, True),
        ("pibb", {"decay": 0.0}, False),
        ("pibb", {"decay": 1e-9}, True),
        ("pibb", {"decay": 1.0}, True),
        ("pibb", {"decay": 1.0 + 1e-9}, False),
        ("pibb-cma", {"eigenvalue_floor_relative": 0.0}, True),
        ("pibb-cma", {"eigenvalue_floor_relative": 1.0 - 1e-9}, True),
        ("pibb-cma", {"eigenvalue_floor_relative": 1.0}, False),
        ("pibb-cma", {"eigenvalue_floor_relative": -1e-9}, False),
        ("pi2-cma", {"eigenvalue_floor": 0.0}, False),
        ("pi2-cma", {"eigenvalue_floor": 1e-300}, True),
        ("pi2-cma", {"eigenvalue_floor": -1e-9}, False),
        ("pibb", {"lambda_init": 0.0}, False),
        ("pibb", {"h": 0.0}, False),
        ("pibb", {"h": 1e-9}, True),
    ],
)
def test_learner_options_at_the_edges_of_their_ranges(variant, options, ok):
    ((name, value),) = options.items()
    if ok:
        assert getattr(_make(variant, **options), name) == value
    else:
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            _make(variant, **options)


def _numeric_options():
    from pi2_learner.variants import LEARNER_OPTIONS, takers_of

    return [
        (spec, v)
        for spec in LEARNER_OPTIONS.values()
        if spec.type in ("integer", "double") and spec.name != "seed"
        for v in takers_of(spec.name)
        if (spec.name, v) != ("n_rollouts", "cma-es")  # pycma's own K >= 4: tested above
    ]


@pytest.mark.parametrize("spec, variant", _numeric_options(), ids=lambda x: getattr(x, "name", x))
def test_the_option_table_and_the_learner_refuse_the_same_values(spec, variant):
    """A learner option's table range (the learner node's parameter, preflight) is the learner's own:
    at each bound and the nearest values beyond and within it, both accept or both refuse.  (The
    table's upper caps of counts and scales, 10⁶ rollouts, h ≤ 1e9, are the node's sanity limits; the
    bounds compared are the lower ones and the upper ones of rates and fractions, ≤ 1.)"""
    from pi2_msgs_py.params import ParamError, check_value

    step = (lambda x, d: int(x) + d) if spec.type == "integer" else (lambda x, d: float(np.nextafter(x, d * np.inf)))
    values = []
    for bound, inward in ((spec.low, +1), (spec.high if spec.high is not None and spec.high <= 1 else None, -1)):
        if bound is not None:
            values += [bound, step(bound, inward), step(bound, -inward)]
    if variant == "cma-es" and spec.name == "n_rollouts":
        values = [v for v in values if v >= 4]  # pycma's own lower bound, checked above
    assert values
    for value in values:
        try:
            check_value(spec, int(value) if spec.type == "integer" else float(value))
            table_ok = True
        except ParamError:
            table_ok = False
        try:
            _make(variant, **{spec.name: value})
            learner_ok = True
        except ValueError:
            learner_ok = False
        assert table_ok == learner_ok, f"{variant} {spec.name}={value!r}: table {table_ok}, learner {learner_ok}"


@pytest.mark.parametrize("relative", [0.0, 0.1])
def test_an_eigenvalue_on_the_bound_is_kept_one_just_below_is_raised(relative):
    rng = np.random.default_rng(1)
    Q = np.linalg.qr(rng.normal(size=(4, 4)))[0]
    top = 8.0
    bound = max(0.5, relative * top)
    for low, kept in ((bound, True), (bound * (1 + 1e-6), True), (bound * (1 - 1e-6), False)):
        vals = np.array([low, 2.0, 4.0, top])
        cov = (Q * vals) @ Q.T
        out = floor_eigenvalues(cov, 0.5, relative)
        got = np.linalg.eigvalsh(out)
        if kept:
            np.testing.assert_allclose(out, 0.5 * (cov + cov.T), rtol=0, atol=1e-12)
        else:
            assert got[0] == pytest.approx(bound, rel=1e-12)
        np.testing.assert_allclose(got[1:], vals[1:], rtol=1e-12)
        assert got[0] >= bound * (1 - 1e-12)


# -- convergence -----------------------------------------------------------------------------------
def test_a_95_percent_decrease_counts_at_its_value_not_just_above():
    at = (1.0 - 0.95) * 100.0
    assert convergence([100.0, 50.0, at, 1.0]).decrease_95 == 2
    assert convergence([100.0, 50.0, at * (1 + 1e-9), 1.0]).decrease_95 == 3
    assert convergence([100.0, 50.0, at * (1 + 1e-9)]).decrease_95 is None


def test_a_change_of_exactly_one_percent_does_not_settle_just_below_does():
    # the last change: from 100 to 99 (exactly 1 %) or to 99 + δ (just below 1 %)
    assert convergence([200.0, 100.0, 99.0]).settled_1pct is None
    assert convergence([200.0, 100.0, 99.0 + 1e-6]).settled_1pct == 2
    assert convergence([200.0, 100.0, 101.0]).settled_1pct is None  # either sign
    assert convergence([200.0, 100.0, 101.0 - 1e-6]).settled_1pct == 2


def test_within_a_tolerance_of_the_optimum_at_its_value_not_just_above():
    J = 3.0
    at = (1.0 + 0.01) * J
    assert first_within([10.0, at, J], J, 0.01) == 1
    assert first_within([10.0, at * (1 + 1e-9), J], J, 0.01) == 2
    assert first_within([10.0, at * (1 + 1e-9)], J, 0.01) is None


def test_a_non_finite_cost_of_the_final_evaluation_is_refused_too():
    """Iteration U (the mean alone) updates no learner, so the run itself must refuse it."""
    task, run = _run(1)
    s = run.next_samples()
    run.tell(task.evaluate(s)[1])
    final = run.next_samples()
    costs = task.evaluate(final)[1]
    with pytest.raises(ValueError, match="costs must be finite"):
        run.tell(np.where(np.arange(costs.shape[1]) == 3, np.nan, costs))
    assert not run.done and len(run.costs) == 1
    assert run.tell(costs).final and run.done and np.isfinite(run.costs).all()


# -- reuse: the R lowest totals of the last update's K + R (learner.Learner._keep_best) ------------------------
def _reuse_learner(r=2):
    return make_learner("pibb", n_params=3, n_steps=5, n_rollouts=4, lambda_init=1.0, reuse=r, seed=1)


def _tell_totals(lr, totals):
    samples = lr.ask()
    costs = np.zeros((len(totals), 5))
    costs[:, -1] = totals  # the totals exactly
    lr.tell(samples, costs)
    return [tuple(o) for o in lr.kept[2].tolist()]


def test_the_kept_rollouts_at_one_step_either_side_of_the_rth_lowest_total():
    """R = 2 of totals (2, 1, x, 5): x one step below 2 is kept instead of rollout 0, one step above
    is not; equal, the earlier row is (the order the update sees them: the K new by rollout, then the
    kept ones), so that a run is reproducible."""
    for x, kept in ((2.0, [(0, 1), (0, 0)]), (float(np.nextafter(2.0, 0)), [(0, 1), (0, 2)]),
                    (float(np.nextafter(2.0, 3)), [(0, 1), (0, 0)])):  # fmt: skip
        assert _tell_totals(_reuse_learner(), [2.0, 1.0, x, 5.0]) == kept, x
    # a new rollout whose total equals a kept one's comes first: the new one stays
    lr = _reuse_learner()
    _tell_totals(lr, [2.0, 1.0, 3.0, 5.0])  # keeps (0, 1) at 1.0 and (0, 0) at 2.0
    assert _tell_totals(lr, [9.0, 2.0, 9.0, 9.0]) == [(0, 1), (1, 1)]
    assert _tell_totals(lr, [9.0, 9.0, float(np.nextafter(1.0, 0)), 9.0]) == [(2, 2), (0, 1)]


@pytest.mark.parametrize("r", [1, 3, 4, 5])
def test_the_reuse_buffer_holds_min_r_rows_never_more(r):
    """R up to and beyond K: the first update keeps min(R, K) of its K rows, later ones R of K + R'."""
    lr = _reuse_learner(r)
    assert len(_tell_totals(lr, [4.0, 3.0, 2.0, 1.0])) == min(r, 4)
    assert len(_tell_totals(lr, [8.0, 7.0, 6.0, 5.0])) == min(r, 4 + min(r, 4))
    assert lr.reused_origins.shape == (min(r, 4), 2)  # the second update reused what the first kept

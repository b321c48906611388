"""lq-cma-es (pycma's surrogate-assisted CMA-ES behind the ask/tell contract): the points it has
executed and its strategy equal pycma's own loop (``SurrogatePopulation`` + ``es.tell`` + the
injection of the model's optimum, as ``cma.fmin_lq_surr2``) bit for bit, whatever K; a resume
mid-generation continues exactly; its points are ``cma.fmin_lq_surr2``'s own; every executed
rollout counted (the mean's included); its rows may come back in any order; options and option
values refused with a message; through ROS the same costs as in process, recorded and read back by the analysis."""

from __future__ import annotations

import json
from pathlib import Path

import cma
import numpy as np
import pytest
from cma import fitness_models
from pipeline_helpers import through_ros_and_in_process

from dmp_executor.task import load_task
from pi2_analysis import load_run
from pi2_learner.cma_es import pycma_options
from pi2_learner.variants import check_options, make_learner

ROOT = Path(__file__).resolve().parent.parent
P, N, LAM, SEED = 6, 4, 2.0, 5
_H = (lambda a: a @ a.T + np.eye(P))(np.random.default_rng(0).standard_normal((P, P)))


def _costs(samples: np.ndarray) -> np.ndarray:
    """Per-step costs (K, N) of a rotated quadratic, its total spread evenly over the steps."""
    d = samples - 1.0
    return np.repeat((np.einsum("kp,pq,kq->k", d, _H, d) + 1.0)[:, None] / N, N, axis=1)


def _total(x) -> float:
    return float(_costs(np.asarray(x, dtype=float)[None]).sum(axis=1)[0])


def _pycma_loop(generations: int):
    """pycma's own lq-CMA-ES loop (fmin_lq_surr2 without restarts) from the learner's seed: the points
    it evaluates, in order, and its strategy."""
    rng = np.random.default_rng(SEED)
    es = cma.CMAEvolutionStrategy(np.zeros(P), np.sqrt(LAM), pycma_options(rng, None))
    seen: list[np.ndarray] = []

    def fitness(x):
        seen.append(np.array(x, dtype=float))
        return _total(x)

    surrogate = fitness_models.SurrogatePopulation(fitness)
    for _ in range(generations):
        X = es.ask()
        es.tell(X, surrogate(X))
        es.inject([surrogate.model.xopt])
    es.ask()  # the next generation, as the learner has asked it (pycma may refresh C's decomposition)
    return seen, es, surrogate.model


def _learner(K: int):
    return make_learner("lq-cma-es", n_params=P, n_steps=N, n_rollouts=K, lambda_init=LAM, seed=SEED)


@pytest.mark.parametrize("K", [2, 4, 10, 30])
def test_the_update_is_pycmas_own_loop(K):
    """After G generations: the same mean, step size, C and model data as pycma's loop; with K = 2
    (one point per iteration) the executed points are pycma's evaluations in its order."""
    G = 25
    seen, es, model = _pycma_loop(G)
    learner = _learner(K)
    executed = []
    while learner.es.countiter < G:
        s = learner.ask()
        np.testing.assert_array_equal(s[0], learner.es.mean)  # row 0: the mean, the noiseless rollout
        executed += list(s[1 : 1 + len(learner._rows)])
        learner.tell(s, _costs(s))
    assert learner.surrogate.evaluations == len(seen)  # pycma asked for the same number of costs
    np.testing.assert_array_equal(learner.es.mean, es.mean)
    np.testing.assert_array_equal(learner.mean, es.mean)
    assert learner.es.sigma == es.sigma
    np.testing.assert_array_equal(learner.es.C, es.C)
    np.testing.assert_array_equal(learner.surrogate.model.X, model.X)  # the surrogate's data
    np.testing.assert_array_equal(learner.surrogate.model.F, model.F)
    if K == 2:
        assert len(executed) == len(seen)
        for a, b in zip(executed, seen):
            np.testing.assert_array_equal(a, b)
    else:  # evaluated ahead: every point pycma asked for was executed, some more were
        have = {x.tobytes() for x in executed}
        assert all(x.tobytes() in have for x in seen)
        assert len(executed) >= len(seen)


def test_the_executed_points_are_fmin_lq_surr2s_own():
    """pycma's ``cma.fmin_lq_surr2`` itself (no restarts, stopped by maxiter after G generations), from
    the learner's seed and options: with K = 2 the learner executes, besides the mean, exactly the
    points fmin_lq_surr2 evaluates, in its order, and ends with its mean, step size and C."""
    G = 20
    rng = np.random.default_rng(SEED)
    seen: list[np.ndarray] = []

    def fitness(x):
        seen.append(np.array(x, dtype=float))
        return _total(x)

    _, es = cma.fmin_lq_surr2(fitness, np.zeros(P), np.sqrt(LAM), {**pycma_options(rng, None), "maxiter": G})
    assert es.countiter == G
    es.ask()  # the next generation, as the learner has asked it
    learner = _learner(2)
    executed = []
    while learner.es.countiter < G:
        s = learner.ask()
        executed += list(s[1 : 1 + len(learner._rows)])
        learner.tell(s, _costs(s))
    assert len(executed) == len(seen) == learner.surrogate.evaluations == es.countevals
    for a, b in zip(executed, seen):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(learner.es.mean, es.mean)
    assert learner.es.sigma == es.sigma
    np.testing.assert_array_equal(learner.es.C, es.C)


@pytest.mark.parametrize("K", [2, 3, 7])
def test_every_executed_rollout_is_counted_the_means_included(K):
    """A learning run of lq-cma-es on a paper task: the rows the task executes (every iteration's K,
    the mean's row 0 among them, and the final evaluation) are the result's rollouts_executed, u·K + 1,
    as for every variant; they are pycma's evaluations plus at least one mean per iteration (rows
    evaluated ahead that pycma never asked for, or the mean repeated, are counted too)."""
    from pi2_learner.learning_run import LearningRun

    task = load_task(ROOT / "config" / "discrete_2d.yaml")
    U = 40
    run = LearningRun(task, "lq-cma-es", updates=U, options={"seed": 2, "n_rollouts": K, "lambda_init": 100.0})
    executed = 0
    while not run.done:
        samples = run.next_samples()
        executed += len(samples)
        _, c = task.evaluate(samples)
        run.tell(c)
    assert len(samples) == 1  # the last: the final evaluation, the mean alone
    conv = run.result().convergence
    assert executed == conv["rollouts_executed"] == U * K + 1
    assert executed >= run.learner.evaluations_used + U + 1
    assert run.learner.evaluations_used > 0


def test_a_resume_mid_generation_continues_exactly():
    a = _learner(3)
    for _ in range(7):  # 7 batches: inside a generation
        s = a.ask()
        a.tell(s, _costs(s))
    assert a._gen["evals"].evaluations > 0  # mid-generation indeed
    b = _learner(3)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    for _ in range(20):
        sa, sb = a.ask(), b.ask()
        np.testing.assert_array_equal(sa, sb)
        a.tell(sa, _costs(sa))
        b.tell(sb, _costs(sb))
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    assert b.rng is b.es.opts["randn"].rng


def test_rows_in_any_order_and_foreign_rows():
    a, b = _learner(4), _learner(4)
    for _ in range(12):
        sa, sb = a.ask(), b.ask()
        perm = np.array([2, 0, 3, 1])
        a.tell(sa, _costs(sa))
        b.tell(sb[perm], _costs(sb)[perm])
    np.testing.assert_array_equal(a.mean, b.mean)
    s = a.ask()
    s[1, 0] += 1e-9
    with pytest.raises(ValueError, match="lq-cma-es was told a sample it did not ask for"):
        a.tell(s, _costs(s))


@pytest.mark.parametrize(
    "options, message",
    [
        ({"reuse": 2}, r"option 'reuse' is an option of pi2, pi2-cma, pibb, pibb-cma only, not of variant 'lq-cma-es'"),
        ({"covariance_learning_rate": 0.3}, r"option 'covariance_learning_rate' .* not of variant 'lq-cma-es'"),
        ({"decay": 0.9}, r"option 'decay' .* not of variant 'lq-cma-es'"),
        (
            {"quadratic_model": True},
            r"option 'quadratic_model' is an option of pibb-cma only, not of variant 'lq-cma-es'",
        ),
        ({"eigenvalue_floor": 1.0}, r"option 'eigenvalue_floor' .* not of variant 'lq-cma-es'"),
    ],
)
def test_options_it_does_not_take_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        check_options("lq-cma-es", options)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"n_rollouts": 2.5}, r"n_rollouts \(K\) must be an integer >= 2, got 2.5"),
        ({"n_rollouts": True}, r"n_rollouts \(K\) must be an integer >= 2, got True"),
        ({"lambda_init": 0.0}, r"lambda_init must be a finite number > 0, got 0.0"),
        ({"lambda_init": float("nan")}, r"lambda_init must be a finite number > 0"),
        ({"h": -1.0}, r"h must be a finite number > 0, got -1.0"),
        ({"theta_init": [1.0, 2.0]}, r"theta_init must have P = J·D = 6 finite values, got 2"),
    ],
)
def test_option_values_are_refused_with_a_message(options, message):
    kw = {"n_params": P, "n_steps": N, "n_rollouts": 3, "lambda_init": LAM, "seed": SEED, **options}
    with pytest.raises(ValueError, match=message):
        make_learner("lq-cma-es", **kw)


def test_a_state_of_another_variant_is_refused():
    other = make_learner("cma-es", n_params=P, n_steps=N, n_rollouts=5, lambda_init=LAM, seed=SEED)
    with pytest.raises(ValueError, match="state is of variant 'cma-es', this learner is 'lq-cma-es'"):
        _learner(3).load_state_dict(other.state_dict())


@pytest.mark.parametrize("K, ok", [(1, False), (2, True)])
def test_k_at_least_two(K, ok):
    if ok:
        _learner(K)
    else:
        with pytest.raises(ValueError, match=r"n_rollouts \(K\).*>= 2"):
            _learner(K)


@pytest.mark.ros
def test_pipeline_costs_equal_the_in_process_runner_and_the_recording(ros_env, tmp_path):
    bag = tmp_path / "run.mcap"
    ros, ref = through_ros_and_in_process(
        "lq-cma-es",
        {"n_rollouts": 3},
        env=ros_env,
        result=tmp_path / "result.json",
        updates=12,
        seed=3,
        extra=["--record", str(bag)],
    )
    assert ros["costs"] == ref.costs and ros["exploration"] == ref.exploration  # bit for bit
    assert ros["final_theta"] == ref.final_theta
    run = load_run(bag)
    assert run.variant == "lq-cma-es"
    assert run.costs.tolist() == ref.costs

"""The pure learning run (pi2_learner/learning_run.py) under both drivers: its records equal the plain
ask/evaluate/tell loop bit for bit, a resume from its JSON checkpoint (the learners' state_dict, cma-es
included) continues exactly, bad costs change nothing, the learner options are checked per variant,
and the start rule (start_gate.py) with time passed in."""

from __future__ import annotations

import json
import os
import stat

import core_helpers as H
import numpy as np
import pytest

from pi2_learner.learning_run import CheckpointError, LearningRun, format_duration, read_checkpoint, resume_point
from pi2_learner.start_gate import StartGate
from pi2_learner.variants import (
    DEFAULT_LAMBDA_INIT,
    LEARNER_OPTIONS,
    VARIANTS,
    check_options,
    make_learner,
    options_of,
    variant_options,
)

U, K = 6, 8
ALL = list(VARIANTS)


def _run(name="discrete_2d", variant="pibb-cma", updates=U, seed=0, **options):
    return LearningRun(
        H.cached_task(name),
        variant,
        updates=updates,
        options={"n_rollouts": K, "lambda_init": DEFAULT_LAMBDA_INIT, "seed": seed, **options},
    )


def _drive(run, stop_after=None):
    """The in-process driver; stops (like a kill) once ``stop_after`` updates are done."""
    while not run.done and (stop_after is None or run.completed_updates < stop_after):
        _, costs = run.task.evaluate(run.next_samples())
        run.tell(costs)
    return run


@pytest.mark.parametrize("variant", ALL)
def test_records_equal_the_plain_loop_bit_for_bit(variant):
    run = _drive(_run(variant=variant))
    ref = H.learning_loop(run.task, variant, updates=U, n_rollouts=K, lambda_init=DEFAULT_LAMBDA_INIT, seed=0)
    np.testing.assert_array_equal(run.costs, ref["costs"])
    np.testing.assert_array_equal(run.learner.mean, ref["mean"])
    assert len(run.costs) == len(run.exploration) == U + 1 and len(run.best_rollout_cost) == U
    assert all(b <= c for b, c in zip(run.best_rollout_cost, run.costs))
    res = run.result()
    assert res.costs == run.costs and res.final_theta == run.learner.mean.tolist()
    assert res.convergence["converged_at"] is None or 0 <= res.convergence["converged_at"] <= U


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("stop_after", [1, 3, U])
def test_a_resume_from_the_json_checkpoint_continues_exactly(variant, stop_after, tmp_path):
    whole = _drive(_run("rhythmic_2d", variant))
    part = _drive(_run("rhythmic_2d", variant), stop_after=stop_after)
    ck = tmp_path / "run.ckpt"
    part.save_checkpoint(ck)
    assert stat.S_IMODE(os.stat(ck).st_mode) == 0o600 and not (tmp_path / "run.ckpt.tmp").exists()
    resumed = _run("rhythmic_2d", variant, seed=12345)  # the seed is in the configuration ...
    with pytest.raises(CheckpointError, match="differs in seed"):
        resumed.resume(ck)
    resumed = _run("rhythmic_2d", variant)
    resumed.resume(ck)
    assert resumed.completed_updates == stop_after
    _drive(resumed)
    assert resumed.costs == whole.costs and resumed.exploration == whole.exploration
    assert resumed.best_rollout_cost == whole.best_rollout_cost
    assert resumed.learner.mean.tolist() == whole.learner.mean.tolist()


def test_cma_es_state_dict_continues_pycma_exactly():
    def make(seed):
        return make_learner("cma-es", n_params=6, n_steps=4, n_rollouts=7, lambda_init=2.0, seed=seed)

    def costs(s):
        return np.repeat(((s - 1.5) ** 2).sum(axis=1, keepdims=True), 4, axis=1)

    a = make(3)
    for _ in range(4):
        s = a.ask()
        a.tell(s, costs(s))
    state = json.loads(json.dumps(a.state_dict()))
    b = make(99)
    b.load_state_dict(state)
    for _ in range(5):
        sa, sb = a.ask(), b.ask()
        np.testing.assert_array_equal(sa, sb)
        a.tell(sa, costs(sa))
        b.tell(sb, costs(sb))
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    assert b.rng is b.es.opts["randn"].rng  # one random stream, not two


def test_bad_costs_change_nothing():
    good, bad = _drive(_run(), stop_after=2), _drive(_run(), stop_after=2)
    samples = bad.next_samples()
    _, costs = bad.task.evaluate(samples)
    before = (list(bad.costs), bad.learner.mean.copy())
    for wrong, msg in [
        (costs[:-1], "shape"),
        (np.where(np.arange(costs.size).reshape(costs.shape) == 5, np.nan, costs), "finite"),
    ]:
        with pytest.raises(ValueError, match=msg):
            bad.tell(wrong)
        assert bad.costs == before[0] and np.array_equal(bad.learner.mean, before[1])
    bad.tell(costs)
    _drive(bad)
    _drive(good)
    assert bad.costs == good.costs


def test_the_run_refuses_calls_out_of_order():
    run = _run(updates=1)
    with pytest.raises(RuntimeError, match="next_samples"):
        run.tell(np.zeros((K, run.task.n_steps)))
    with pytest.raises(RuntimeError, match="not done"):
        run.result()
    _drive(run)
    with pytest.raises(RuntimeError, match="done"):
        run.next_samples()


def test_checkpoint_errors_name_the_file_and_the_reason(tmp_path):
    bad = tmp_path / "garbage.ckpt"
    bad.write_bytes(b"\x80\x04not json")
    with pytest.raises(CheckpointError, match="cannot read the checkpoint .*garbage.ckpt"):
        read_checkpoint(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(CheckpointError, match="not a checkpoint of this version"):
        read_checkpoint(bad)
    ck = tmp_path / "a.ckpt"
    _drive(_run(variant="pibb"), stop_after=2).save_checkpoint(ck)
    other = _run(variant="pibb", updates=U + 1)
    with pytest.raises(CheckpointError, match=r"another run configuration \(differs in updates\)"):
        other.resume(ck)


def test_resume_point_is_said_in_one_way():
    assert resume_point(20, 60) == "20 of 60 updates done, continuing with update 21"
    assert resume_point(60, 60) == "all 60 updates done, continuing with the final evaluation"


def test_progress_line_estimates_the_time_left_from_the_pace():
    now = [100.0]
    run = LearningRun(
        H.cached_task("discrete_2d"),
        "pibb",
        updates=10,
        options={"n_rollouts": K, "lambda_init": 1.0, "seed": 0},
        clock=lambda: now[0],
    )
    for _ in range(4):  # 2.5 s per update
        _, c = run.task.evaluate(run.next_samples())
        now[0] += 2.5
        run.tell(c)
    assert run.time_left() == pytest.approx(6 * 2.5)
    line = run.progress_line()
    assert line.startswith("update 4/10: cost ") and line.endswith(f", {4 * K} rollouts, ~15 s left")
    run.record_robot_time(3, 0, 75.0)  # a robot's row: the line adds the robot time so far
    assert run.progress_line().endswith(f", {4 * K} rollouts, 1 min 15 s of robot time, ~15 s left")
    assert format_duration(125) == "2 min 05 s" and format_duration(3 * 3600 + 120) == "3 h 02 min"


# -- the learner options, per variant ------------------------------------------------------------
def test_an_option_the_variant_does_not_take_is_refused_naming_those_it_takes():
    with pytest.raises(ValueError) as info:
        _run(variant="pibb-cma", decay=0.5)
    msg = str(info.value)
    assert "'decay'" in msg and "pibb only, not of variant 'pibb-cma'" in msg
    for name in options_of("pibb-cma"):
        assert name in msg
    with pytest.raises(
        ValueError, match="'eigenvalue_floor' is an option of pi2-cma, pibb-cma only, not of variant 'pibb'"
    ):
        check_options("pibb", {"eigenvalue_floor": 0.1})
    with pytest.raises(
        ValueError, match="'sigma' is not a learner option, not of variant 'pi2'; 'pi2' takes n_rollouts"
    ):
        check_options("pi2", {"sigma": 0.1})


def test_every_variant_takes_the_common_options_and_only_its_own():
    common = {"n_rollouts", "lambda_init", "h", "seed", "theta_init"}
    cma = {"eigenvalue_floor", "eigenvalue_floor_relative", "covariance_learning_rate"}
    models = {"quadratic_model", "trajectory_model"}
    assert set(LEARNER_OPTIONS) == common | {"decay", "reuse"} | models | cma
    assert set(options_of("pibb")) == common | {"decay", "reuse"}
    assert set(options_of("pi2-cma")) == common | cma | {"reuse"}
    assert set(options_of("pibb-cma")) == common | cma | {"reuse"} | models
    assert set(options_of("pi2")) == common | {"reuse"}
    assert set(options_of("cma-es")) == common  # pycma's update: its own generation's samples only
    assert set(options_of("lq-cma-es")) == common
    # a task file's settings apply to the variants that take them
    settings = {"lambda_init": 5.0, "eigenvalue_floor": 0.01}
    assert variant_options("pibb", settings) == {"lambda_init": 5.0}
    assert variant_options("pibb-cma", settings) == settings


def test_a_variant_is_described_in_one_place_and_its_learner_keeps_the_description():
    """The options' defaults are the learners' own: a learner built without an option behaves as one
    built with the table's default, bit for bit; the basis is asked for exactly where the learner
    needs it; the node's and the reproduction's tables read the same descriptions."""
    from pi2_learner.node_params import LEARNER_PARAMS
    from pi2_reproduction.common import CMA_VARIANTS, NAMES, PI2_FAMILY

    task = H.cached_task("discrete_2d")
    for name, v in VARIANTS.items():
        assert v.learner.variant == name and NAMES[name] == v.label
        given = {o: LEARNER_OPTIONS[o].default for o in v.options if LEARNER_OPTIONS[o].default is not None}
        a = make_learner(name, n_params=task.n_params, n_steps=task.n_steps, basis=task.dmp.basis(), seed=3, **given)
        b = make_learner(
            name, n_params=task.n_params, n_steps=task.n_steps, basis=task.dmp.basis(), seed=3, lambda_init=100.0
        )
        assert a.option_values() == b.option_values()
        sa, sb = a.ask(), b.ask()
        assert np.array_equal(sa, sb)
        costs = task.evaluate(sa)[1]
        a.tell(sa, costs)
        b.tell(sb, costs)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.covariance, b.covariance)
        if v.needs_basis:
            with pytest.raises(ValueError, match=f"variant {name!r} needs basis"):
                make_learner(name, n_params=task.n_params, n_steps=task.n_steps, lambda_init=1.0)
        else:
            make_learner(name, n_params=task.n_params, n_steps=task.n_steps, lambda_init=1.0)
    assert {n for n, v in VARIANTS.items() if v.needs_basis} == {"pi2", "pi2-cma"}
    assert PI2_FAMILY == ("pi2", "pi2-cma", "pibb", "pibb-cma") and CMA_VARIANTS == ("pi2-cma", "pibb-cma")
    for name in ("n_rollouts", "lambda_init", "h", "decay", "eigenvalue_floor_relative", "theta_init"):
        assert LEARNER_PARAMS[name] == LEARNER_OPTIONS[name]  # the learner node declares the option itself
    assert LEARNER_OPTIONS["n_rollouts"].default == 100 and LEARNER_OPTIONS["decay"].default == 0.99


def test_the_run_configuration_lists_the_options_as_the_learner_resolved_them():
    run = _run(variant="pibb-cma", seed=5)
    assert run.config["eigenvalue_floor"] == pytest.approx(1e-9 * DEFAULT_LAMBDA_INIT)
    assert list(run.config)[3:] == list(options_of("pibb-cma"))
    assert run.config["eigenvalue_floor_relative"] == 0.01 and run.config["seed"] == 5
    assert _run(variant="pibb", decay=0.5).config["decay"] == 0.5


# -- the start rule ------------------------------------------------------------------------------
def test_start_gate_waits_for_subscribers_coordinator_and_watchers():
    gate = StartGate(expected=3, watchers=1, start_timeout=0.0, now=0.0)
    assert not gate.check(subscribers=3, coordinators=0, watchers=1, now=1.0).start
    assert not gate.check(subscribers=3, coordinators=1, watchers=0, now=2.0).start
    said = gate.check(subscribers=2, coordinators=1, watchers=1, now=6.0)
    assert not said.start
    assert said.message == "waiting: 2/3 subscriber(s) of 'rollouts', 1 coordinator(s), 1/1 watcher(s)"
    assert gate.check(subscribers=2, coordinators=1, watchers=1, now=7.0).message == ""  # every 5 s only
    assert not gate.check(subscribers=2, coordinators=1, watchers=1, now=10**6).start  # 0: no limit
    ok = gate.check(subscribers=3, coordinators=1, watchers=1, now=10**6 + 1)
    assert ok.start and ok.message == ""


def test_start_gate_starts_without_late_executors_after_the_timeout_never_without_the_coordinator():
    gate = StartGate(expected=3, watchers=0, start_timeout=2.0, now=0.0)
    assert not gate.check(subscribers=1, coordinators=1, watchers=0, now=1.9).start
    assert not gate.check(subscribers=1, coordinators=0, watchers=0, now=50.0).start
    d = gate.check(subscribers=2, coordinators=1, watchers=0, now=50.0)
    assert d.start and d.message.startswith("starting with 2/3 subscriber(s) of 'rollouts' after 2 s (start_timeout)")
    assert gate.started and gate.check(subscribers=0, coordinators=0, watchers=0, now=51.0).start


def test_progress_is_said_every_n_updates_and_on_a_robot_run_at_least_every_10_s():
    from pi2_learner.learning_run import ProgressPace

    pace = ProgressPace(every=50, seconds=10.0, now=0.0)
    assert pace.after_update(1, 0, robot=True, now=1.0)  # update 0: always
    assert not pace.after_update(2, 1, robot=True, now=5.0)
    assert not pace.between_updates(robot=True, now=10.9)
    assert pace.between_updates(robot=True, now=11.0)  # 10 s since the last line, mid-iteration
    assert not pace.between_updates(robot=True, now=12.0)
    assert pace.after_update(3, 2, robot=True, now=21.5)  # between two updates 10 s passed
    assert pace.after_update(50, 49, robot=True, now=22.0)  # every 50 updates
    kinematic = ProgressPace(every=50, seconds=10.0, now=0.0)
    assert not kinematic.after_update(2, 1, robot=False, now=100.0)  # by updates only
    assert not kinematic.between_updates(robot=False, now=100.0)
    assert not ProgressPace(every=50, seconds=0.0, now=0.0).between_updates(robot=True, now=1e6)  # 0: off

"""Cost plug-ins (cost_plugins.py), the one table of task fields (task.py), the composable cost
terms (cost_terms.py, weighted_terms.py) and the example task config/reach_around_2d.yaml."""

from __future__ import annotations

import textwrap
from importlib import metadata
from pathlib import Path

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import AmplitudeCost, ViaPointCost
from dmp_executor.cost_plugins import ENTRY_POINT_GROUP, registered_costs
from dmp_executor.cost_terms import box_hinge, magnitude_hinge, region_hinge
from dmp_executor.optimum import NoExactOptimum, exact_optimum, known_optimum
from dmp_executor.task import TASK_FIELDS, Task, TaskError, load_task
from dmp_executor.weighted_terms import WeightedTerms
from pi2_learner.experiment import run_experiment
from pi2_learner.summary import summary_table

CONFIG = Path(__file__).resolve().parent.parent / "config"
PAPER = ("discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d")


def _thetas(task, seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 40, (9, task.n_params)), rng.normal(0, 40, (3, task.n_steps, task.n_params))


# -- the paper's costs are plug-ins, bit for bit ------------------------------------------------
@pytest.mark.parametrize("name", PAPER)
def test_paper_config_files_name_their_cost_and_cost_what_the_classes_cost(name):
    task = load_task(CONFIG / f"{name}.yaml")
    assert task.cost_name == ("via_point" if name.startswith("discrete") else "amplitude")
    assert task.to_params()["task.cost"] == task.cost_name
    p = task.params
    if task.kind == "discrete":  # the class constructed directly, as before the plug-ins
        direct = ViaPointCost(
            via_point=p["via_point"],
            via_time=p["via_time"],
            times=task.dmp.times,
            q_e=p["q_e"],
            r_e=p["r_e"],
            penalty=p["penalty"],
        )
    else:
        direct = AmplitudeCost(
            baseline=p["baseline"],
            amplitude=p["amplitude"],
            phases=task.dmp.phase(task.dmp.times),
            q_e=p["q_e"],
            r_e=p["r_e"],
            penalty=p["penalty"],
        )
    for theta in _thetas(task):
        r, c = task.evaluate(theta)
        np.testing.assert_array_equal(c, direct(r, theta))
    # a task without task.cost is the same task (recordings made before the plug-ins)
    old = {k: v for k, v in task.to_params().items() if k != "task.cost"}
    theta = _thetas(task)[0]
    np.testing.assert_array_equal(Task.from_params(old).evaluate(theta)[1], task.evaluate(theta)[1])


def test_builtin_costs_are_registered_as_entry_points():
    names = {ep.name: ep.value for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    assert names == {k: v for k, v in registered_costs().items() if k in names}
    assert {"via_point", "amplitude", "terms"} <= set(names), "dmp_executor is not installed with its entry points"


def test_the_builtin_costs_keep_the_plugin_contract():
    """The built-in costs are plug-ins like any other: they declare what they take (parameters, task
    fields, kinds), and the task's constraint report is the cost's own (no dispatch on the class)."""
    import inspect

    from dmp_executor.cost_plugins import BUILTIN, Cost, resolve_cost
    from dmp_executor.cost_terms import PAPER_WEIGHTS

    members = [n for n in ("PARAMS", "TASK_FIELDS", "KINDS", "__call__", "constraint_report")]
    assert set(members) <= set(Cost.__annotations__) | {n for n, _ in inspect.getmembers(Cost)}
    for name in BUILTIN:
        cls = resolve_cost(name)
        for m in members:
            assert hasattr(cls, m), (name, m)
    for name in ("discrete_2d", "rhythmic_2d"):
        task = H.cached_task(name)
        q = task.dmp.rollouts(np.zeros(task.n_params)).positions[0]
        assert task.constraint_report(q) == task.cost.constraint_report(q) != {}
        assert {"q_e", "r_e", "penalty"} <= set(type(task.cost).TASK_FIELDS)
        assert (task.params["q_e"], task.params["r_e"], task.params["penalty"]) == (1000.0, 1.0, 1e10)
    assert (PAPER_WEIGHTS.q_e, PAPER_WEIGHTS.r_e, PAPER_WEIGHTS.penalty) == (1000.0, 1.0, 1e10)


def test_one_table_has_every_field_and_the_paper_defaults():
    by = {f.name: f for f in TASK_FIELDS}
    assert (by["n_kernels"].default, by["n_steps"].default, by["q_e"].default, by["penalty"].default) == (
        10,
        100,
        1000.0,
        1e10,
    )
    assert by["via_point"].required and by["via_point"].kinds == ("discrete",) and by["via_point"].cost_field
    for f in TASK_FIELDS:
        assert f.description and f.type in ("bool", "string", "integer", "double", "double_array", "string_array")


# -- a plug-in by import path ------------------------------------------------------------------
PLUGIN = '''
import numpy as np
from dmp_executor.cost_plugins import CostParam
from dmp_executor.cost_terms import sum_of_squares

class Reach:
    """End-point error and acceleration."""
    PARAMS = (CostParam("target", list, None, "where to end"),
              CostParam("weight", float, 1.0, "weight of the end error", 0.0, 1e12))

    def __init__(self, context, target, weight):
        self.target = np.asarray(target)
        self.weight = weight
        self.n = context.dmp.n_steps

    def __call__(self, rollouts, theta):
        c = 0.5 * sum_of_squares(rollouts.accelerations)
        c[:, -1] += self.weight * sum_of_squares(rollouts.positions[:, -1] - self.target)
        return c

class WrongShape(Reach):
    def __call__(self, rollouts, theta):
        return super().__call__(rollouts, theta).sum(axis=1)

class Nan(Reach):
    def __call__(self, rollouts, theta):
        c = super().__call__(rollouts, theta)
        c[:, 3] = np.nan
        return c

class Batchy(Reach):
    def __call__(self, rollouts, theta):  # depends on the other rollouts: refused
        c = super().__call__(rollouts, theta)
        return c + c.mean(axis=0)

class Raises(Reach):
    def __init__(self, context, target, weight):
        raise ValueError("target out of reach")
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "my_costs.py").write_text(textwrap.dedent(PLUGIN))
    monkeypatch.syspath_prepend(str(tmp_path))
    return "my_costs"


def _own(cost, **cost_params):
    p = {k: v for k, v in H.task_params("discrete_2d").items() if k not in ("task.via_point", "task.via_time")}
    p["task.cost"] = cost
    p.update({f"task.cost_params.{k}": v for k, v in cost_params.items()})
    return p


def test_plugin_by_import_path_gets_its_parameters_and_round_trips(plugin):
    task = Task.from_params(_own(f"{plugin}:Reach", target=[1.0, 0.5], weight=1e4))
    assert task.cost_name == "my_costs:Reach" and task.cost.weight == 1e4
    theta = _thetas(task)[0]
    r, c = task.evaluate(theta)
    expected = 0.5 * (r.accelerations**2).sum(-1)
    expected[:, -1] += 1e4 * ((r.positions[:, -1] - [1.0, 0.5]) ** 2).sum(-1)
    np.testing.assert_allclose(c, expected, rtol=1e-12)
    again = Task.from_params(task.to_params())
    np.testing.assert_array_equal(again.evaluate(theta)[1], c)
    assert known_optimum(task) is None
    with pytest.raises(NoExactOptimum, match="my_costs:Reach"):
        exact_optimum(task)
    assert task.constraint_report(r.positions[0]) == {}


@pytest.mark.parametrize(
    "cost, params, pattern",
    [
        ("no_such_module:Reach", {}, r"task\.cost 'no_such_module:Reach': cannot import module 'no_such_module'"),
        ("my_costs:Missing", {}, r"module 'my_costs' has no 'Missing'"),
        ("nonsense", {}, r"task\.cost 'nonsense' is neither a registered cost \(amplitude, terms, via_point"),
        (
            "my_costs:Reach",
            {"target": [1.0, 0.5], "speed": 2.0},
            r"cost 'my_costs:Reach' has no parameter\(s\) "
            r"task\.cost_params\.speed; it takes: .*weight",
        ),
        ("my_costs:Reach", {"target": "far"}, r"task\.cost_params\.target \(cost 'my_costs:Reach'\) must be a list"),
        ("my_costs:Reach", {"target": [1.0, 0.5], "weight": -1.0}, r"task\.cost_params\.weight .* must lie in \[0"),
        ("my_costs:Reach", {}, r"cost 'my_costs:Reach' refused its parameters: .*target"),
        (
            "my_costs:Raises",
            {"target": [1.0, 0.5]},
            r"cost 'my_costs:Raises' refused its parameters: target out of reach",
        ),
        (
            "my_costs:WrongShape",
            {"target": [1.0, 0.5]},
            r"cost 'my_costs:WrongShape' returned ndarray of shape "
            r"\(1,\) .* must return \(K, N\) = \(1, 100\)",
        ),
        ("my_costs:Nan", {"target": [1.0, 0.5]}, r"cost 'my_costs:Nan' returned 1 NaN or inf value"),
        ("my_costs:Batchy", {"target": [1.0, 0.5]}, r"cost 'my_costs:Batchy': rollout 0's costs change"),
        ("amplitude", {}, r"task\.cost 'amplitude' is for rhythmic tasks, not discrete"),
    ],
)
def test_a_bad_cost_is_refused_at_construction_naming_it(plugin, cost, params, pattern):
    with pytest.raises(TaskError, match=pattern):
        Task.from_params(_own(cost, **params))


def test_paper_fields_belong_to_the_paper_cost():
    p = _own("terms")
    p["task.via_point"] = [0.5, 0.2]
    with pytest.raises(TaskError, match=r"unknown task field\(s\) task\.via_point .* with cost 'terms'"):
        Task.from_params(p)


# -- the cost terms ----------------------------------------------------------------------------
def test_hinges_against_their_closed_forms():
    rng = np.random.default_rng(0)
    v = rng.normal(0, 2, (4, 7, 3))
    lo, hi, m = np.array([-1.0, -2.0, -0.5]), np.array([1.0, 0.5, 2.0]), 0.1
    ref = (np.maximum(v - (hi - m), 0) ** 2 + np.maximum((lo + m) - v, 0) ** 2).sum(-1)
    np.testing.assert_allclose(box_hinge(v, lo, hi, m), ref, rtol=1e-14)
    np.testing.assert_allclose(box_hinge(v, None, hi), (np.maximum(v - hi, 0) ** 2).sum(-1), rtol=1e-14)
    np.testing.assert_allclose(
        magnitude_hinge(v, hi + 2, m), (np.maximum(np.abs(v) - (hi + 2 - m), 0) ** 2).sum(-1), rtol=1e-14
    )
    inside = np.zeros((1, 1, 3))
    assert box_hinge(inside, lo, hi, m)[0, 0] == 0.0
    c, r = np.array([0.2, 0.0, 0.0]), np.array([0.5, 1.0, 2.0])
    d = np.sqrt((((v - c) / r) ** 2).sum(-1))
    np.testing.assert_allclose(region_hinge(v, c, r, 0.1), np.maximum(1.1 - d, 0) ** 2, rtol=1e-13)
    assert region_hinge(c[None, None], c, r)[0, 0] == 1.0  # the centre: the largest value


def _terms_task(**cost_params):
    p = _own("terms", **cost_params)
    p.update(
        {
            "task.position_min": [-0.1, -0.1],
            "task.position_max": [1.05, 1.05],
            "task.velocity_max": [4.0, 4.0],
            "task.acceleration_max": [60.0, 60.0],
        }
    )
    return Task.from_params(p)


def test_weighted_terms_add_up_to_their_parts():
    weights = dict(
        acceleration_weight=1000.0,
        control_weight=1.0,
        position_limit_weight=1e6,
        position_margin=0.05,
        velocity_limit_weight=1e4,
        velocity_margin=0.1,
        acceleration_limit_weight=10.0,
        region_weight=1e5,
        region_center=[0.5, 0.5],
        region_radius=[0.2, 0.3],
        region_margin=0.1,
        via_weight=1e7,
        via_point=[0.4, 0.1],
        via_time=0.3,
        goal_weight=1e6,
    )
    task = _terms_task(**weights)
    theta = _thetas(task)[0]
    r, c = task.evaluate(theta)
    q, v, a = r.positions, r.velocities, r.accelerations
    lim = task.limits
    ref = 0.5 * 1000.0 * (a**2).sum(-1) + 0.5 * (theta**2).sum(-1)[:, None]
    ref += 1e6 * (
        np.maximum(q - (lim.position_max - 0.05), 0) ** 2 + np.maximum((lim.position_min + 0.05) - q, 0) ** 2
    ).sum(-1)
    ref += 1e4 * (np.maximum(np.abs(v) - 3.9, 0) ** 2).sum(-1)
    ref += 10.0 * (np.maximum(np.abs(a) - 60.0, 0) ** 2).sum(-1)
    d = np.sqrt((((q - [0.5, 0.5]) / [0.2, 0.3]) ** 2).sum(-1))
    ref += 1e5 * np.maximum(1.1 - d, 0) ** 2
    ref[:, 29] += 1e7 * ((q[:, 29] - [0.4, 0.1]) ** 2).sum(-1)
    ref[:, -1] += 1e6 * ((q[:, -1] - [1.0, 1.0]) ** 2).sum(-1)  # goal: the task's goal by default
    np.testing.assert_allclose(c, ref, rtol=1e-10)
    # each rollout's costs do not depend on the batch (rollout by rollout, bit for bit)
    for k in range(theta.shape[0]):
        np.testing.assert_array_equal(task.evaluate(theta[k : k + 1])[1][0], c[k])
    # with every extra weight 0 it is the paper's eq. (1) without the via-point
    plain = _terms_task()
    ref0 = 0.5 * 1000.0 * (a**2).sum(-1) + 0.5 * (theta**2).sum(-1)[:, None]
    np.testing.assert_allclose(plain.evaluate(theta)[1], ref0, rtol=1e-12)
    report = task.constraint_report(q[0])
    assert set(report) == {"region_clearance", "limit_violation", "via_point_distance", "goal_distance"}
    assert report["goal_distance"] == pytest.approx(np.linalg.norm(q[0, -1] - 1.0))


@pytest.mark.parametrize(
    "params, pattern",
    [
        ({"position_limit_weight": 1.0, "_nolimits": True}, r"position_limit_weight > 0 needs task\.position_min"),
        ({"region_weight": 1.0}, r"region_weight > 0 needs task\.cost_params\.region_center"),
        ({"region_weight": 1.0, "region_center": [0.0, 0.0], "region_radius": [0.1]}, r"region_radius must have 2"),
        ({"via_weight": 1.0, "via_point": [0.0, 0.0], "via_time": 3.0}, r"via_time must lie within"),
    ],
)
def test_weighted_terms_refuse_a_term_without_its_data(params, pattern):
    params = dict(params)
    if params.pop("_nolimits", False):
        with pytest.raises(TaskError, match=pattern):
            Task.from_params(_own("terms", **params))
    else:
        with pytest.raises(TaskError, match=pattern):
            _terms_task(**params)


# -- the example task --------------------------------------------------------------------------
def test_reach_around_learns_around_the_region_inside_its_limits():
    task = load_task(CONFIG / "reach_around_2d.yaml")
    assert isinstance(task.cost, WeightedTerms) and task.limits.bounded
    r0 = task.dmp.rollouts(np.zeros(task.n_params))
    assert task.constraint_report(r0.positions[0])["region_clearance"] < -0.5  # θ = 0 goes through it
    res = run_experiment(task, "pibb-cma", seed=1, updates=200, lambda_init=100.0)
    assert res.optimum is None and res.costs[-1] < 0.05 * res.costs[0]
    final = task.dmp.rollouts(np.array(res.final_theta))
    report = task.constraint_report(final.positions[0])
    assert report["region_clearance"] > 0 and report["limit_violation"] == 0.0 and report["goal_distance"] < 0.01
    assert not task.limits.violations(final.positions, final.velocities, final.accelerations)[0]
    table = summary_table([res.__dict__])  # no J*: the cost alone, no error
    assert "reach_around_2d" in table and "region_clearance" in table

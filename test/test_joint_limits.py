"""Joint limits of a task: parsed from the task fields, checked per movement."""

import numpy as np
import pytest
from core_helpers import TASK_PARAMS

from dmp_executor.joint_limits import JointLimits
from dmp_executor.task import Task, TaskError


def _limits(**fields):
    return JointLimits.from_fields(2, fields)


def test_no_fields_no_bounds():
    lim = _limits()
    assert not lim.bounded
    p = np.full((3, 5, 2), 1e9)
    assert not lim.violations(p, p, p).any()


def test_each_bound_flags_only_the_movement_beyond_it():
    lim = _limits(position_min=[-1, -2], position_max=[1, 2], velocity_max=[3, 3], acceleration_max=[10, 10])
    K, N = 5, 4
    p, v, a = np.zeros((K, N, 2)), np.zeros((K, N, 2)), np.zeros((K, N, 2))
    p[1, 2, 0] = -1.0001  # below position_min of DOF 0
    p[2, 3, 1] = 2.0001  # above position_max of DOF 1
    v[3, 0, 1] = -3.5  # |q̇| beyond velocity_max
    a[4, 1, 0] = 10.5  # |q̈| beyond acceleration_max
    assert lim.violations(p, v, a).tolist() == [False, True, True, True, True]
    p[0, 0] = [1.0, 2.0]  # on the bound is inside
    assert not lim.violations(p)[0]
    assert lim.violations(p).tolist() == [False, True, True, False, False]  # positions only


@pytest.mark.parametrize(
    "fields, words",
    [
        ({"position_min": [0.0]}, "task.position_min must have 2"),
        ({"position_min": [1, 0], "position_max": [0, 1]}, "below task.position_max"),
        ({"velocity_max": [1, 0]}, "task.velocity_max must be > 0"),
    ],
)
def test_bad_limits_name_the_field(fields, words):
    with pytest.raises(ValueError, match=words):
        _limits(**fields)


def test_task_carries_its_limits_and_gives_them_back():
    params = {**TASK_PARAMS["discrete_2d"], "task.position_min": [-0.5, -0.5], "task.position_max": [1.5, 1.5]}
    task = Task.from_params(params)
    assert task.limits.position_max.tolist() == [1.5, 1.5] and task.limits.velocity_max is None
    again = Task.from_params(task.to_params())
    assert again.limits.to_fields() == task.limits.to_fields()
    assert not Task.from_params(TASK_PARAMS["discrete_2d"]).limits.bounded
    with pytest.raises(TaskError, match="task.position_max must have 2"):
        Task.from_params({**TASK_PARAMS["discrete_2d"], "task.position_max": [1.0]})


def _moves(p, v=None, a=None):
    from dmp_executor.transformation_system import Rollouts

    p = np.asarray(p, dtype=float)
    return Rollouts(p, np.zeros_like(p) if v is None else np.asarray(v, float), np.zeros_like(p) if a is None else a)


def test_the_limit_penalty_is_w_dt_times_the_relative_excess_summed_over_joints():
    lim = _limits(position_min=[-1, -2], position_max=[1, 2], velocity_max=[3, 4], acceleration_max=[10, 20])
    K, N = 2, 5
    p, v, a = np.zeros((K, N, 2)), np.zeros((K, N, 2)), np.zeros((K, N, 2))
    p[0, 1, 0], p[0, 1, 1] = 1.5, -2.8  # 0.5 over a range of 2, 0.8 under a range of 4
    v[0, 2, 1] = -5.0  # 1 over 4
    a[0, 3, 0] = 13.0  # 3 over 10
    pen = lim.penalty(_moves(p, v, a), dt=0.1, weight=7.0)
    expected = np.zeros((K, N))
    expected[0, 1] = 7.0 * 0.1 * (0.5 / 2 + 0.8 / 4)
    expected[0, 2] = 7.0 * 0.1 * (1 / 4)
    expected[0, 3] = 7.0 * 0.1 * (3 / 10)
    np.testing.assert_allclose(pen, expected, rtol=1e-12, atol=0)
    assert pen.shape == (K, N) and not pen[1].any()  # the movement within the limits: nothing


def test_the_limit_penalty_is_continuous_at_the_limit_and_grows_with_how_far_and_how_long():
    lim = _limits(position_min=[-1, -1], position_max=[1, 1], velocity_max=[3, 3])
    on = np.zeros((1, 10, 2))
    on[0, :, 0] = 1.0  # on the bound: inside, no penalty
    v = np.full((1, 10, 2), 3.0)  # at the speed limit: none either
    assert not lim.violations(on, v)[0] and not lim.penalty(_moves(on, v), 0.1).any()
    eps = 1e-9
    just = on + np.array([eps, 0.0])
    pen = lim.penalty(_moves(just, v), 0.1).sum()
    assert lim.violations(just, v)[0] and 0 < pen <= 1e8 * 0.1 * 10 * eps / 2 * (1 + 1e-6)  # beyond: tiny
    far, long_ = on.copy(), on.copy()
    far[0, 4, 0] = 1.4
    long_[0, 2:6, 0] = 1.1
    base = on.copy()
    base[0, 4, 0] = 1.1
    one = lim.penalty(_moves(base), 0.1).sum()
    assert lim.penalty(_moves(far), 0.1).sum() == pytest.approx(4 * one)  # four times as far
    assert lim.penalty(_moves(long_), 0.1).sum() == pytest.approx(4 * one)  # four times as long


def test_a_bound_of_the_model_that_is_infinite_on_one_side_scales_by_1():
    lim = JointLimits(2, position_min=np.array([-1.0, -np.inf]), position_max=np.array([1.0, 0.5]))
    p = np.zeros((1, 1, 2))
    p[0, 0] = [0.0, 0.75]
    assert lim.penalty(_moves(p), 1.0, 1.0)[0, 0] == pytest.approx(0.25)  # unit scale, not 0.25/inf
    assert lim.unbounded_speed() == [0, 1]
    assert JointLimits(2, velocity_max=np.array([1.0, np.inf])).unbounded_speed() == [1]


def test_the_worst_excursion_names_joint_limit_amount_and_time():
    lim = _limits(position_max=[1, 1], velocity_max=[3, 3])
    p, v = np.zeros((1, 5, 2)), np.zeros((1, 5, 2))
    p[0, 1, 1] = 1.2  # 20 % of the (unit) scale
    v[0, 3:5, 0] = -4.5  # 50 %
    w = lim.worst(_moves(p, v), times=0.1 * np.arange(1, 6))
    assert (w.joint, w.kind, w.value, w.limit, w.time, w.joints) == (0, "velocity", -4.5, -3.0, 0.4, 2)
    assert w.amount == pytest.approx(1.5) and w.duration == pytest.approx(0.3)
    text = w.describe(["a", "b"])
    assert text == "a |q̇| = 4.5 beyond velocity_max 3 by 1.5 (50 %) at t = 0.4 s (beyond for 0.3 s, 2 joints)"
    assert lim.worst(_moves(np.zeros((1, 5, 2))), times=0.1 * np.arange(1, 6)) is None


def test_a_task_takes_its_limit_penalty_and_the_paper_tasks_have_none():
    params = {**TASK_PARAMS["discrete_2d"], "task.limit_penalty": 5.0}
    assert Task.from_params(params).params["limit_penalty"] == 5.0
    assert "limit_penalty" not in Task.from_params(TASK_PARAMS["discrete_2d"]).params  # their params unchanged

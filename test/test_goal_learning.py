"""task.learn_goal: the DMP goal learned beside θ with PI²-SEQ's goal update (Stulp, Theodorou,
Schaal 2012), g ← g + Σ_k P_k ε_{g,k} with P_k from the rollouts' total costs.  Checked: the
update against its closed form, the samples' layout [θ, g] (per-step samples: one goal at every
step), a wrongly placed goal learned towards the cost's goal, seeded runs and a resume bit for bit,
refusals, and (ROS) the pipeline's costs, θ and goal equal to the in-process run's, the recording's
learned goal equal to the result's."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher

from dmp_executor.task import Task, TaskError, load_task
from pi2_learner.experiment import run_experiment
from pi2_learner.goal_learning import GoalLearner
from pi2_learner.learning_run import LearningRun

ROOT = Path(__file__).resolve().parent.parent
TRUE_GOAL = [1.0, 1.0]
#: a 2-DOF reach whose task.goal is placed wrongly: the cost wants the hand at TRUE_GOAL at the end
FIELDS = {
    "task.name": "goal_learning_2d",
    "task.kind": "discrete",
    "task.cost": "terms",
    "task.joint_names": ["shoulder", "elbow"],
    "task.start": [0.0, 0.0],
    "task.goal": [0.7, 1.3],
    "task.learn_goal": True,
    "task.goal_exploration": [0.05, 0.05],
    "task.n_kernels": 5,
    "task.n_steps": 50,
    "task.cost_params.acceleration_weight": 1.0,
    "task.cost_params.control_weight": 1.0,
    "task.cost_params.goal_weight": 1e6,
    "task.cost_params.goal": TRUE_GOAL,
}


def _task(**extra) -> Task:
    return Task.from_params({**FIELDS, **extra})


def _probabilities(totals: np.ndarray, h: float) -> np.ndarray:
    """P_k = exp(−h (S_k − min S)/(max S − min S)) / Σ, written out."""
    e = [np.exp(-h * (s - totals.min()) / (totals.max() - totals.min())) for s in totals]
    return np.array(e) / sum(e)


def test_the_goal_update_is_the_probability_weighted_average_of_the_goal_samples():
    gl = GoalLearner(goal=[0.5, -1.0, 2.0], exploration=[0.1, 0.0, 0.3], n_rollouts=6, h=10.0, decay=0.81, seed=4)
    goals = gl.ask()
    assert np.array_equal(goals[0], [0.5, -1.0, 2.0]) and np.all(goals[:, 1] == -1.0)  # σ = 0: that DOF stays
    costs = np.random.default_rng(0).uniform(0.0, 5.0, (6, 7))
    p = _probabilities(costs.sum(axis=1), 10.0)
    expected = np.array([sum(p[k] * goals[k, j] for k in range(6)) for j in range(3)])  # Σ_k P_k g_k (Σ P_k = 1)
    gl.tell(goals, costs)
    np.testing.assert_allclose(gl.mean, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(gl.exploration, [0.09, 0.0, 0.27], rtol=1e-15)  # σ² ← 0.81 σ²
    before = gl.mean.copy()
    gl.tell(gl.ask(), np.ones((6, 7)))  # equal costs carry no information: the goal stays
    np.testing.assert_array_equal(gl.mean, before)


@pytest.mark.parametrize("variant", ["pibb", "pi2"])
def test_one_update_of_a_run_moves_the_goal_by_the_closed_form(variant):
    task = _task()
    run = LearningRun(task, variant, updates=3, options={"lambda_init": 10.0, "seed": 5, "n_rollouts": 8})
    samples = run.next_samples()
    P, J = task.n_theta, 2
    assert task.n_params == P + J and samples.shape[-1] == P + J
    goals = samples[:, P:] if samples.ndim == 2 else samples[:, 0, P:]
    if samples.ndim == 3:  # pi2: per-step θ, one goal at every step
        assert np.array_equal(samples[:, :, P:], np.broadcast_to(goals[:, None], (8, task.n_steps, J)))
    assert np.array_equal(goals[0], FIELDS["task.goal"])  # rollout 0: the mean
    _, costs = task.evaluate(samples)
    p = _probabilities(costs.sum(axis=1), run.learner.h)  # per-step variants too: P at t = 0
    run.tell(costs)
    expected = np.asarray(FIELDS["task.goal"]) + p @ (goals - goals[0])
    np.testing.assert_allclose(run.goal, expected, rtol=0, atol=1e-14)


def test_the_goal_moves_the_movements_end_and_the_cost_sees_theta_alone():
    task = _task()
    theta = np.random.default_rng(1).normal(0.0, 3.0, (3, task.n_theta))
    goals = np.array([[0.7, 1.3], [1.0, 1.0], [0.2, -0.4]])
    r, c = task.evaluate(np.hstack([theta, goals]))
    ref = task.dmp.integrate(theta, goals)
    np.testing.assert_allclose(r.positions, ref.positions, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(c, task.cost(r, theta))
    np.testing.assert_array_equal(task.cost_of(r, np.hstack([theta, goals])), c)  # a robot's measured movement


def test_a_wrongly_placed_goal_is_learned_towards_the_costs_goal():
    res = run_experiment(_task(), "pibb", seed=1, updates=30, lambda_init=10.0, n_rollouts=10, with_optimum=False)
    start_error = np.linalg.norm(np.subtract(FIELDS["task.goal"], TRUE_GOAL))  # 0.42
    assert np.linalg.norm(np.subtract(res.final_goal, TRUE_GOAL)) < 0.05 * start_error
    assert res.costs[-1] < 0.2 * res.costs[0]


def test_seeded_runs_repeat_and_theta_samples_are_those_of_a_fixed_goal_run():
    a = run_experiment(_task(), "pibb-cma", seed=2, updates=5, lambda_init=10.0, n_rollouts=6, with_optimum=False)
    b = run_experiment(_task(), "pibb-cma", seed=2, updates=5, lambda_init=10.0, n_rollouts=6, with_optimum=False)
    assert a.costs == b.costs and a.final_goal == b.final_goal and a.final_theta == b.final_theta
    fixed = {k: v for k, v in FIELDS.items() if k not in ("task.learn_goal", "task.goal_exploration")}
    first = LearningRun(_task(), "pibb", updates=1, options={"lambda_init": 10.0, "seed": 3}).next_samples()
    plain = LearningRun(Task.from_params(fixed), "pibb", updates=1, options={"lambda_init": 10.0, "seed": 3})
    assert np.array_equal(first[:, : plain.task.n_params], plain.next_samples())  # the goal has its own stream
    assert run_experiment(Task.from_params(fixed), "pibb", updates=1, lambda_init=1.0).final_goal is None


def test_a_resumed_run_continues_with_the_same_goal(tmp_path):
    opts = {"lambda_init": 10.0, "seed": 7, "n_rollouts": 6}
    whole = LearningRun(_task(), "pi2", updates=6, options=opts)
    part = LearningRun(_task(), "pi2", updates=6, options=opts)
    for run, stop in ((whole, None), (part, 3)):
        while not run.done and run.completed_updates != stop:
            run.tell(run.task.evaluate(run.next_samples())[1])
    part.save_checkpoint(tmp_path / "ck.json")
    resumed = LearningRun(_task(), "pi2", updates=6, options=opts)
    resumed.resume(tmp_path / "ck.json")
    while not resumed.done:
        resumed.tell(resumed.task.evaluate(resumed.next_samples())[1])
    assert resumed.costs == whole.costs
    assert resumed.result().final_goal == whole.result().final_goal != FIELDS["task.goal"]


def test_refusals():
    with pytest.raises(TaskError, match=r"task.learn_goal needs task.goal_exploration: 2 standard deviations"):
        _task(**{"task.goal_exploration": None})
    with pytest.raises(TaskError, match=r"task.goal_exploration must be finite standard deviations >= 0"):
        _task(**{"task.goal_exploration": [0.1, -0.1]})
    with pytest.raises(TaskError, match=r"task.goal_exploration need\(s\) task.learn_goal: true"):
        _task(**{"task.learn_goal": False})
    with pytest.raises(TaskError, match=r"task.goal_exploration must have 2 values"):
        _task(**{"task.goal_exploration": [0.1]})
    with pytest.raises(
        TaskError, match=r"unknown task field\(s\) task.goal_exploration, task.learn_goal for a rhythmic"
    ):
        rhythmic = load_task(ROOT / "config" / "rhythmic_2d.yaml").to_params()
        Task.from_params({**rhythmic, "task.learn_goal": True, "task.goal_exploration": [0.1, 0.1]})
    with pytest.raises(ValueError, match=r"reuse = 2: a task that learns its goal \(task.learn_goal\) takes no reuse"):
        LearningRun(_task(), "pibb", updates=2, options={"lambda_init": 1.0, "reuse": 2})
    with pytest.raises(ValueError, match=r"samples must have shape \(K, P\) or \(K, N, P\) with P = J·D \+ J = 12"):
        _task().evaluate(np.zeros((2, 10)))


@pytest.mark.ros
def test_through_ros_the_costs_theta_and_goal_equal_the_in_process_run_and_the_recording_has_the_goal(
    ros_env, tmp_path
):
    from pi2_analysis import load_run

    lines = ["/**:", "  ros__parameters:", "    task:"]
    for key, value in FIELDS.items():
        name = key[len("task.") :]
        if name.startswith("cost_params."):
            continue
        lines.append(f"      {name}: {json.dumps(value)}")
    lines.append("      cost_params:")
    lines += [
        f"        {k[len('task.cost_params.') :]}: {json.dumps(v)}" for k, v in FIELDS.items() if "cost_params" in k
    ]
    task_file = tmp_path / "goal_task.yaml"
    task_file.write_text("\n".join(lines) + "\n")
    res, rec = tmp_path / "result.json", tmp_path / "run.mcap"
    args = ["--task", str(task_file), "--variant", "pi2", "--updates", "4", "--seed", "2", "--lambda-init", "10"]
    args += ["-p", "n_rollouts:=8", "--result", str(res), "--record", str(rec)]
    p = run_launcher([sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), *args], ros_env, 120)
    assert p.returncode == 0, p.stdout + p.stderr
    ros = json.loads(res.read_text())["runs"][0]
    ref = run_experiment(load_task(task_file), "pi2", seed=2, updates=4, lambda_init=10.0, n_rollouts=8)
    assert ros["costs"] == ref.costs  # bit for bit
    assert ros["final_theta"] == ref.final_theta and ros["final_goal"] == ref.final_goal
    run = load_run(rec)
    assert sorted(run.learned_goals) == list(range(5))
    assert run.learned_goal.tolist() == ref.final_goal


def test_the_documented_example_holds_the_elbow_and_learns_the_shoulders_goal(tmp_path):
    """docs/explanation/forcing_and_goal_learning.md's command, run as written in a directory that
    has the checkout's scripts/ and config/ (its runs/ is the test's own)."""
    from doc_commands import command

    for name in ("scripts", "config"):
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / "runs").mkdir()
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    p = subprocess.run(
        ["bash", "-ec", command("hold-and-learn-goal")], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads((tmp_path / "runs" / "hold_and_learn_goal.json").read_text())["runs"][0]
    task = load_task(ROOT / "config" / "hold_and_learn_goal_2d.yaml")
    assert task.dmp.forcing_scaling == "pastor2009" and task.dmp.goal.tolist() == [0.8, 0.0]
    q = task.evaluate(np.array(res["final_theta"] + res["final_goal"])[None])[0].positions[0]
    assert abs(res["final_goal"][0] - 1.0) < 0.02 and res["final_goal"][1] == 0.0  # σ_g = 0: the elbow's stays
    assert abs(q[-1, 0] - 1.0) < 0.01  # the shoulder ends where the cost wants it
    assert abs(q[19, 1] - 0.3) < 0.01 and abs(q[-1, 1]) < 0.005  # the elbow lifts at t = 0.4 s and returns

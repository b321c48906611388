"""A DMP fitted to a demonstration (demo_fit.py, demonstration.py, scripts/fit_demo.py): fitted
back to a known θ, a minimum-jerk movement within the error docs/results/own_tasks.md states, a
recording's learned trajectory fitted back to the same cost, irregular times, MCAP/rosbag2 input, bad
demonstrations, and the tutorial's fit command as written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dmp_executor.demo_fit import dominant_period, fit_discrete, fit_rhythmic, fit_theta, fit_to_task
from dmp_executor.demonstration import DemoError, Demonstration, read_bag, read_csv, resample_demonstration
from dmp_executor.discrete_dmp import DiscreteDmp
from dmp_executor.rhythmic_dmp import RhythmicDmp
from dmp_executor.task import load_task
from pi2_learner.variants import learner_settings

ROOT = Path(__file__).resolve().parent.parent
FIT_DEMO = ROOT / "scripts" / "fit_demo.py"


def _stated_d10_errors() -> tuple[float, float]:
    """The RMS and maximum error / amplitude for D = 10 of the table in docs/results/own_tasks.md."""
    text = (ROOT / "docs" / "results" / "own_tasks.md").read_text(encoding="utf-8")
    table = text.split("\n| D |", 1)[1].split("\n\n", 1)[0]
    columns = [c.strip() for c in table.splitlines()[0].strip(" |").split("|")]
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.strip(" |").split("|")[1:]] for r in table.splitlines()[2:]}
    at = columns.index("10") - 1
    rms, worst = (float(rows[k][at].rstrip(" %")) / 100 for k in ("RMS error / amplitude", "max error / amplitude"))
    return rms, worst


# The stated figures for a minimum-jerk reach with D = 10, held within 5 % (its table, not the prose)
MIN_JERK_D10_RMS, MIN_JERK_D10_MAX = (1.05 * e for e in _stated_d10_errors())


def _dmp_demo(dmp, theta, *, derivatives=True, names=None):
    r = dmp.rollouts(theta)
    names = names or tuple(f"j{j}" for j in range(dmp.n_dofs))
    return Demonstration(
        dmp.times,
        r.positions[0],
        tuple(names),
        "dmp",
        r.velocities[0] if derivatives else None,
        r.accelerations[0] if derivatives else None,
    )


def test_discrete_dmp_demonstration_is_fitted_back_to_its_theta():
    rng = np.random.default_rng(0)
    dmp = DiscreteDmp(start=[0.0, 0.2, -0.1], goal=[1.0, -0.5, 0.3], n_kernels=10)
    theta = rng.normal(0, 100, dmp.n_params)
    fit = fit_discrete(_dmp_demo(dmp, theta), start=dmp.start, goal=dmp.goal, time_origin=0.0)
    assert np.max(np.abs(fit.theta - theta)) <= 1e-6 * np.max(np.abs(theta))
    assert fit.max_error.max() < 1e-9 and fit.fields["tau"] == 1.0 and fit.fields["duration"] == 1.0


def test_rhythmic_dmp_demonstration_is_fitted_back_to_its_theta():
    rng = np.random.default_rng(1)
    dmp = RhythmicDmp(goal=[0.0, 0.5], n_kernels=12, tau=1.5)  # period 2π·1.5/6π = 0.5 s
    theta = rng.normal(0, 100, dmp.n_params)
    fit = fit_rhythmic(_dmp_demo(dmp, theta), period=0.5, baseline=dmp.goal, n_kernels=12, time_origin=0.0)
    assert np.max(np.abs(fit.theta - theta)) <= 1e-6 * np.max(np.abs(theta))
    # both fit methods agree when the demonstration is a DMP's
    y, v, a = resample_demonstration(_dmp_demo(dmp, theta), dmp.times)
    np.testing.assert_allclose(fit_theta(dmp, y, v, a, method="trajectory"), theta, rtol=0, atol=1e-6 * 100)


def _min_jerk(times, start, goal):
    s = np.asarray(times) / times[-1]
    return start + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, np.asarray(goal) - start)


def test_minimum_jerk_demonstration_is_reproduced_within_the_stated_error_for_d10():
    rng = np.random.default_rng(2)  # irregular sample times, positions only: derivatives are derived
    t = np.sort(np.concatenate([[0.0, 1.2], rng.uniform(0, 1.2, 250)]))
    demo = Demonstration(t, _min_jerk(t, np.array([0.0, 0.2]), [1.0, -0.4]), ("a", "b"), "min-jerk")
    fit = fit_discrete(demo, n_kernels=10)
    assert fit.dmp.duration == pytest.approx(1.2) and fit.dmp.tau == pytest.approx(1.2)
    assert np.all(fit.rms_error < MIN_JERK_D10_RMS) and np.all(fit.max_error < MIN_JERK_D10_MAX)
    finer = fit_discrete(demo, n_kernels=30)  # more kernels, smaller error
    assert np.all(finer.max_error < 0.1 * fit.max_error)
    # the error reported is the one of the DMP the executors run
    np.testing.assert_allclose(fit.reproduced, fit.dmp.rollouts(fit.theta).positions[0], rtol=0, atol=0)


def test_resampling_derives_velocities_and_accelerations_of_a_polynomial_exactly():
    t = np.sort(np.random.default_rng(3).uniform(0, 2, 60))
    q = np.stack([1 + 2 * t - t**2 + 0.5 * t**3, -(t**3)], axis=1)
    at = np.linspace(t[0], t[-1], 17)
    y, v, a = resample_demonstration(Demonstration(t, q, ("a", "b")), at)
    np.testing.assert_allclose(y, np.stack([1 + 2 * at - at**2 + 0.5 * at**3, -(at**3)], 1), atol=1e-10)
    np.testing.assert_allclose(v, np.stack([2 - 2 * at + 1.5 * at**2, -3 * at**2], 1), atol=1e-8)
    np.testing.assert_allclose(a, np.stack([-2 + 3 * at, -6 * at], 1), atol=1e-6)


def test_dominant_period_of_an_irregularly_sampled_oscillation():
    t = np.sort(np.random.default_rng(4).uniform(0, 3, 500))
    q = np.stack([0.3 + 0.5 * np.sin(2 * np.pi * t / 0.45), np.cos(2 * np.pi * t / 0.45)], 1)
    assert dominant_period(Demonstration(t, q, ("a", "b"))) == pytest.approx(0.45, rel=2e-3)


@pytest.mark.parametrize(
    "times, positions, pattern",
    [
        ([0.0, 0.1, 0.2], [[0.0], [0.5], [1.0]], r"too few samples: 3; at least 4"),
        (
            [0.0, 0.1, 0.2, 0.3, 0.4],
            [[0.0], [0.2], [np.nan], [0.8], [1.0]],
            r"positions not finite .* sample 2 "
            r"\(t = 0\.2 s\)",
        ),
        (
            [0.0, 0.1, 0.1, 0.3, 0.4],
            [[0.0], [0.2], [0.5], [0.8], [1.0]],
            r"times must increase strictly; sample 2 "
            r"\(t = 0\.1 s\) does not come after",
        ),
        ([0.0, 0.1, 0.2, 0.3, 0.4], [[0.5]] * 5, r"joint\(s\) a end where they start"),
    ],
)
def test_bad_demonstrations_are_refused(times, positions, pattern):
    with pytest.raises(DemoError, match=pattern):
        fit_discrete(Demonstration(np.array(times), np.array(positions, dtype=float), ("a",), "bad"))


def _write_csv(path, times, q, names):
    path.write_text(
        ",".join(["time", *names])
        + "\n"
        + "".join(",".join(repr(float(x)) for x in [t, *row]) + "\n" for t, row in zip(times, q))
    )
    return path


def test_csv_joints_by_name_and_a_missing_joint(tmp_path):
    t = np.linspace(0, 1, 50)
    q = _min_jerk(t, np.zeros(3), [1.0, 2.0, 3.0])
    path = _write_csv(tmp_path / "d.csv", t, q, ["x", "y", "z"])
    demo = read_csv(path, joints=["z", "x"])
    np.testing.assert_array_equal(demo.positions, q[:, [2, 0]])
    with pytest.raises(DemoError, match=r"joint\(s\) w missing; it has x, y, z"):
        read_csv(path, joints=["x", "w"])


@pytest.mark.parametrize("column", ["t", "T", "Time"])
def test_a_csv_whose_time_column_is_t_is_read_as_before(tmp_path, column):
    t = np.linspace(0, 1, 20)
    q = _min_jerk(t, np.zeros(2), [1.0, 2.0])
    path = _write_csv(tmp_path / "d.csv", t, q, ["x", "y"])
    path.write_text(path.read_text().replace("time,", f"{column},", 1))
    demo = read_csv(path)
    np.testing.assert_array_equal(demo.times, t)
    np.testing.assert_array_equal(demo.positions, q)
    path.write_text(path.read_text().replace(f"{column},", "seconds,", 1))
    with pytest.raises(DemoError, match="named time or t"):
        read_csv(path)


def _write_joint_states(path, samples, topic="/robot/joint_states"):
    """An MCAP of sensor_msgs/msg/JointState: samples = [(stamp s, {name: position})]."""
    from mcap.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    JointState, Header = store.types["sensor_msgs/msg/JointState"], store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        cid = w.register_channel(topic, "cdr", sid)
        for i, (stamp, joints) in enumerate(samples):
            sec = int(np.floor(stamp))
            msg = JointState(
                header=Header(stamp=Time(sec=sec, nanosec=int(round((stamp - sec) * 1e9))), frame_id=""),
                name=list(joints),
                position=np.array(list(joints.values()), dtype=float),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            data = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            w.add_message(cid, log_time=10**9 + i, data=data, publish_time=10**9 + i)
        w.finish()
    return path


def test_joint_states_from_an_mcap_by_name_in_any_order(tmp_path):
    rng = np.random.default_rng(5)
    t = 100.0 + np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 120)]))
    q = _min_jerk(t - t[0], np.array([0.1, -0.2]), [0.9, 0.4])
    samples = []
    for k, (s, row) in enumerate(zip(t, q)):
        joints = {"gripper": 0.0, "elbow": row[1], "shoulder": row[0]}
        if k % 2:  # another order in every other message
            joints = dict(reversed(list(joints.items())))
        samples.append((float(s), joints))
    path = _write_joint_states(tmp_path / "states.mcap", samples)
    demo = read_bag(path, "joint_states", joints=["shoulder", "elbow"])
    np.testing.assert_allclose(demo.times, t, atol=2e-9)
    np.testing.assert_array_equal(demo.positions, q)
    fit = fit_discrete(demo)
    assert np.all(fit.max_error < MIN_JERK_D10_MAX)
    with pytest.raises(DemoError, match=r"joint\(s\) wrist missing from a JointState"):
        read_bag(path, "joint_states", joints=["shoulder", "wrist"])
    with pytest.raises(DemoError, match=r"no topic 'nope'; topics: /robot/joint_states \(sensor_msgs/msg/JointState\)"):
        read_bag(path, "nope")


def _run_fit_demo(*args):
    return subprocess.run([sys.executable, str(FIT_DEMO), *map(str, args)], capture_output=True, text=True, timeout=120)


def test_a_recordings_learned_trajectory_fitted_back_starts_the_next_run_at_the_same_cost(tmp_path):
    sys.path.insert(0, str(ROOT / "test" / "tools"))
    from make_recording import make_recording

    rec = make_recording(tmp_path / "run.mcap", task="discrete_2d", updates=15, n_rollouts=8)
    out = tmp_path / "next.yaml"
    p = _run_fit_demo(rec.path, "--topic", "learned_trajectory", "--like", rec.path, "--out", out)
    assert p.returncode == 0, p.stderr
    assert "RMS" in p.stdout and "wrote" in p.stdout
    task = load_task(out)
    assert task.cost_name == "via_point" and task.params["via_point"] == [0.5, 0.2]  # the recorded task
    theta = np.asarray(learner_settings(out)["theta_init"])
    _, c = task.evaluate(theta[None])
    assert float(c.sum()) == pytest.approx(rec.costs[-1], rel=1e-9)
    assert task.params["demo_source"].endswith("run.mcap:/learned_trajectory[15]")  # the last of U + 1 = 16
    assert max(task.params["demo_max_error"]) < 1e-9


def test_fit_demo_script_writes_a_task_file_and_refuses_bad_input(tmp_path):
    t = np.linspace(0, 0.8, 81)
    path = _write_csv(tmp_path / "reach.csv", t, _min_jerk(t, np.array([0.0, 0.0]), [1.0, 0.5]), ["s", "e"])
    out = tmp_path / "reach.yaml"
    p = _run_fit_demo(path, "--out", out)
    assert p.returncode == 0, p.stderr
    task = load_task(out)
    assert (task.name, task.kind, task.cost_name, task.joint_names) == ("reach", "discrete", "terms", ("s", "e"))
    assert task.params["duration"] == pytest.approx(0.8) and len(learner_settings(out)["theta_init"]) == 20
    bad = _write_csv(tmp_path / "bad.csv", [0.0, 0.1, 0.05, 0.3, 0.4], [[0.0]] * 5, ["s"])
    p = _run_fit_demo(bad, "--out", tmp_path / "x.yaml")
    assert p.returncode == 2 and "times must increase strictly" in p.stderr and "Traceback" not in p.stderr
    p = _run_fit_demo(path, "--joints", "s", "w", "--out", tmp_path / "x.yaml")
    assert p.returncode == 2 and "joint(s) w missing" in p.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_fit_to_task_refits_a_paper_task_to_its_own_movement():
    from core_helpers import task_params

    params = task_params("rhythmic_2d")
    dmp = load_task(ROOT / "config" / "rhythmic_2d.yaml").dmp
    theta = np.random.default_rng(6).normal(0, 50, dmp.n_params)
    fit = fit_to_task(_dmp_demo(dmp, theta, names=params["task.joint_names"]), params, time_origin=0.0)
    np.testing.assert_allclose(fit.theta, theta, rtol=0, atol=1e-6 * 50)


def test_the_committed_demo_task_starts_around_the_region_and_learns():
    """config/reach_around_2d_demo.yaml: config/demos/reach_demo.csv fitted onto reach_around_2d."""
    from pi2_learner.experiment import run_experiment

    path = ROOT / "config" / "reach_around_2d_demo.yaml"
    task, theta = load_task(path), learner_settings(path)["theta_init"]
    zero = float(task.evaluate(np.zeros((1, task.n_params)))[1].sum())
    start = task.dmp.rollouts(np.asarray(theta))
    assert task.constraint_report(start.positions[0])["region_clearance"] > 0  # the demonstration goes around
    assert float(task.evaluate(np.asarray(theta)[None])[1].sum()) < 0.01 * zero
    assert max(task.params["demo_max_error"]) < 0.02
    res = run_experiment(task, "pibb-cma", seed=1, updates=30, lambda_init=100.0, theta_init=theta)
    assert res.costs[-1] < res.costs[0] and res.constraints["limit_violation"] == 0.0


def test_a_rhythmic_demonstration_becomes_a_task_with_its_period(tmp_path):
    dmp = RhythmicDmp(goal=[0.2, -0.1], n_kernels=10, tau=3 * 0.4, duration=1.6, n_steps=160)
    theta = np.random.default_rng(7).normal(0, 80, dmp.n_params)
    r = dmp.rollouts(theta)
    t = np.concatenate([[0.0], dmp.times])
    q = np.vstack([dmp.goal[None], r.positions[0]])  # from rest on the baseline, as the DMP starts
    path = _write_csv(tmp_path / "wave.csv", t, q, ["a", "b"])
    out = tmp_path / "wave.yaml"
    p = _run_fit_demo(
        path,
        "--kind",
        "rhythmic",
        "--period",
        "0.4",
        "--baseline",
        "0.2",
        "-0.1",
        "--steps",
        "160",
        "--method",
        "trajectory",
        "--out",
        out,
    )
    assert p.returncode == 0, p.stderr
    task = load_task(out)
    assert (task.kind, task.cost_name, task.params["period"]) == ("rhythmic", "amplitude", 0.4)
    assert task.dmp.tau == pytest.approx(1.2) and task.dmp.duration == pytest.approx(1.6)
    fitted = task.dmp.rollouts(np.asarray(learner_settings(out)["theta_init"])).positions[0]
    # positions only, resampled: the movement comes back to a small fraction of its amplitude
    assert np.max(np.abs(fitted - r.positions[0])) < 0.01 * np.ptp(q, axis=0).min()


def test_the_tutorials_fit_command_as_written_remakes_the_committed_demo_task(tmp_path):
    """docs/tutorials/your_own_movement.md, block demo-fit, in a temporary copy of the workspace: the
    task file it writes is the committed config/reach_around_2d_demo.yaml (θ to 1e-6 of the largest
    weight: the last bits depend on the CPU's BLAS), within the errors the page states (1.3 % maximum,
    0.5 % RMS), and its initial cost is the stated 5.6e6."""
    import os

    from doc_commands import run, workspace

    cwd = workspace(tmp_path / "ws")
    (cwd / "config" / "reach_around_2d_demo.yaml").unlink()
    p = run("demo-fit", cwd, {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    written, committed = cwd / "config" / "reach_around_2d_demo.yaml", ROOT / "config" / "reach_around_2d_demo.yaml"
    theta, want = (np.asarray(learner_settings(f)["theta_init"]) for f in (written, committed))
    np.testing.assert_allclose(theta, want, rtol=0, atol=1e-6 * np.abs(want).max())
    task = load_task(written)
    assert max(task.params["demo_max_error"]) < 0.013 and max(task.params["demo_rms_error"]) < 0.005
    assert float(task.evaluate(theta[None])[1].sum()) == pytest.approx(5.6e6, rel=0.01)


def test_the_tutorials_fit_of_a_robots_joint_states_as_written(tmp_path):
    """docs/tutorials/your_own_movement.md, block fit-own-recording, as written in a temporary copy of
    the workspace: ``robot.mcap`` is a user's recording of their arm, a minimum-jerk reach of
    ``shoulder`` and ``elbow`` on ``/joint_states`` at irregular times, with a ``gripper`` joint the
    command leaves out and the joints in another order in every other message.  The command writes
    config/mine.yaml, a new discrete task (cost ``terms``) of the two joints whose θ imitates the reach
    within the fit error it prints (that of a minimum-jerk movement at D = 10)."""
    import os

    from doc_commands import command, run, workspace

    cwd = workspace(tmp_path / "ws")
    rng = np.random.default_rng(7)
    t = 1.7e9 + np.sort(np.concatenate([[0.0, 1.5], rng.uniform(0, 1.5, 200)]))  # wall-clock stamps
    q = _min_jerk(t - t[0], np.array([0.2, -0.4]), [1.1, 0.6])
    samples = []
    for k, (s, row) in enumerate(zip(t, q)):
        joints = {"shoulder": row[0], "elbow": row[1], "gripper": 0.02}
        samples.append((float(s), dict(reversed(list(joints.items()))) if k % 2 else joints))
    _write_joint_states(cwd / "robot.mcap", samples, topic="/joint_states")
    assert "robot.mcap" in command("fit-own-recording")
    p = run("fit-own-recording", cwd, {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "RMS" in p.stdout and "wrote" in p.stdout, p.stdout
    out = cwd / "config" / "mine.yaml"
    task = load_task(out)
    assert task.kind == "discrete" and task.cost_name == "terms" and task.dmp.n_dofs == 2
    assert task.dmp.duration == pytest.approx(t[-1] - t[0])
    assert np.all(np.asarray(task.params["demo_max_error"]) < MIN_JERK_D10_MAX)
    assert task.params["demo_source"].endswith("robot.mcap:/joint_states")
    theta = np.asarray(learner_settings(out)["theta_init"])
    positions = task.dmp.rollouts(theta).positions[0]  # (N, 2): the fitted movement ends at the reach's goal
    np.testing.assert_allclose(positions[-1], q[-1], atol=0.02 * np.ptp(q, axis=0).min())

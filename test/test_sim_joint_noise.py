"""Measurement noise on the simulated arm's joint states (sim_robot.arm_protocol.JointStateNoise, the
sim_arm's joint_state_noise, joint_state_noise_velocity and noise_seed): its statistics against the
exact state, the same seed giving the same noise, 0 leaving the messages bit for bit as they were,
bad values refused by the node's table and by the launcher before anything starts, and one short run
through ROS with noise."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher

from pi2_bringup.graph import RunConfig
from pi2_bringup.launcher import find_executable
from pi2_bringup.plan import plan_run
from pi2_bringup.preflight import check_node_args
from pi2_msgs_py import cdr, cdr_robot
from pi2_msgs_py.params import ParamError
from sim_robot.arm_protocol import ArmProtocol, ArmRefused, JointStateNoise
from sim_robot.sim_params import SimArmParams

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
TASK = ROOT / "config" / "discrete_2d.yaml"


def _arm(**given) -> ArmProtocol:
    return ArmProtocol.from_params(SimArmParams.from_given({"model": "arm_2dof", **given}), now=0.0)


def _move(arm, T=1.0) -> None:
    """A trajectory on the topic: every controlled joint to 0.8 rad in T s."""
    names = list(arm.sim.controlled_names)
    data = cdr.encode_joint_trajectory(
        stamp_ns=0,
        frame_id="",
        joint_names=names,
        times=np.array([T / 2, T]),
        positions=np.array([[0.4] * len(names), [0.8] * len(names)]),
        velocities=None,
        accelerations=None,
    )
    arm.on_trajectory(cdr.decode_joint_trajectory(data))


def _published_and_exact(arm, periods: int):
    """``periods`` periods: per period the published joint state (decoded) and the exact (q, q̇) then."""
    out = []
    for _ in range(periods):
        (state,) = arm.advance(1, now=0.0)
        out.append((cdr_robot.decode_joint_state(state.data), arm.sim.positions.copy(), arm.sim.velocities.copy()))
    return out


def _exact_bytes(arm) -> bytes:
    """The joint state the arm would publish now without noise (its simulator's exact state)."""
    names = arm.state_names
    q, v, e = np.zeros(len(names)), np.zeros(len(names)), np.zeros(len(names))
    cols = [names.index(n) for n in arm.sim.joint_names]
    q[cols], v[cols], e[cols] = arm.sim.positions, arm.sim.velocities, arm.sim.efforts
    return cdr_robot.JointStateEncoder(names).encode(arm.sim.time_ns, q, v, e)


def test_the_noise_has_mean_0_and_the_parameters_standard_deviation():
    """Over n = periods × J samples: |mean| within 4 σ/√n and the sample std within 4/√(2n) of σ
    (4 standard errors); positions and velocities uncorrelated (|r| within 4/√n); the exact state moves."""
    sigma_q, sigma_v, periods = 0.002, 0.05, 1500
    arm = _arm(joint_state_noise=sigma_q, joint_state_noise_velocity=sigma_v, noise_seed=7)
    _move(arm)
    rows = _published_and_exact(arm, periods)
    dq = np.array([m.positions - q for m, q, _ in rows]).ravel()
    dv = np.array([m.velocities - v for m, _, v in rows]).ravel()
    n = dq.size
    assert n == periods * len(arm.sim.joint_names)
    for d, sigma in ((dq, sigma_q), (dv, sigma_v)):
        assert abs(d.mean()) < 4 * sigma / math.sqrt(n)
        assert abs(d.std(ddof=1) / sigma - 1) < 4 / math.sqrt(2 * n)
    assert abs(np.corrcoef(dq, dv)[0, 1]) < 4 / math.sqrt(n)
    assert np.ptp([q[0] for _, q, _ in rows]) > 0.5  # the arm moved: noise on a moving state too


def test_one_draw_per_stamp_from_the_seeded_generator_repeats_keep_it():
    """The noise of the k-th stamp is row 0 (positions) and row 1 (velocities) of the k-th (2, J) draw of
    numpy's Generator of noise_seed; the idle repeat and the reset state at the same stamp repeat it."""
    sigma_q, sigma_v, seed = 0.01, 0.1, 123
    arm = _arm(joint_state_noise=sigma_q, joint_state_noise_velocity=sigma_v, noise_seed=seed, real_time_factor=0.0)
    rng = np.random.default_rng(seed)
    J = len(arm.sim.joint_names)
    first = cdr_robot.decode_joint_state(arm.state(now=0.0).data)  # the node's first state: stamp 0
    z = rng.standard_normal((2, J))
    np.testing.assert_array_equal(first.positions, arm.sim.positions + sigma_q * z[0])
    np.testing.assert_array_equal(first.velocities, arm.sim.velocities + sigma_v * z[1])
    _move(arm, T=0.2)
    periods = 0
    while arm.busy or periods < 30:  # the movement and its settling, until time stands still
        ((measured, q, v),) = _published_and_exact(arm, 1)
        z = rng.standard_normal((2, J))
        np.testing.assert_array_equal(measured.positions, q + sigma_q * z[0])
        np.testing.assert_array_equal(measured.velocities, v + sigma_v * z[1])
        periods += 1
    last = arm.state(now=1.0)
    assert arm.idle(now=5.0) == [last]  # time standing still: the same measurement again
    reset, _ = arm.reset(now=6.0)
    got = cdr_robot.decode_joint_state(reset.data)
    np.testing.assert_array_equal(got.positions, arm.sim.positions + sigma_q * z[0])  # the same stamp's noise
    (after,) = arm.advance(1, now=7.0)
    z = rng.standard_normal((2, J))
    np.testing.assert_array_equal(
        cdr_robot.decode_joint_state(after.data).positions, arm.sim.positions + sigma_q * z[0]
    )


def test_the_same_seed_gives_the_same_sequence_another_seed_another():
    def run(seed, **noise):
        arm = _arm(noise_seed=seed, **noise)
        states = [arm.state(now=0.0)]
        _move(arm, T=0.3)
        return [s.data for s in states + arm.advance(50, now=0.0)]

    a, b, c = run(4, joint_state_noise=0.001), run(4, joint_state_noise=0.001), run(5, joint_state_noise=0.001)
    assert a == b and a != c
    # the position noise does not depend on whether the velocities get noise too (row 0 of each draw)
    both = run(4, joint_state_noise=0.001, joint_state_noise_velocity=0.02)
    q = [cdr_robot.decode_joint_state(x).positions for x in a]
    assert all(np.array_equal(p, cdr_robot.decode_joint_state(x).positions) for p, x in zip(q, both))


@pytest.mark.parametrize("noise", [{}, {"joint_state_noise": 0.0, "joint_state_noise_velocity": 0.0, "noise_seed": 9}])
def test_no_noise_publishes_the_exact_state_bit_for_bit(noise):
    """0 (the default) leaves every message as the simulator's exact state encodes it, extra names at 0."""
    arm = _arm(joint_state_order=["gripper", "joint_y", "joint_x"], **noise)
    assert not arm.noise.on and "noise" not in arm.summary("arm_2dof", 100.0, "t", "")
    assert arm.state(now=0.0).data == _exact_bytes(arm)
    _move(arm, T=0.3)
    for _ in range(40):
        (state,) = arm.advance(1, now=0.0)
        assert state.data == _exact_bytes(arm)


def test_position_noise_only_leaves_velocities_efforts_and_extra_names_exact():
    arm = _arm(joint_state_noise=0.01, joint_state_order=["gripper", "joint_y", "joint_x"])
    _move(arm, T=0.3)
    exact = cdr_robot.decode_joint_state(_exact_bytes(arm))
    measured = cdr_robot.decode_joint_state(arm.state(now=0.0).data)
    np.testing.assert_array_equal(measured.velocities, exact.velocities)
    np.testing.assert_array_equal(measured.efforts, exact.efforts)
    assert measured.positions[0] == 0.0 and np.all(measured.positions[1:] != exact.positions[1:])
    assert "joint_states with noise σ 0.01 (positions), 0 (velocities), seed 0" in arm.summary("m", 100.0, "t", "")


@pytest.mark.parametrize(
    "name,value,allowed",
    [
        ("joint_state_noise", -0.001, "a number >= 0"),
        ("joint_state_noise_velocity", -1.0, "a number >= 0"),
        ("joint_state_noise", math.inf, "a number >= 0"),
        ("noise_seed", -1, "an integer >= 0"),
    ],
)
def test_bad_values_are_refused_naming_the_parameter_the_value_and_what_is_allowed(name, value, allowed):
    words = f"parameter {name!r} must be {allowed}; got {value!r}"
    with pytest.raises(ParamError) as struct_refusal:
        SimArmParams.from_given({name: value})
    assert words in str(struct_refusal.value)
    keyword = {"joint_state_noise": "position", "joint_state_noise_velocity": "velocity", "noise_seed": "seed"}
    with pytest.raises(ParamError) as pure_refusal:
        JointStateNoise(**{keyword[name]: value})
    assert words in str(pure_refusal.value)
    sim = _arm().sim
    with pytest.raises(ArmRefused) as arm_refusal:
        ArmProtocol(
            sim,
            rate=100.0,
            joint_state_order=[],
            real_time_factor=0.0,
            action_monitor_rate=20.0,
            tolerance_defaults={},
            now=0.0,
            **{name: value},
        )
    assert words in str(arm_refusal.value)


def _sim_config(*sim_params: str) -> RunConfig:
    return RunConfig(
        task_file=TASK, run_id="r1", executors=0, robot="sim", robots=1, sim_model="arm_2dof", sim_params=sim_params
    )


def test_the_launchers_sim_param_reaches_the_arm_and_a_negative_one_is_refused_by_the_check():
    """--sim-param joint_state_noise:=0.001 is the arm's -p, as its struct reads it; -0.001 is refused by
    the plan's check (the preflight, before any process starts), naming parameter, value, what is allowed."""
    plan = plan_run(_sim_config("joint_state_noise:=0.001", "noise_seed:=3")).check()
    (arm,) = [n for n in plan.nodes if n.executable == "sim_arm"]
    args = arm.ros_args()
    assert "joint_state_noise:=0.001" in args and "noise_seed:=3" in args
    struct = check_node_args(arm.package, arm.executable, arm.name, args)
    assert (struct.joint_state_noise, struct.joint_state_noise_velocity, struct.noise_seed) == (0.001, 0.0, 3)
    with pytest.raises(ParamError, match=r"parameter 'joint_state_noise' must be a number >= 0; got -0.001"):
        plan_run(_sim_config("joint_state_noise:=-0.001")).check()


@pytest.mark.ros
@pytest.mark.parametrize(
    "given,words",
    [
        ("joint_state_noise:=-0.001", "parameter 'joint_state_noise' must be a number >= 0; got -0.001"),
        ("joint_state_noise_velocity:=.inf", "parameter 'joint_state_noise_velocity' must be a number >= 0; got inf"),
        ("noise_seed:=0.5", "parameter 'noise_seed' must be an integer >= 0; got 0.5"),
    ],
)
def test_the_node_started_by_hand_refuses_bad_noise(given, words, ros_env):
    exe = str(find_executable("sim_robot", "sim_arm"))
    p = subprocess.run([exe, "--ros-args", "-p", given], env=ros_env, capture_output=True, text=True, timeout=30)
    assert p.returncode == 2, p.stdout + p.stderr
    assert words in p.stderr, p.stderr


@pytest.mark.ros
def test_run_pipeline_refuses_a_negative_noise_before_any_node_starts(ros_env):
    p = subprocess.run(
        RUN + ["--task", "discrete_2d", "--robot", "sim", "--no-record", "--sim-param", "joint_state_noise:=-0.001"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "parameter 'joint_state_noise' must be a number >= 0; got -0.001" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and "[sim_arm" not in p.stdout and "[learner]" not in p.stdout


def test_noisy_velocities_with_an_exact_rest_are_refused_before_any_node_starts(ros_env):
    """Noisy velocities are never 0 exactly: with reset_service_rest exact every reset would wait for
    a state at rest that never comes; the launcher refuses the pair, naming both parameters."""
    cmd = RUN + ["--task", "discrete_2d", "--robot", "sim", "--no-record"]
    p = subprocess.run(
        cmd + ["--sim-param", "joint_state_noise_velocity:=0.001"],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    want = (
        "sim_arm's joint_state_noise_velocity is 0.001: no joint state it publishes is at rest exactly, so "
        "robot_executor's reset_service_rest must be tolerance (--robot-param reset_service_rest:=tolerance); "
        "got exact"
    )
    assert want in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and "[sim_arm" not in p.stdout and "[learner]" not in p.stdout


@pytest.mark.ros
@pytest.mark.parametrize(
    "extra,said",
    [
        ([], "joint_states with noise σ 0.001 (positions), 0 (velocities), seed 5"),
        # noisy velocities are never 0 exactly: the reset state is at rest within velocity_tolerance
        (
            ["--sim-param", "joint_state_noise_velocity:=0.001", "--robot-param", "reset_service_rest:=tolerance"],
            "joint_states with noise σ 0.001 (positions), 0.001 (velocities), seed 5",
        ),
    ],
    ids=["positions", "positions_and_velocities"],
)
def test_a_short_run_on_a_noisy_sim_arm_completes(extra, said, ros_env, tmp_path):
    """One update of 10 rollouts on the arm with joint_state_noise 0.001 rad (and 0.001 rad/s on the
    velocities): the arm says its noise, the run completes and its costs are finite."""
    res = tmp_path / "r.json"
    p = run_launcher(
        RUN
        + ["--task", "discrete_2d", "--robot", "sim", "-p", "n_rollouts:=10", "--seed", "2", "--updates", "1"]
        + ["--robot-param", "command_path:=topic", "--no-record", "--result", str(res)]
        + ["--sim-param", "joint_state_noise:=0.001", "--sim-param", "noise_seed:=5", *extra],
        ros_env,
        120,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert said in p.stdout, p.stdout[-3000:]
    assert "did not reach the start" not in p.stdout + p.stderr
    costs = json.loads(res.read_text())["runs"][0]["costs"]
    assert len(costs) == 2 and all(math.isfinite(c) for c in costs)

"""The simulated arm without ROS: trajectory interpolation against closed forms, the controller's
law and torque clamp, exact resets and bit-for-bit determinism, partial and reordered joints."""

import numpy as np
import pytest

from sim_robot.interpolation import sample_trajectory
from sim_robot.simulator import ArmSimulator, SimulatorError, TrajectoryCommand


def _poly(c, t):
    """Values and first two derivatives of the polynomial with coefficients c (low to high)."""
    p = np.polynomial.Polynomial(c)
    return p(t), p.deriv(1)(t), p.deriv(2)(t)


@pytest.mark.parametrize("degree,mode", [(5, "quintic"), (3, "cubic"), (1, "linear")])
def test_interpolation_reproduces_polynomials_of_its_degree(degree, mode):
    rng = np.random.default_rng(degree)
    c = rng.normal(size=degree + 1)
    times = np.array([0.13, 0.4, 0.55, 1.0])
    q, v, a = _poly(c, times)
    q0, v0, a0 = _poly(c, 0.0)
    t = np.linspace(0.0, 0.999, 97)
    got = sample_trajectory(
        t,
        (np.array([q0]), np.array([v0]), np.array([a0])),
        times,
        q[:, None],
        v[:, None] if mode != "linear" else None,
        a[:, None] if mode == "quintic" else None,
    )
    want = _poly(c, t)
    for g, w in zip(got, want if mode != "linear" else want[:2]):
        np.testing.assert_allclose(g[:, 0], w, atol=1e-9)


def test_interpolation_holds_before_and_after():
    times = np.array([0.5, 1.0])
    pos = np.array([[1.0, 2.0], [3.0, 4.0]])
    q, v, a = sample_trajectory(
        np.array([-0.1, 1.0, 2.0]),
        (np.zeros(2), np.zeros(2), np.zeros(2)),
        times,
        pos,
        np.ones((2, 2)),
        np.ones((2, 2)),
    )
    np.testing.assert_array_equal(q, [[0, 0], [3, 4], [3, 4]])
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(a, 0.0)


def _min_jerk(q0, q1, T=1.0, n=100):
    times = T * np.arange(1, n + 1) / n
    s = times / T
    d = np.asarray(q1) - np.asarray(q0)
    pos = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    vel = d * ((30 * s**2 - 60 * s**3 + 30 * s**4) / T)[:, None]
    acc = d * ((60 * s - 180 * s**2 + 120 * s**3) / T**2)[:, None]
    return times, pos, vel, acc


def _run(sim, cmd, n_samples=101, every=None, start_step=None):
    """Samples every 10 ms (``every`` steps) after commanding ``cmd``."""
    every = every or int(round(0.01 / sim.h))
    sim.command(cmd, start_step)
    q, v, e = [], [], []
    for _ in range(n_samples):
        sim.advance(every)
        q.append(sim.positions)
        v.append(sim.velocities)
        e.append(sim.efforts)
    return np.array(q), np.array(v), np.array(e)


def test_slow_movement_is_tracked_closely():
    sim = ArmSimulator("arm_3dof")
    times, pos, vel, acc = _min_jerk([0, 0, 0], [0.5, -0.3, 0.2], T=2.0, n=200)
    q, v, _ = _run(sim, TrajectoryCommand(sim.joint_names, times, pos, vel, acc), n_samples=200)
    assert np.abs(q - pos).max() < 2e-3
    assert np.abs(v - vel).max() < 2e-2


def test_torque_limit_is_respected_and_a_fast_move_lags():
    sim = ArmSimulator("arm_2dof")
    times, pos, vel, acc = _min_jerk([0, 0], [3.0, 3.0], T=0.3, n=30)
    q, _, e = _run(sim, TrajectoryCommand(sim.joint_names, times, pos, vel, acc), n_samples=30)
    assert np.all(np.abs(e) <= sim.torque_max + 1e-9)
    assert np.any(np.isclose(np.abs(e), sim.torque_max)), "a 3 rad move in 0.3 s must saturate"
    assert np.abs(q - pos).max() > 0.05


def test_reset_is_exact_and_runs_are_bit_identical_wherever_they_start():
    sim = ArmSimulator("arm_3dof", [0.1, 0.2, 0.3])
    times, pos, vel, acc = _min_jerk([0.1, 0.2, 0.3], [1.0, 0.5, 0.8])
    cmd = TrajectoryCommand(sim.joint_names, times, pos, vel, acc)
    first = _run(sim, cmd)
    sim.advance(537)  # move on the clock, disturb the state
    sim.command(TrajectoryCommand(sim.joint_names[:1], times[:5], pos[:5, :1] + 1.0))
    sim.advance(200)
    sim.reset()
    np.testing.assert_array_equal(sim.positions, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(sim.velocities, 0.0)
    assert sim.step * sim.h > 1.0 and not sim.busy
    again = _run(sim, cmd)
    other = ArmSimulator("arm_3dof", [0.1, 0.2, 0.3])
    other.advance(30)  # holding exactly still
    np.testing.assert_array_equal(other.positions, [0.1, 0.2, 0.3])
    third = _run(other, cmd)
    for a, b, c in zip(first, again, third):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_future_start_and_past_start():
    sim = ArmSimulator("arm_2dof")
    times, pos, vel, acc = _min_jerk([0, 0], [1.0, 0.5])
    cmd = TrajectoryCommand(sim.joint_names, times, pos, vel, acc)
    sim.command(cmd, start_step=sim.step + 100)
    sim.advance(100)  # 100 steps of holding
    np.testing.assert_array_equal(sim.positions, 0.0)  # held until the start
    assert sim.busy
    q_late, _, _ = _run(sim, cmd, n_samples=100)
    fresh = ArmSimulator("arm_2dof")
    q, _, _ = _run(fresh, cmd, n_samples=100)
    np.testing.assert_array_equal(q, q_late)
    # a start in the past: the reference is already 0.5 s in, so the arm heads for where it should be
    past = ArmSimulator("arm_2dof")
    past.advance(1000)
    past.command(cmd, start_step=past.step - int(round(0.5 / past.h)))
    np.testing.assert_allclose(past.desired(past.step), pos[49], atol=1e-12)


def test_reordered_partial_joints():
    sim = ArmSimulator("arm_3dof")
    times, pos, vel, acc = _min_jerk([0, 0], [0.4, -0.2])
    sim.command(TrajectoryCommand(("joint_z", "joint_x"), times, pos, vel, acc))
    while sim.busy:
        sim.advance(5)
    np.testing.assert_allclose(sim.positions[[2, 0]], [0.4, -0.2], atol=2e-3)
    assert abs(sim.positions[1]) < 2e-3  # joint_y, not named, held at 0
    with pytest.raises(SimulatorError, match="joint_q"):
        sim.command(TrajectoryCommand(("joint_q",), times, pos[:, :1]))
    with pytest.raises(SimulatorError, match="strictly increasing"):
        sim.command(TrajectoryCommand(("joint_x",), times[::-1], pos[:, :1]))
    with pytest.raises(SimulatorError, match="model must be one of"):
        ArmSimulator("arm_9dof")

"""pi2_msgs_py.cdr against real CDR implementations (rosbags, rclpy/Fast CDR), plus robustness."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pi2_msgs_py import cdr
from pi2_msgs_py.cdr import CdrError

rosbags_typesys = pytest.importorskip("rosbags.typesys")


@pytest.fixture(scope="module")
def ts():
    stores = rosbags_typesys.Stores
    store = getattr(stores, "ROS2_JAZZY", None) or stores.ROS2_HUMBLE
    return rosbags_typesys.get_typestore(store)


def _rb_multiarray(ts, dims, data, data_offset=0):
    F = ts.types["std_msgs/msg/Float64MultiArray"]
    L = ts.types["std_msgs/msg/MultiArrayLayout"]
    D = ts.types["std_msgs/msg/MultiArrayDimension"]
    return F(
        layout=L(dim=[D(label=lab, size=s, stride=st) for lab, s, st in dims], data_offset=data_offset),
        data=np.asarray(data, dtype=np.float64).ravel(),
    )


def _rb_trajectory(ts, stamp_ns, frame_id, names, times, pos, vel, acc):
    JT = ts.types["trajectory_msgs/msg/JointTrajectory"]
    P = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    H = ts.types["std_msgs/msg/Header"]
    T = ts.types["builtin_interfaces/msg/Time"]
    Du = ts.types["builtin_interfaces/msg/Duration"]
    ns = np.rint(np.asarray(times) * 1e9).astype(np.int64)
    empty = np.zeros(0)
    pts = [
        P(
            positions=pos[k],
            velocities=empty if vel is None else vel[k],
            accelerations=empty if acc is None else acc[k],
            effort=empty,
            time_from_start=Du(sec=int(ns[k] // 10**9), nanosec=int(ns[k] % 10**9)),
        )
        for k in range(len(times))
    ]
    return JT(
        header=H(stamp=T(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame_id),
        joint_names=list(names),
        points=pts,
    )


MULTIARRAY_CASES = [
    ([], []),
    ([("a", 0, 0)], []),
    ([("a", 1, 1)], [1.5]),
    ([("ab", 2, 2)], [1.0, -2.0]),
    ([("abc", 3, 3)], [1.0, 2.0, 3.0]),
    ([("run_1/7/0", 2, 6), ("step", 1, 3), ("theta", 3, 3)], np.arange(6.0)),
    ([("x", 4, 12), ("yz", 3, 3)], np.linspace(0, 1, 12)),
    ([("", 5, 5)], [np.inf, -np.inf, 0.0, -0.0, 1e300]),
    ([("ü∆", 1, 1)], [2.0]),  # multi-byte UTF-8 label
]


@pytest.mark.parametrize("dims,data", MULTIARRAY_CASES)
@pytest.mark.parametrize("data_offset", [0, 3])
def test_multiarray_matches_rosbags(ts, dims, data, data_offset):
    ours = cdr.encode_float64_multiarray(dims, np.asarray(data, dtype=float), data_offset)
    ref = bytes(ts.serialize_cdr(_rb_multiarray(ts, dims, data, data_offset), "std_msgs/msg/Float64MultiArray"))
    assert ours == ref
    back = ts.deserialize_cdr(ours, "std_msgs/msg/Float64MultiArray")
    assert [(d.label, d.size, d.stride) for d in back.layout.dim] == list(dims)
    dims2, off2, data2 = cdr.decode_float64_multiarray(ref)
    assert dims2 == list(dims) and off2 == data_offset
    np.testing.assert_array_equal(data2, np.asarray(data, dtype=float))
    assert data2.dtype == np.float64 and data2.flags.writeable


def test_multiarray_nan_roundtrip():
    b = cdr.encode_float64_multiarray([("a", 2, 2)], np.array([np.nan, 1.0]))
    _, _, data = cdr.decode_float64_multiarray(b)
    assert np.isnan(data[0]) and data[1] == 1.0


def test_multiarray_data_is_copy():
    b = bytearray(cdr.encode_float64_multiarray([("a", 1, 1)], np.array([1.0])))
    _, _, data = cdr.decode_float64_multiarray(b)
    b[-8:] = np.array([5.0]).tobytes()
    assert data[0] == 1.0


def test_multiarray_rclpy_interop():
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    for dims, data in MULTIARRAY_CASES:
        data = np.asarray(data, dtype=float)
        msg = deserialize_message(cdr.encode_float64_multiarray(dims, data, 2), Float64MultiArray)
        assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == list(dims)
        assert msg.layout.data_offset == 2
        np.testing.assert_array_equal(np.asarray(msg.data), data)
        # and the other way: rclpy's serialize_message puts junk in the padding and after the end
        m = Float64MultiArray()
        m.layout.dim = [MultiArrayDimension(label=lab, size=s, stride=st) for lab, s, st in dims]
        m.layout.data_offset = 2
        m.data = data.tolist()
        dims2, off2, data2 = cdr.decode_float64_multiarray(serialize_message(m))
        assert dims2 == list(dims) and off2 == 2
        np.testing.assert_array_equal(data2, data)


def test_trailing_bytes_tolerated():
    b = cdr.encode_float64_multiarray([("a", 2, 2)], np.array([1.0, 2.0]))
    for extra in (b"\x00", b"\xff" * 3, b"junk" * 50):
        assert cdr.decode_float64_multiarray(b + extra)[2].tolist() == [1.0, 2.0]


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "run/1/2"])
@pytest.mark.parametrize("n_joints", [1, 2, 3])
@pytest.mark.parametrize("n_points", [0, 1, 2, 5, 100])
@pytest.mark.parametrize("with_vel_acc", [True, False])
def test_trajectory_matches_rosbags(ts, frame_id, n_joints, n_points, with_vel_acc):
    rng = np.random.default_rng(n_joints * 1000 + n_points)
    names = [f"joint_{'x' * i}" for i in range(n_joints)]  # odd and even name lengths
    times = 0.3 + 0.01 * np.arange(n_points)
    pos = rng.normal(size=(n_points, n_joints))
    vel = rng.normal(size=(n_points, n_joints)) if with_vel_acc else None
    acc = rng.normal(size=(n_points, n_joints)) if with_vel_acc else None
    stamp = 1_700_000_000_123_456_789
    ours = cdr.encode_joint_trajectory(
        stamp_ns=stamp,
        frame_id=frame_id,
        joint_names=names,
        times=times,
        positions=pos,
        velocities=vel,
        accelerations=acc,
    )
    ref = bytes(
        ts.serialize_cdr(
            _rb_trajectory(ts, stamp, frame_id, names, times, pos, vel, acc), "trajectory_msgs/msg/JointTrajectory"
        )
    )
    assert ours == ref
    d = cdr.decode_joint_trajectory(ref)
    assert (d.stamp_ns, d.frame_id, d.joint_names) == (stamp, frame_id, tuple(names))
    np.testing.assert_array_equal(np.rint(d.times * 1e9), np.rint(times * 1e9))
    if n_points:
        np.testing.assert_array_equal(d.positions, pos)
        for got, want in ((d.velocities, vel), (d.accelerations, acc)):
            if want is None:
                assert got.shape == (n_points, 0)
            else:
                np.testing.assert_array_equal(got, want)
    else:
        assert d.positions.shape == (0, 0) and d.times.shape == (0,)


def test_trajectory_mixed_lengths_matches_rosbags(ts):
    """Velocities only, accelerations with another length: still byte-equal and decodable."""
    pos = np.arange(8.0).reshape(4, 2)
    vel = np.arange(4.0).reshape(4, 1) + 10
    b = cdr.encode_joint_trajectory(
        stamp_ns=5, frame_id="f", joint_names=["a", "b"], times=np.arange(4) * 0.5, positions=pos, velocities=vel
    )
    ref = bytes(
        ts.serialize_cdr(
            _rb_trajectory(ts, 5, "f", ["a", "b"], np.arange(4) * 0.5, pos, vel, None),
            "trajectory_msgs/msg/JointTrajectory",
        )
    )
    assert b == ref
    d = cdr.decode_joint_trajectory(b)
    np.testing.assert_array_equal(d.velocities, vel)
    assert d.accelerations.shape == (4, 0)


def test_trajectory_duration_rounding_and_negative_times():
    times = np.array([-1.25, 0.0, 1e-10, 4e-10, 6e-10, 1.9999999996, 2**31 - 1.0])
    b = cdr.encode_joint_trajectory(stamp_ns=0, frame_id="", joint_names=["a"], times=times, positions=np.zeros((7, 1)))
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    msg = deserialize_message(b, JointTrajectory)
    got = [(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points]
    assert got == [(-2, 750_000_000), (0, 0), (0, 0), (0, 0), (0, 1), (2, 0), (2**31 - 1, 0)]
    d = cdr.decode_joint_trajectory(b)
    np.testing.assert_allclose(d.times, [-1.25, 0, 0, 0, 1e-9, 2.0, 2**31 - 1], rtol=0, atol=1e-12)


def test_trajectory_bad_inputs():
    ok = dict(stamp_ns=0, frame_id="", joint_names=["a"], times=np.zeros(2), positions=np.zeros((2, 1)))
    cdr.encode_joint_trajectory(**ok)
    for change in (
        {"times": np.array([0.0, np.nan])},
        {"times": np.array([0.0, 2.0**31])},
        {"positions": np.zeros((3, 1))},
        {"velocities": np.zeros((1, 1))},
        {"frame_id": "a\x00b"},
        {"joint_names": "ab"},
        {"stamp_ns": 2**31 * 10**9},
        {"stamp_ns": 1.5},
    ):
        with pytest.raises(CdrError):
            cdr.encode_joint_trajectory(**{**ok, **change})


def test_trajectory_rclpy_interop():
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rng = np.random.default_rng(3)
    pos, vel, acc = rng.normal(size=(3, 50, 3))
    times = np.linspace(0, 1, 50)
    b = cdr.encode_joint_trajectory(
        stamp_ns=3 * 10**9 + 7,
        frame_id="r/1/2",
        joint_names=["a", "b", "c"],
        times=times,
        positions=pos,
        velocities=vel,
        accelerations=acc,
    )
    msg = deserialize_message(b, JointTrajectory)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 7)
    assert msg.header.frame_id == "r/1/2" and list(msg.joint_names) == ["a", "b", "c"]
    np.testing.assert_array_equal([p.positions for p in msg.points], pos)
    np.testing.assert_array_equal([p.accelerations for p in msg.points], acc)
    # rclpy's own bytes (junk padding, junk tail) decode to the same values
    d = cdr.decode_joint_trajectory(serialize_message(msg))
    np.testing.assert_array_equal(d.positions, pos)
    np.testing.assert_array_equal(d.velocities, vel)
    np.testing.assert_array_equal(d.times, np.rint(times * 1e9) / 1e9)

    # effort on every point: still the vectorised path; effort is discarded
    for p in msg.points:
        p.effort = [1.0, 2.0, 3.0]
    d = cdr.decode_joint_trajectory(serialize_message(msg))
    np.testing.assert_array_equal(d.accelerations, acc)

    # ragged points (effort on some points only): the general path
    m = JointTrajectory()
    m.joint_names = ["a"]
    for k in range(4):
        p = JointTrajectoryPoint()
        p.positions = [float(k)]
        p.effort = [1.0] * (k % 2)
        p.time_from_start.sec = k
        m.points.append(p)
    d = cdr.decode_joint_trajectory(serialize_message(m))
    np.testing.assert_array_equal(d.positions[:, 0], [0, 1, 2, 3])
    np.testing.assert_array_equal(d.times, [0, 1, 2, 3])
    # ragged positions cannot form an (N, J) array
    m.points[2].positions = [1.0, 2.0]
    with pytest.raises(CdrError, match="different positions lengths"):
        cdr.decode_joint_trajectory(serialize_message(m))


def test_string_matches_rosbags_and_rclpy(ts):
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    S = ts.types["std_msgs/msg/String"]
    for s in ["", "a", "abcd", '{"run": "x"}', "ünïcode ✓"]:
        b = cdr.encode_string(s)
        assert b == bytes(ts.serialize_cdr(S(data=s), "std_msgs/msg/String"))
        assert deserialize_message(b, String).data == s
        assert cdr.decode_string(serialize_message(String(data=s))) == s
    with pytest.raises(CdrError):
        cdr.encode_string("a\x00")


def test_specific_errors():
    good = cdr.encode_float64_multiarray([("abc", 2, 2)], np.array([1.0, 2.0]))
    cases = [
        (b"", "truncated"),
        (b"\x00\x00\x00\x00" + good[4:], "big-endian"),
        (b"\x07\x01\x00\x00" + good[4:], "encapsulation header"),
        (good[:4] + b"\xff\xff\xff\x7f" + good[8:], "layout.dim length"),
        (good[:8] + b"\xff\xff\xff\x0f" + good[12:], "layout.dim[0].label: string length"),
        (good[:15] + b"x" + good[16:], "NUL-terminated"),
        (good[:12] + b"\xff" + good[13:], "UTF-8"),
        (good[:-9], "data: 2 doubles exceed"),
        (good[:30], "truncated at data length"),
    ]
    for buf, msg in cases:
        with pytest.raises(CdrError, match=re.escape(msg)):
            cdr.decode_float64_multiarray(buf)
    with pytest.raises(CdrError, match="expected bytes"):
        cdr.decode_float64_multiarray("text")
    traj = cdr.encode_joint_trajectory(
        stamp_ns=0, frame_id="", joint_names=["a"], times=np.zeros(3), positions=np.zeros((3, 1))
    )
    with pytest.raises(CdrError, match="nanosec"):
        cdr.decode_joint_trajectory(traj[:-4] + b"\xff\xff\xff\xff")
    with pytest.raises(CdrError, match="points length"):
        cdr.decode_joint_trajectory(traj[:32] + b"\xff\xff\xff\xff" + traj[36:])


def _valid_messages():
    rng = np.random.default_rng(1)
    yield (
        "multiarray",
        cdr.encode_float64_multiarray([("run/1/0", 4, 12), ("step", 1, 3), ("theta", 3, 3)], rng.normal(size=12)),
    )
    yield "multiarray", cdr.encode_float64_multiarray([("a", 0, 0)], np.zeros(0))
    yield (
        "trajectory",
        cdr.encode_joint_trajectory(
            stamp_ns=12345,
            frame_id="run/1/2",
            joint_names=["a", "bb", "ccc"],
            times=np.linspace(0, 1, 20),
            positions=rng.normal(size=(20, 3)),
            velocities=rng.normal(size=(20, 3)),
            accelerations=rng.normal(size=(20, 3)),
        ),
    )
    yield (
        "trajectory",
        cdr.encode_joint_trajectory(
            stamp_ns=1, frame_id="x", joint_names=["a"], times=np.linspace(0, 1, 5), positions=rng.normal(size=(5, 1))
        ),
    )
    yield "string", cdr.encode_string('{"run": "r", "state": "running"}')


_DECODERS = {
    "multiarray": cdr.decode_float64_multiarray,
    "trajectory": cdr.decode_joint_trajectory,
    "string": cdr.decode_string,
}


def test_fuzz_truncations_and_flips():
    rng = np.random.default_rng(42)
    outcomes = {"ok": 0, "error": 0}
    for kind, msg in _valid_messages():
        decode = _DECODERS[kind]
        candidates = [msg[:n] for n in range(len(msg))]
        for _ in range(400):
            b = bytearray(msg)
            for _ in range(rng.integers(1, 4)):
                i = int(rng.integers(len(b)))
                if rng.random() < 0.5:
                    b[i] ^= 1 << int(rng.integers(8))
                else:
                    b[i] = int(rng.integers(256))
            candidates.append(bytes(b))
        for _ in range(100):  # random lengths written into random aligned positions
            b = bytearray(msg)
            i = 4 + 4 * int(rng.integers((len(b) - 8) // 4))
            b[i : i + 4] = int(rng.choice([0, 1, 2, 7, 2**31, 2**32 - 1])).to_bytes(4, "little")
            candidates.append(bytes(b))
        for b in candidates:
            try:
                decode(b)
                outcomes["ok"] += 1
            except CdrError:
                outcomes["error"] += 1
    assert outcomes["error"] > 100 and outcomes["ok"] > 100


def test_no_rclpy_import():
    code = (
        "import sys; import pi2_msgs_py, pi2_msgs_py.cdr, pi2_msgs_py.layouts, "
        "pi2_msgs_py.topics; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    src = Path(__file__).resolve().parent.parent / "src" / "pi2_msgs_py"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=str(src))

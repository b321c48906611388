"""Behaviour tests of pi2_recording (writer, reader, recovery) on the files it writes, read back with three independent
readers (mcap's own, mcap-ros2-support's decoder, rosbags' AnyReader), plus crash recovery.

Message bytes are made with rosbags' CDR serializer, never with pi2_msgs_py code.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

import pi2_recording as bag
from pi2_recording import BagWriter

REPO = Path(__file__).resolve().parents[1]
SHARE = Path(sys.prefix) / "share"
TS = get_typestore(getattr(Stores, "ROS2_JAZZY", Stores.ROS2_HUMBLE))
T = TS.types

LATCHED = {"history": 1, "depth": 1, "reliability": 1, "durability": 1}  # keep_last 1, transient_local
WORK = {"history": 2, "depth": 0, "reliability": 1, "durability": 2}  # keep_all, volatile
INF = {"sec": 9223372036, "nsec": 854775807}

N_THETA, N_TRAJ, N_LOG = 7, 40, 5


# ------------------------------------------------------------------------------------------
# message builders (rosbags objects) and their CDR bytes
# ------------------------------------------------------------------------------------------


def make_theta(i: int):
    dim = T["std_msgs/msg/MultiArrayDimension"](label="basis", size=10 + i, stride=10 + i)
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
    data = np.array([math.sin(0.1 * k + i) for k in range(10 + i)], dtype=np.float64)
    return T["std_msgs/msg/Float64MultiArray"](layout=layout, data=data)


def make_traj(i: int, n_points: int = 100, n_joints: int = 3):
    Time = T["builtin_interfaces/msg/Time"]
    Duration = T["builtin_interfaces/msg/Duration"]
    Header = T["std_msgs/msg/Header"]
    Point = T["trajectory_msgs/msg/JointTrajectoryPoint"]
    points = []
    for p in range(n_points):
        t = p / n_points
        q = np.array([math.sin(2 * math.pi * t + j + 0.01 * i) for j in range(n_joints)])
        points.append(
            Point(
                positions=q,
                velocities=np.cos(q),
                accelerations=-q,
                effort=np.array([], dtype=np.float64),
                time_from_start=Duration(sec=p // 50, nanosec=(p % 50) * 20_000_000),
            )
        )
    return T["trajectory_msgs/msg/JointTrajectory"](
        header=Header(stamp=Time(sec=1000 + i, nanosec=i * 1000), frame_id="base_link"),
        joint_names=[f"joint_{j}" for j in range(n_joints)],
        points=points,
    )


def make_log(i: int):
    return T["std_msgs/msg/String"](data=f"rollout {i} done: cost={1.0 / (i + 1):.6f} ü")


def ser(msg, typename: str) -> bytes:
    return bytes(TS.serialize_cdr(msg, typename))


# ------------------------------------------------------------------------------------------
# the file under test
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    expected = []  # (topic, type, log_time, rosbags msg, bytes)
    from rclpy.qos import QoSProfile  # the QoSProfile path of add_topic

    log_qos = QoSProfile(depth=10)
    with BagWriter(
        path,
        chunk_size=64 * 1024,
        metadata={"run": {"seed": "42", "config": {"variant": "PI2", "sigma": 0.5}}},
    ) as w:
        ids = {
            w.add_topic("theta", "std_msgs/msg/Float64MultiArray", qos=LATCHED),
            w.add_topic("/trajectory", "trajectory_msgs/msg/JointTrajectory", qos=[WORK]),
            w.add_topic("/log", "std_msgs/String", qos=log_qos),
        }
        assert len(ids) == 3
        assert w.add_topic("/theta", "std_msgs/msg/Float64MultiArray") in ids  # idempotent
        t0 = 1_700_000_000_000_000_000
        k = 0
        for i in range(N_TRAJ):
            if i < N_THETA:
                m = make_theta(i)
                expected.append(
                    ("/theta", "std_msgs/msg/Float64MultiArray", t0 + k, m, ser(m, "std_msgs/msg/Float64MultiArray"))
                )
                k += 1
            m = make_traj(i)
            expected.append(
                (
                    "/trajectory",
                    "trajectory_msgs/msg/JointTrajectory",
                    t0 + k,
                    m,
                    ser(m, "trajectory_msgs/msg/JointTrajectory"),
                )
            )
            k += 1
            if i % 8 == 0:
                m = make_log(i)
                expected.append(("/log", "std_msgs/msg/String", t0 + k, m, ser(m, "std_msgs/msg/String")))
                k += 1
        for topic, _typ, t, _m, data in expected:
            w.write(topic.lstrip("/") if topic == "/log" else topic, data, log_time_ns=t, publish_time_ns=t - 5)
        w.add_metadata("learner", {"variant": "PI2", "n_updates": 100, "ok": True})
        assert w.message_count == len(expected)
    assert sum(1 for e in expected if e[0] == "/log") == N_LOG
    return path, expected


def test_file_layout(recorded):
    path, expected = recorded
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert header.library.startswith("pi2_learner recorder")

    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {
        "std_msgs/msg/Float64MultiArray",
        "trajectory_msgs/msg/JointTrajectory",
        "std_msgs/msg/String",
    }
    assert all(s.encoding == "ros2msg" for s in schemas.values())

    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {"/theta", "/trajectory", "/log"}
    for _topic, c in channels.items():
        assert c.message_encoding == "cdr"
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert c.metadata["topic_type_hash"].startswith("RIHS01_")
    assert summary.schemas[channels["/trajectory"].schema_id].name == "trajectory_msgs/msg/JointTrajectory"

    theta_qos = yaml.safe_load(channels["/theta"].metadata["offered_qos_profiles"])
    assert theta_qos == [
        {
            "history": "keep_last",
            "depth": 1,
            "reliability": "reliable",
            "durability": "transient_local",
            "deadline": INF,
            "lifespan": INF,
            "liveliness": "automatic",
            "liveliness_lease_duration": INF,
            "avoid_ros_namespace_conventions": False,
        }
    ]
    work_qos = yaml.safe_load(channels["/trajectory"].metadata["offered_qos_profiles"])
    assert len(work_qos) == 1
    assert (work_qos[0]["history"], work_qos[0]["reliability"], work_qos[0]["durability"]) == (
        "keep_all",
        "reliable",
        "volatile",
    )
    log_qos = yaml.safe_load(channels["/log"].metadata["offered_qos_profiles"])
    # rclpy QoSProfile(depth=10): defaults resolved as the middleware reports them
    assert log_qos[0]["history"] == "keep_last" and log_qos[0]["depth"] == 10
    assert log_qos[0]["deadline"] == INF and log_qos[0]["liveliness"] == "automatic"
    # rosbag2 Jazzy's exact text layout (yaml-cpp block style, no trailing newline)
    text = channels["/theta"].metadata["offered_qos_profiles"]
    assert text.startswith("- history: keep_last\n  depth: 1\n  reliability: reliable\n")
    assert "  deadline:\n    sec: 9223372036\n    nsec: 854775807\n" in text
    assert text.endswith("avoid_ros_namespace_conventions: false")

    # zstd chunks, several of them, each with message indexes
    assert len(summary.chunk_indexes) > 3
    for ci in summary.chunk_indexes:
        assert ci.compression == "zstd"
        assert ci.compressed_size < ci.uncompressed_size
        assert ci.message_index_offsets and ci.message_index_length > 0
    stats = summary.statistics
    assert stats.message_count == len(expected)
    assert stats.chunk_count == len(summary.chunk_indexes)
    by_topic = {channels[t].id: sum(1 for e in expected if e[0] == t) for t in channels}
    assert dict(stats.channel_message_counts) == by_topic
    assert stats.message_start_time == expected[0][2]
    assert stats.message_end_time == expected[-1][2]
    assert stats.metadata_count == 3  # run, learner, rosbag2
    assert {m.name for m in summary.metadata_indexes} == {"run", "learner", "rosbag2"}


def test_raw_messages_roundtrip(recorded):
    path, expected = recorded
    with open(path, "rb") as f:
        got = [
            (c.topic, s.name, m.log_time, m.publish_time, m.sequence, m.data)
            for s, c, m in make_reader(f).iter_messages()
        ]
    assert [(g[0], g[1], g[2], g[5]) for g in got] == [(e[0], e[1], e[2], e[4]) for e in expected]
    assert all(g[3] == g[2] - 5 for g in got)
    for topic in ("/theta", "/trajectory", "/log"):
        assert [g[4] for g in got if g[0] == topic] == list(range(1, 1 + sum(g[0] == topic for g in got)))
    assert [tuple(r) for r in bag.iter_raw(path)] == [(e[0], e[1], e[2], e[4]) for e in expected]
    only = list(bag.iter_raw(path, topics=["theta"]))
    assert len(only) == N_THETA and {r[0] for r in only} == {"/theta"}


def _check_theta(got, want, as_list=lambda x: list(x)):
    assert as_list(got.data) == pytest.approx(list(want.data))
    assert [(d.label, d.size, d.stride) for d in got.layout.dim] == [
        (d.label, d.size, d.stride) for d in want.layout.dim
    ]
    assert got.layout.data_offset == 0


def _check_traj(got, want):
    assert got.header.frame_id == want.header.frame_id
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (want.header.stamp.sec, want.header.stamp.nanosec)
    assert list(got.joint_names) == list(want.joint_names)
    assert len(got.points) == len(want.points) == 100
    for gp, wp in zip(got.points, want.points):
        assert list(gp.positions) == list(wp.positions)
        assert list(gp.velocities) == list(wp.velocities)
        assert list(gp.accelerations) == list(wp.accelerations)
        assert list(gp.effort) == []
        assert (gp.time_from_start.sec, gp.time_from_start.nanosec) == (
            wp.time_from_start.sec,
            wp.time_from_start.nanosec,
        )


def _check(topic, got, want):
    if topic == "/theta":
        _check_theta(got, want)
    elif topic == "/trajectory":
        _check_traj(got, want)
    else:
        assert got.data == want.data


def test_mcap_ros2_decoder(recorded):
    path, expected = recorded
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == len(expected)
    for d, (topic, _typ, t, want, _data) in zip(decoded, expected):
        assert d.channel.topic == topic and d.message.log_time == t
        _check(topic, d.decoded_message, want)


def test_rosbags_anyreader_bare_mcap(recorded):
    path, expected = recorded
    with AnyReader([Path(path)]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == {"/theta", "/trajectory", "/log"}
        qos = conns["/theta"].ext.offered_qos_profiles
        assert len(qos) == 1
        assert qos[0].history.name == "KEEP_LAST" and qos[0].depth == 1
        assert qos[0].reliability.name == "RELIABLE" and qos[0].durability.name == "TRANSIENT_LOCAL"
        assert (qos[0].deadline.sec, qos[0].deadline.nsec) == (INF["sec"], INF["nsec"])
        work = conns["/trajectory"].ext.offered_qos_profiles[0]
        assert work.history.name == "KEEP_ALL" and work.durability.name == "VOLATILE"
        got = [(c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
        # the schema text rosbags parsed gives the same RIHS01 type hash the .json files carry
        for c in reader.connections:
            assert reader.typestore.hash_rihs01(c.msgtype) == bag.type_description_hash(c.msgtype)
    assert len(got) == len(expected)
    for (topic, typ, t, msg), (etopic, etyp, et, want, _d) in zip(got, expected):
        assert (topic, typ, t) == (etopic, etyp, et)
        _check(topic, msg, want)


def _read(rel: str) -> str:
    return (SHARE / rel).read_text(encoding="utf-8")


def _section(name: str) -> str:
    pkg, typ = name.split("/")
    return "\n" + "=" * 80 + "\nMSG: " + name + "\n" + _read(f"{pkg}/msg/{typ}.msg")


def test_schema_text_is_installed_definitions(recorded):
    path, _ = recorded
    with open(path, "rb") as f:
        schemas = {s.name: s.data.decode("utf-8") for s in make_reader(f).get_summary().schemas.values()}
    want_traj = (
        _read("trajectory_msgs/msg/JointTrajectory.msg")
        + _section("std_msgs/Header")
        + _section("builtin_interfaces/Time")
        + _section("trajectory_msgs/JointTrajectoryPoint")
        + _section("builtin_interfaces/Duration")
    )
    assert schemas["trajectory_msgs/msg/JointTrajectory"] == want_traj
    assert schemas["std_msgs/msg/Float64MultiArray"] == (
        _read("std_msgs/msg/Float64MultiArray.msg")
        + _section("std_msgs/MultiArrayLayout")
        + _section("std_msgs/MultiArrayDimension")
    )
    assert schemas["std_msgs/msg/String"] == _read("std_msgs/msg/String.msg")
    assert bag.message_definition("trajectory_msgs/JointTrajectory") == want_traj


def test_definition_dependency_rules(tmp_path):
    """rosbag2's rules: sorted dependencies, depth first, each once; same-package names; comments,
    builtins, bounded strings and constants are no dependencies."""

    def msg(pkg, name, text):
        d = tmp_path / pkg / "msg"
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.msg").write_text(text, encoding="utf-8")

    msg(
        "zz_msgs",
        "Root",
        "# Header h is a comment, not a field\n"
        "Leaf[<=3] leaves\nstring<=8 name\nwstring w\nuint8 K=3\n"
        "aa_msgs/Shared[] shared  # trailing comment\nbool[2] flags\n",
    )
    msg("zz_msgs", "Leaf", "aa_msgs/Shared s\nfloat64 x\n")
    msg("aa_msgs", "Shared", "int32 v\n")
    text = bag.message_definition("zz_msgs/msg/Root", share_dirs=[tmp_path])
    root = (tmp_path / "zz_msgs/msg/Root.msg").read_text()
    sep = "\n" + "=" * 80 + "\nMSG: "
    assert text == (root + sep + "aa_msgs/Shared\nint32 v\n" + sep + "zz_msgs/Leaf\n" + "aa_msgs/Shared s\nfloat64 x\n")
    with pytest.raises(bag.MessageDefinitionNotFound):
        bag.message_definition("zz_msgs/msg/Missing", share_dirs=[tmp_path])
    with pytest.raises(ValueError):
        bag.message_definition("not a type")


def test_metadata_roundtrip(recorded):
    path, expected = recorded
    md = bag.read_metadata(path)
    assert set(md) == {"run", "learner", "rosbag2"}
    assert md["run"]["seed"] == "42"
    assert json.loads(md["run"]["config"]) == {"variant": "PI2", "sigma": 0.5}
    assert md["learner"] == {"variant": "PI2", "n_updates": "100", "ok": "true"}
    rb = yaml.safe_load(md["rosbag2"]["serialized_metadata"])
    assert rb["version"] == 9 and rb["storage_identifier"] == "mcap"
    assert rb["message_count"] == len(expected)
    assert rb["relative_file_paths"] == ["run.mcap"]
    assert rb["starting_time"]["nanoseconds_since_epoch"] == expected[0][2]
    assert rb["duration"]["nanoseconds"] == expected[-1][2] - expected[0][2]
    topics = {t["topic_metadata"]["name"]: t for t in rb["topics_with_message_count"]}
    assert topics["/theta"]["message_count"] == N_THETA
    assert topics["/theta"]["topic_metadata"]["type"] == "std_msgs/msg/Float64MultiArray"
    assert topics["/theta"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topics["/trajectory"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")


def test_writer_api_errors(tmp_path):
    w = BagWriter(tmp_path / "e.mcap", compression="none")
    with pytest.raises(KeyError):
        w.write("/nope", b"\x00\x01\x00\x00", log_time_ns=1)
    w.add_topic("/a", "std_msgs/msg/String")
    with pytest.raises(ValueError):
        w.add_topic("/a", "std_msgs/msg/Float64MultiArray")
    with pytest.raises(ValueError):
        w.add_metadata("rosbag2", {"x": "y"})
    with pytest.raises(ValueError):
        w.add_topic("/b", "std_msgs/msg/String", qos={"history": "sometimes"})
    w.write("a", ser(make_log(1), "std_msgs/msg/String"), log_time_ns=5)
    w.flush()
    assert w.bytes_written > 0
    w.close()
    w.close()  # idempotent
    with pytest.raises(ValueError):
        w.write("/a", b"", log_time_ns=6)
    with open(tmp_path / "e.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    assert [c.compression for c in s.chunk_indexes] == [""]
    assert yaml.safe_load(s.channels[1].metadata["offered_qos_profiles"]) == []


def test_qos_profile_conversion():
    rclpy_qos = pytest.importorskip("rclpy.qos")
    from rclpy.duration import Duration

    p = rclpy_qos.QoSProfile(
        history=rclpy_qos.HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=rclpy_qos.ReliabilityPolicy.RELIABLE,
        durability=rclpy_qos.DurabilityPolicy.TRANSIENT_LOCAL,
        lifespan=Duration(seconds=2, nanoseconds=5),
    )
    d = bag.qos_profile_to_dict(p)
    assert d["history"] == 1 and d["depth"] == 1 and d["reliability"] == 1 and d["durability"] == 1
    assert d["lifespan"] == {"sec": 2, "nsec": 5}
    assert d["deadline"] == INF and d["liveliness"] == 1
    assert bag.qos_profiles_yaml([p]) == bag.qos_profiles_yaml([{**LATCHED, "lifespan": {"sec": 2, "nsec": 5}}])
    assert bag.qos_profiles_yaml([]) == "[]"


# ------------------------------------------------------------------------------------------
# crash recovery
# ------------------------------------------------------------------------------------------

CHILD = r"""
import sys, time
from rosbags.typesys import Stores, get_typestore
from pi2_recording import BagWriter
ts = get_typestore(Stores.ROS2_JAZZY)
String = ts.types["std_msgs/msg/String"]
w = BagWriter(sys.argv[1], chunk_size=16 * 1024)
w.add_topic("/count", "std_msgs/msg/String", qos={"history": 1, "depth": 1, "reliability": 1, "durability": 1})
w.add_metadata("child", {"role": "killed writer"})
last, chunks, i = w.bytes_written, 0, 0
while True:
    i += 1
    w.write("/count", bytes(ts.serialize_cdr(String(data=f"{i}:" + "x" * 1500), "std_msgs/msg/String")),
            log_time_ns=i * 1000)
    if w.bytes_written != last:  # a chunk was finished: messages 1..i are in the kernel
        last, chunks = w.bytes_written, chunks + 1
        print(f"durable {i} {chunks}", flush=True)
    time.sleep(0.001)
"""


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src" / "pi2_msgs_py"), *filter(None, [env.get("PYTHONPATH")])])
    return env


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    path = tmp_path_factory.mktemp("killed") / "broken.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True, env=_env())
    durable = 0
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            assert line, "writer child exited early"
            _, i, chunks = line.split()
            durable = int(i)
            if int(chunks) >= 5:
                break
        time.sleep(0.05)  # let it write on into the next chunk
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert durable > 0
    return path, durable


def test_killed_writer_has_no_index(killed):
    path, _ = killed
    with open(path, "rb") as f:
        assert not bag.is_finalized(f)
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # noqa: BLE001 - the seeking reader fails: fine
            summary = None
        assert summary is None
    with pytest.raises(Exception):  # noqa: B017 - rosbags fails in one of several ways on a truncated file
        with AnyReader([Path(path)]) as reader:
            list(reader.messages())


def test_recover_killed_writer(killed, tmp_path):
    path, durable = killed
    out = tmp_path / "fixed.mcap"
    report = bag.recover(path, out)
    assert report.truncated
    assert report.error
    assert report.chunks >= 5 and report.corrupt_chunks == 0
    assert report.messages >= durable
    assert report.topics == {"/count": report.messages}
    assert report.types == {"/count": "std_msgs/msg/String"}
    assert report.metadata == 1
    # the recovered file is complete and every message is intact, in order, none missing
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == report.messages
        got = [(d.message.log_time, d.decoded_message.data) for d in reader.iter_decoded_messages()]
    assert [t for t, _ in got] == [i * 1000 for i in range(1, report.messages + 1)]
    assert all(s == f"{i}:" + "x" * 1500 for i, (_, s) in enumerate(got, 1))
    channel = next(iter(summary.channels.values()))
    assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["durability"] == "transient_local"
    md = bag.read_metadata(out)
    assert md["child"] == {"role": "killed writer"}
    rb = yaml.safe_load(md["rosbag2"]["serialized_metadata"])
    assert rb["message_count"] == report.messages
    assert rb["relative_file_paths"] == ["fixed.mcap"]
    with AnyReader([out]) as reader:
        assert sum(1 for _ in reader.messages()) == report.messages
    # unfinished files can still be read up to the damage
    assert len(list(bag.iter_raw(path))) == report.messages
    assert bag.read_metadata(path) == {"child": {"role": "killed writer"}}


def test_recover_cli(killed, tmp_path):
    path, durable = killed
    report = bag.recover(path, tmp_path / "ref.mcap")
    local = tmp_path / "crash.mcap"
    local.write_bytes(path.read_bytes())
    script = REPO / "scripts" / "recover_mcap.py"
    r = subprocess.run(
        [sys.executable, str(script), str(local)], capture_output=True, text=True, env=_env(), timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "crash.recovered.mcap").is_file()
    assert f"recovered {report.messages} messages from {report.chunks} chunks" in r.stdout
    assert "truncated" in r.stdout
    assert "/count" in r.stdout and str(report.messages) in r.stdout

    r = subprocess.run(
        [sys.executable, str(script), str(local), "-o", str(tmp_path / "o.mcap")],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=120,
    )
    assert r.returncode == 0 and (tmp_path / "o.mcap").is_file()

    junk = tmp_path / "notes.mcap"
    junk.write_text("this is not an mcap file\n")
    r = subprocess.run(
        [sys.executable, str(script), str(junk)], capture_output=True, text=True, env=_env(), timeout=120
    )
    assert r.returncode == 1
    assert "not an MCAP file" in r.stderr
    assert not (tmp_path / "notes.recovered.mcap").exists()


def test_recover_intact_file_copies_everything(recorded, tmp_path):
    path, expected = recorded
    out = tmp_path / "copy.mcap"
    report = bag.recover(path, out)
    assert not report.truncated and report.error is None
    assert report.messages == len(expected)
    assert report.topics == {"/theta": N_THETA, "/trajectory": N_TRAJ, "/log": N_LOG}
    assert report.metadata == 2  # run, learner; rosbag2's record is regenerated
    assert list(bag.iter_raw(out)) == list(bag.iter_raw(path))
    with open(path, "rb") as a, open(out, "rb") as b:
        sa, sb = make_reader(a).get_summary(), make_reader(b).get_summary()
        assert {c.topic: c.metadata for c in sa.channels.values()} == {
            c.topic: c.metadata for c in sb.channels.values()
        }
        assert {s.name: s.data for s in sa.schemas.values()} == {s.name: s.data for s in sb.schemas.values()}
        seq_a = [(m.sequence, m.publish_time) for _, _, m in make_reader(a).iter_messages()]
        seq_b = [(m.sequence, m.publish_time) for _, _, m in make_reader(b).iter_messages()]
        assert seq_a == seq_b
    md_a, md_b = bag.read_metadata(path), bag.read_metadata(out)
    assert md_a["run"] == md_b["run"] and md_a["learner"] == md_b["learner"]
    ra = yaml.safe_load(md_a["rosbag2"]["serialized_metadata"])
    rb = yaml.safe_load(md_b["rosbag2"]["serialized_metadata"])
    assert ra["topics_with_message_count"] == rb["topics_with_message_count"]
    with pytest.raises(ValueError):
        bag.recover(out, out)


def test_recover_file_cut_mid_chunk(recorded, tmp_path):
    """Cut an intact file inside chunks (as a crash during a write would): every message of the
    chunks before the cut comes back, nothing after it, and the cut is reported."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    path, expected = recorded
    data = path.read_bytes()
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
        counts = []
        for ci in chunks:
            f.seek(ci.chunk_start_offset + 9)
            recs = breakup_chunk(Chunk.read(ReadDataStream(f)))
            counts.append(sum(isinstance(r, Message) for r in recs))
    assert sum(counts) == len(expected)
    for k in (1, 3, len(chunks) - 1):
        ci = chunks[k]
        cut = ci.chunk_start_offset + ci.chunk_length // 2
        src = tmp_path / f"cut{k}.mcap"
        src.write_bytes(data[:cut])
        report = bag.recover(src, tmp_path / f"cut{k}.fixed.mcap")
        assert report.truncated and "truncated Chunk record" in report.error
        assert report.chunks == k
        assert report.messages == sum(counts[:k])
        assert report.recovered_bytes == ci.chunk_start_offset
        got = list(bag.iter_raw(tmp_path / f"cut{k}.fixed.mcap"))
        assert got == [(e[0], e[1], e[2], e[4]) for e in expected[: report.messages]]
    # a flipped byte inside a chunk: that chunk is skipped (CRC), the others are kept
    bad = bytearray(data)
    bad[chunks[2].chunk_start_offset + chunks[2].chunk_length - 10] ^= 0xFF
    (tmp_path / "bad.mcap").write_bytes(bad)
    report = bag.recover(tmp_path / "bad.mcap", tmp_path / "bad.fixed.mcap")
    assert report.corrupt_chunks == 1 and not report.truncated
    assert report.messages == len(expected) - counts[2]


def test_recover_rejects_non_mcap(tmp_path):
    junk = tmp_path / "x.mcap"
    junk.write_bytes(b"\x00" * 100)
    with pytest.raises(bag.NotMcapError):
        bag.recover(junk, tmp_path / "y.mcap")
    assert not (tmp_path / "y.mcap").exists()

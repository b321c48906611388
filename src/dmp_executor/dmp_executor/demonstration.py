"""A demonstration: joint positions over time (and their derivatives when recorded), read from
what users have, checked, and resampled onto a DMP's sample times.

Sources: a CSV file (a header row; a time column ``time`` (or ``t``) in seconds first, then one column per
joint), or a topic of an MCAP / rosbag2 file (a rosbag2 directory: its ``.mcap`` file) holding
``sensor_msgs/msg/JointState`` (every message one sample, joints selected by name in any order,
extra joints ignored; the time is ``header.stamp``, or the log time where the stamp is zero) or
``trajectory_msgs/msg/JointTrajectory`` (one message, by default the last: for example the
``learned_trajectory`` of an earlier run; times are ``time_from_start``; velocities and
accelerations are used when every point has them).

Resampling and derivatives (:func:`resample_demonstration`): at each target time a cubic polynomial is fitted
by least squares to the ``window`` (7) nearest samples -- the 7 consecutive samples whose
farthest one is nearest, the earliest such window on a tie, times equal within
:data:`TIME_TOLERANCE` counted equal (:func:`nearest_windows`), so that the same samples read from
an MCAP and a CSV file give the same fit -- (local polynomial regression, a Savitzky-Golay filter
for irregular times); its value, first and second derivative there are the
position, velocity and acceleration.  Recorded velocities and accelerations are used instead
where the target times are sample times (within :data:`TIME_TOLERANCE`), else resampled the same way.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "Demonstration",
    "DemoError",
    "MIN_SAMPLES",
    "read_csv",
    "read_bag",
    "read_demonstration",
    "resample_demonstration",
]

MIN_SAMPLES = 4  # a cubic needs four


class DemoError(ValueError):
    """A demonstration that cannot be used; the message says why and where."""


@dataclass(frozen=True)
class Demonstration:
    """M samples of J joints: ``times`` (M,) strictly increasing, ``positions`` (M, J);
    ``velocities``/``accelerations`` (M, J) when recorded.  ``source`` says where it came from."""

    times: np.ndarray
    positions: np.ndarray
    joint_names: tuple[str, ...]
    source: str = ""
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    time_origin: float | None = None  # t = 0 of the movement (None: the first sample); 0 for time_from_start

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        q = np.asarray(self.positions, dtype=float)
        where = f" ({self.source})" if self.source else ""
        if q.ndim != 2 or t.ndim != 1 or q.shape[0] != t.size:
            raise DemoError(f"demonstration{where}: positions must be (M, J) with M = {t.size} times, got {q.shape}")
        if len(self.joint_names) != q.shape[1]:
            raise DemoError(f"demonstration{where}: {q.shape[1]} joints but {len(self.joint_names)} names")
        if t.size < MIN_SAMPLES:
            raise DemoError(f"demonstration{where}: too few samples: {t.size}; at least {MIN_SAMPLES} are needed")
        for name, arr in (
            ("times", t),
            ("positions", q),
            ("velocities", self.velocities),
            ("accelerations", self.accelerations),
        ):
            if arr is None:
                continue
            arr = np.asarray(arr, dtype=float)
            bad = ~np.isfinite(arr)
            if bad.any():
                row = int(np.argwhere(bad)[0][0])
                raise DemoError(
                    f"demonstration{where}: {name} not finite (NaN or inf) at sample {row} (t = {t[row]:g} s)"
                )
            if name in ("velocities", "accelerations") and arr.shape != q.shape:
                raise DemoError(f"demonstration{where}: {name} must be {q.shape}, got {arr.shape}")
        step = np.diff(t)
        if np.any(step <= 0):
            i = int(np.flatnonzero(step <= 0)[0])
            raise DemoError(
                f"demonstration{where}: times must increase strictly; sample {i + 1} "
                f"(t = {t[i + 1]:g} s) does not come after sample {i} (t = {t[i]:g} s)"
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", q)

    @property
    def n_joints(self) -> int:
        return self.positions.shape[1]

    def select(self, joints: Sequence[str] | None) -> Demonstration:
        """The joints ``joints`` in that order (None: all); DemoError naming a missing one."""
        if not joints:
            return self
        missing = [j for j in joints if j not in self.joint_names]
        if missing:
            raise DemoError(
                f"demonstration ({self.source}): joint(s) {', '.join(missing)} missing; "
                f"it has {', '.join(self.joint_names)}"
            )
        idx = [self.joint_names.index(j) for j in joints]
        pick = lambda a: None if a is None else np.asarray(a)[:, idx]  # noqa: E731
        return Demonstration(
            self.times,
            self.positions[:, idx],
            tuple(joints),
            self.source,
            pick(self.velocities),
            pick(self.accelerations),
            self.time_origin,
        )


#: the names a CSV's time column may have (any case)
TIME_COLUMNS = ("time", "t")


def read_csv(path: str | Path, joints: Sequence[str] | None = None) -> Demonstration:
    """A CSV: header ``time,<joint>,<joint>…`` (or ``t,…``, any case), one row per sample (lines starting with ``#``:
    comments).  A missing value, a text that is not a number, a row of the wrong length or another
    header is a DemoError naming the line and the column."""
    path = Path(path)
    try:
        rows = list(csv.reader(path.read_text().splitlines()))
    except FileNotFoundError:
        raise DemoError(f"demonstration file {str(path)!r} does not exist") from None
    lines = [(n, r) for n, r in enumerate(rows, start=1) if r and not r[0].lstrip().startswith("#")]
    if not lines:
        raise DemoError(f"demonstration {str(path)!r} is empty")
    header = [h.strip() for h in lines[0][1]]
    if header[0].lower() not in TIME_COLUMNS or len(header) < 2 or not all(header[1:]):
        raise DemoError(
            f"demonstration {str(path)!r} line {lines[0][0]}: the header must be 'time,<joint>,…' "
            f"(the time column first, in seconds, named {' or '.join(TIME_COLUMNS)}), got {','.join(header)!r}"
        )
    data = np.empty((len(lines) - 1, len(header)))
    for row, (line, fields) in enumerate(lines[1:]):
        if len(fields) != len(header):
            raise DemoError(
                f"demonstration {str(path)!r} line {line}: {len(fields)} values, the header has {len(header)}"
            )
        for col, text in enumerate(fields):
            try:
                data[row, col] = float(text)
            except ValueError:
                what = "a missing value" if not text.strip() else f"{text.strip()!r} is not a number"
                raise DemoError(
                    f"demonstration {str(path)!r} line {line} (sample {row}), column {col + 1} "
                    f"({header[col]!r}): {what}"
                ) from None
    demo = Demonstration(data[:, 0], data[:, 1:], tuple(header[1:]), source=f"csv:{path}")
    return demo.select(joints)


def _mcap_file(path: Path) -> Path:
    if path.is_dir():  # a rosbag2 directory
        found = sorted(path.glob("*.mcap"))
        if not found:
            raise DemoError(f"rosbag2 directory {str(path)!r} holds no .mcap file (only MCAP storage is read)")
        return found[0]
    if not path.exists():
        raise DemoError(f"demonstration file {str(path)!r} does not exist")
    return path


def _stamp(header) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def read_bag(path: str | Path, topic: str, joints: Sequence[str] | None = None, *, message: int = -1) -> Demonstration:
    """A topic of an MCAP / rosbag2 file: JointState samples or one JointTrajectory (``message``,
    default the last).  ``topic`` may omit the namespace when only one topic ends with it."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore

    path = _mcap_file(Path(path))
    store = get_typestore(Stores.ROS2_JAZZY)
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            channels = {
                ch.topic: reader.get_summary().schemas[ch.schema_id].name
                for ch in reader.get_summary().channels.values()
            }
        except Exception:
            raise DemoError(f"{str(path)!r} is not a finalized MCAP file") from None
        wanted = "/" + topic.strip("/")
        match = [t for t in channels if t == wanted or t.endswith(wanted)]
        if len(match) != 1:
            raise DemoError(
                f"{path}: {'no' if not match else 'more than one'} topic {topic!r}; topics: "
                f"{', '.join(f'{t} ({channels[t]})' for t in sorted(channels))}"
            )
        name, type_name = match[0], channels[match[0]]
        kinds = ("sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory")
        if type_name not in kinds:
            raise DemoError(f"{path}: topic {name} is {type_name}; a demonstration is one of {', '.join(kinds)}")
        raw = [(m.log_time, m.data) for _s, _c, m in reader.iter_messages(topics=[name])]
    if not raw:
        raise DemoError(f"{path}: topic {name} has no messages")
    source = f"{path}:{name}"
    if type_name == "sensor_msgs/msg/JointState":
        msgs = [(t, store.deserialize_cdr(d, type_name)) for t, d in raw]
        names = list(joints) if joints else list(msgs[0][1].name)
        times, rows = [], []
        for log_time, m in msgs:
            have = list(m.name)
            missing = [j for j in names if j not in have]
            if missing:
                raise DemoError(
                    f"demonstration ({source}): joint(s) {', '.join(missing)} missing from a "
                    f"JointState at log time {log_time * 1e-9:.9f} s; it has {', '.join(have)}"
                )
            if len(m.position) != len(have):
                raise DemoError(
                    f"demonstration ({source}): a JointState has {len(have)} names but {len(m.position)} positions"
                )
            stamp = _stamp(m.header)
            times.append(stamp if stamp > 0 else log_time * 1e-9)
            rows.append([m.position[have.index(j)] for j in names])
        return Demonstration(np.array(times), np.array(rows, dtype=float), tuple(names), source)
    try:
        log_time, data = raw[message]
    except IndexError:
        raise DemoError(f"demonstration ({source}): message {message} of {len(raw)}") from None
    m = store.deserialize_cdr(data, type_name)
    have = list(m.joint_names)
    names = list(joints) if joints else have
    missing = [j for j in names if j not in have]
    if missing:
        raise DemoError(f"demonstration ({source}): joint(s) {', '.join(missing)} missing; it has {', '.join(have)}")
    idx = [have.index(j) for j in names]
    pts = list(m.points)
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts])

    def column(attr):
        if pts and all(len(getattr(p, attr)) == len(have) for p in pts):
            return np.array([[getattr(p, attr)[i] for i in idx] for p in pts], dtype=float)
        return None

    q = column("positions")
    if q is None:
        raise DemoError(f"demonstration ({source}): not every point has {len(have)} positions")
    return Demonstration(
        t,
        q,
        tuple(names),
        f"{source}[{message if message >= 0 else len(raw) + message}]",
        column("velocities"),
        column("accelerations"),
        time_origin=0.0,
    )


def read_demonstration(
    path: str | Path, *, topic: str | None = None, joints: Sequence[str] | None = None, message: int = -1
) -> Demonstration:
    """A CSV (``*.csv``) or, with ``topic``, an MCAP / rosbag2 file."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return read_csv(p, joints)
    if topic is None:
        raise DemoError(f"{str(p)!r}: give the topic that holds the demonstration (an MCAP / rosbag2 file)")
    return read_bag(p, topic, joints, message=message)


TIME_TOLERANCE = 1e-9
"""Seconds within which two times count as equal: the stamps of one sample read from an MCAP file
and from a CSV file differ by rounding (~1e-14 s); no choice below depends on that."""


def _nearest(t: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Index of the sample nearest each target time (a tie within TIME_TOLERANCE: the earlier one)."""
    j = np.clip(np.searchsorted(t, at), 1, t.size - 1)
    later = (t[j] - at) < (at - t[j - 1]) - TIME_TOLERANCE
    return np.where(later, j, j - 1)


def nearest_windows(t: np.ndarray, at: np.ndarray, window: int) -> np.ndarray:
    """First index of the ``window`` consecutive samples nearest each target time: the window whose
    farthest sample is nearest (for each s, argmin over i of max(s − t_i, t_{i+w−1} − s)); of
    windows equally near within TIME_TOLERANCE, the earliest.  Stamps that differ by rounding give
    the same windows."""
    w = min(window, t.size)
    j = np.searchsorted(t, at)
    cand = np.clip(j[:, None] + np.arange(-w, 1)[None, :], 0, t.size - w)  # every window holding j-1 or j
    reach = np.maximum(at[:, None] - t[cand], t[cand + w - 1] - at[:, None])
    best = reach.min(axis=1, keepdims=True)
    first = np.argmax(reach <= best + TIME_TOLERANCE, axis=1)  # candidates increase: the earliest
    return cand[np.arange(at.size), first]


def _local_poly(t: np.ndarray, y: np.ndarray, at: np.ndarray, window: int, derivatives: int):
    """Value (and up to 2 derivatives) at ``at`` of a least-squares cubic through the ``window``
    samples nearest each target time (:func:`nearest_windows`); y (M, J) → list of (len(at), J)."""
    w = min(window, t.size)
    out = [np.empty((at.size, y.shape[1])) for _ in range(derivatives + 1)]
    for n, (s, i) in enumerate(zip(at, nearest_windows(t, at, w))):
        tt = t[i : i + w] - s
        scale = max(float(np.max(np.abs(tt))), 1e-12)
        A = np.vander(tt / scale, 4, increasing=True)
        c = np.linalg.lstsq(A, y[i : i + w], rcond=None)[0]  # (4, J): y ≈ Σ c_k (τ/scale)^k
        out[0][n] = c[0]
        if derivatives >= 1:
            out[1][n] = c[1] / scale
        if derivatives >= 2:
            out[2][n] = 2.0 * c[2] / scale**2
    return out


def resample_demonstration(
    demo: Demonstration, at: np.ndarray, *, window: int = 7
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and accelerations (each (len(at), J)) at the times ``at`` (the module
    docstring gives the method).  ``at`` must lie within the demonstration (half a step of slack)."""
    at = np.asarray(at, dtype=float)
    t = demo.times
    slack = 0.5 * float(np.max(np.diff(t))) + 1e-9
    if at.min() < t[0] - slack or at.max() > t[-1] + slack:
        raise DemoError(
            f"demonstration ({demo.source}) covers [{t[0]:g}, {t[-1]:g}] s, not the times "
            f"[{at.min():g}, {at.max():g}] s it is needed at"
        )
    q, v, a = _local_poly(t, demo.positions, at, window, 2)
    nearest = _nearest(t, at)
    exact = np.abs(t[nearest] - at) <= TIME_TOLERANCE
    for rec, derived, _d in ((demo.velocities, v, 1), (demo.accelerations, a, 2)):
        if rec is None:
            continue
        rec = np.asarray(rec, dtype=float)
        if exact.all():
            derived[:] = rec[nearest]
        else:
            derived[:] = _local_poly(t, rec, at, window, 0)[0]
    if exact.all():
        q = demo.positions[nearest]
    return q, v, a

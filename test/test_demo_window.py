"""The demonstration fit's local cubic window (demonstration.nearest_windows): the same samples read
from an MCAP file and from a CSV file, whose stamps differ by rounding (~1e-14 s), give the same θ."""

from __future__ import annotations

import numpy as np
from test_demo_fit import _min_jerk, _write_joint_states

from dmp_executor.demo_fit import fit_discrete
from dmp_executor.demonstration import TIME_TOLERANCE, nearest_windows, read_bag, read_csv


def test_the_same_samples_from_an_mcap_and_a_csv_give_the_same_theta(tmp_path):
    k = np.arange(101)
    rel = k * 0.01  # 100 Hz: every DMP step time t_i = (i + 1)·T/N is a sample time
    q = _min_jerk(rel, np.array([0.1, -0.2]), [0.9, 0.4])
    csv = tmp_path / "demo.csv"
    csv.write_text("time,a,b\n" + "".join(f"{float(t)!r},{float(x)!r},{float(y)!r}\n" for t, (x, y) in zip(rel, q)))
    mcap = _write_joint_states(tmp_path / "demo.mcap", [(100.0 + t, {"a": x, "b": y}) for t, (x, y) in zip(rel, q)])
    from_csv, from_mcap = read_csv(csv), read_bag(mcap, "joint_states")
    np.testing.assert_array_equal(from_csv.positions, from_mcap.positions)
    stamps = from_mcap.times - from_mcap.times[0]
    assert 0 < np.max(np.abs(stamps - from_csv.times)) < 1e-12  # the same samples, stamps rounded otherwise
    a, b = fit_discrete(from_csv), fit_discrete(from_mcap)
    # equal to 1e-9 of θ's size (|θ| ~ 1e4 here; the stamps' rounding alone moves it by ~3e-13 of that;
    # a window chosen by the rounding moved it by 1.4e-3)
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9 * np.max(np.abs(a.theta)))
    np.testing.assert_allclose(a.fields["goal"], b.fields["goal"], rtol=0, atol=1e-9)


def test_the_window_holds_the_7_nearest_samples_and_the_earlier_on_a_tie():
    t = np.arange(20) * 0.1
    at = np.array([0.0, 0.5, 0.55, 0.55 + 1e-14, 0.55 - 1e-14, 0.61, 1.9])
    first = nearest_windows(t, at, 7)
    for s, i in zip(at, first):
        far = np.max(np.abs(t[i : i + 7] - s))
        others = np.sort(np.abs(np.delete(t, np.arange(i, i + 7)) - s))
        assert far <= others[0] + TIME_TOLERANCE  # no sample outside is nearer than the farthest inside
    # 0.55 lies midway between 0.5 and 0.6: 0.2 … 0.8 and 0.3 … 0.9 are equally near; the earlier wins,
    # whatever the rounding of the target time
    assert list(first[2:5]) == [2, 2, 2]
    assert list(first[[0, 1, 5, 6]]) == [0, 2, 3, 13]

"""Post-analysis of run recordings (pi2_analysis), its tables: the summary row of a run (every column
against the recording's own numbers and pi2_learner.convergence), the per-update table, and both as
Markdown and CSV that parse back (CSV exactly).

Recordings are synthetic but exact (test/tools/make_recording.py; the shared ones come from
analysis_helpers.py).
"""

from __future__ import annotations

import csv

import analysis_helpers
import numpy as np
import pytest
from analysis_helpers import U
from analysis_helpers import parse_markdown as _parse_markdown

import pi2_analysis as an
from pi2_learner.convergence import convergence, first_within

# the shared recordings (module fixtures), bound here for pytest to find
rec_dir, discrete, rhythmic, interrupted = (
    analysis_helpers.rec_dir,
    analysis_helpers.discrete,
    analysis_helpers.rhythmic,
    analysis_helpers.interrupted,
)


@pytest.mark.parametrize("which", ["discrete", "rhythmic"])
def test_summary_row(which, request):
    exp = request.getfixturevalue(which)
    run = an.load_run(exp.path)
    (row,) = an.summary([run])
    assert list(row) == list(an.SUMMARY_COLUMNS)
    costs = np.asarray(exp.costs)
    conv = convergence(costs)
    opt = run.optimum
    assert row["file"] == exp.path.name and row["task"] == exp.task.name and row["variant"] == run.variant
    assert row["seed"] == exp.config["seed"] and row["updates"] == U and row["planned"] == U
    assert row["complete"] is True and row["end"] == "completed"
    assert row["initial_cost"] == costs[0] and row["final_cost"] == costs[-1]
    assert row["final_over_optimum"] >= 1 - 1e-9
    assert row["final_over_optimum"] == costs[-1] / opt
    assert (row["converged_at"], row["decrease_95_at"], row["settled_1pct_at"]) == (
        conv.update,
        conv.decrease_95,
        conv.settled_1pct,
    )
    assert row["within_5pct_at"] == first_within(costs, opt, 0.05)
    assert row["within_1pct_at"] == first_within(costs, opt, 0.01)
    for key, value in exp.final_constraints.items():
        assert row[key] == pytest.approx(value, rel=1e-12, abs=1e-15)
    if exp.task.kind == "discrete":
        assert row["limit_violation"] is None and row["via_point_distance"] >= 0
    else:
        assert row["via_point_distance"] is None and row["extremum_error"] >= 0


def test_summary_accepts_paths(discrete, interrupted):
    rows = an.summary([discrete.path, str(interrupted.path)])
    assert [r["file"] for r in rows] == ["discrete.mcap", "interrupted.mcap"]


def test_per_update_table(discrete):
    run = an.load_run(discrete.path)
    table = an.per_update_table(run)
    assert len(table) == U + 1
    assert list(table[0]) == list(an.UPDATE_COLUMNS)
    assert [r["update"] for r in table] == list(range(U + 1))
    assert [r["cost"] for r in table] == discrete.costs
    assert [r["exploration"] for r in table] == discrete.exploration
    assert [r["best_rollout_cost"] for r in table] == discrete.best_rollout_cost
    assert all(r["cost_over_optimum"] == r["cost"] / run.optimum for r in table)
    assert table[-1]["best_rollout_cost"] == table[-1]["cost"]  # the final evaluation: K = 1


def test_markdown_and_csv_parse_back(discrete, rhythmic, interrupted, tmp_path):
    runs = [an.load_run(e.path) for e in (discrete, rhythmic, interrupted)]
    rows = an.summary(runs)
    head, body = _parse_markdown(an.to_markdown(rows))
    assert len(head) == len(an.SUMMARY_COLUMNS) and len(body) == 3
    assert "final/J*" in head and "conv" in head
    by = dict(zip(head, body[0]))
    assert by["file"] == "discrete.mcap" and by["variant"] == "pibb-cma" and by["complete"] == "yes"
    assert float(by["final"]) == pytest.approx(rows[0]["final_cost"], rel=1e-5)
    assert float(by["final/J*"]) == pytest.approx(rows[0]["final_over_optimum"], abs=1e-6)
    assert dict(zip(head, body[2]))["complete"] == "no"
    assert dict(zip(head, body[0]))["limit viol"] == "-"
    keys_head, _ = _parse_markdown(an.to_markdown(rows, labels=False))
    assert keys_head == list(an.SUMMARY_COLUMNS)

    path = an.to_csv(rows, tmp_path / "sub" / "summary.csv")
    with open(path, newline="") as f:
        back = list(csv.DictReader(f))
    assert len(back) == 3 and list(back[0]) == list(an.SUMMARY_COLUMNS)
    for row, got in zip(rows, back):
        for k, v in row.items():
            if v is None:
                assert got[k] == ""
            elif isinstance(v, bool):
                assert got[k] == ("true" if v else "false")
            elif isinstance(v, float):
                assert float(got[k]) == v  # exact round trip
            else:
                assert got[k] == str(v)

    upd = an.to_csv(an.per_update_table(runs[0]), tmp_path / "u.csv")
    arr = np.genfromtxt(upd, delimiter=",", names=True)
    np.testing.assert_array_equal(arr["cost"], discrete.costs)
    np.testing.assert_array_equal(arr["update"], np.arange(U + 1))

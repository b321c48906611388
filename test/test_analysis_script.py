"""Post-analysis of run recordings, the script (scripts/analyse_runs.py): it writes the tables and
plots of every recording it is given (files or a directory, Markdown and/or CSV), and exits 2 with the
reason, writing nothing, for a missing file, a file that is not a recording or a bad option.

Recordings are synthetic but exact (test/tools/make_recording.py; the shared ones come from
analysis_helpers.py).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import analysis_helpers
import numpy as np
from analysis_helpers import SCRIPT
from analysis_helpers import check_png as _check_png
from analysis_helpers import parse_markdown as _parse_markdown
from analysis_helpers import script as _script

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import make_foreign  # noqa: E402

# the shared recordings (module fixtures), bound here for pytest to find
rec_dir, discrete, rhythmic, interrupted = (
    analysis_helpers.rec_dir,
    analysis_helpers.discrete,
    analysis_helpers.rhythmic,
    analysis_helpers.interrupted,
)


def test_script_writes_everything(discrete, rhythmic, interrupted, tmp_path):
    out = tmp_path / "analysis"
    p = _script(str(discrete.path), str(rhythmic.path), str(interrupted.path), "--out", str(out))
    assert p.returncode == 0, p.stderr
    head, body = _parse_markdown(p.stdout.split("\nNotes:")[0])
    assert len(body) == 3 and "final/J*" in head
    assert "interrupted.mcap: incomplete" in p.stdout
    for name in (
        "summary.md",
        "summary.csv",
        "costs.png",
        "exploration.png",
        "discrete_updates.csv",
        "rhythmic_updates.csv",
        "interrupted_updates.csv",
        "discrete_trajectory.png",
        "rhythmic_trajectory.png",
        "interrupted_trajectory.png",
    ):
        assert (out / name).is_file(), name
    for png in out.glob("*.png"):
        _check_png(png)
    with open(out / "summary.csv", newline="") as f:
        assert [r["file"] for r in csv.DictReader(f)] == ["discrete.mcap", "rhythmic.mcap", "interrupted.mcap"]
    upd = np.genfromtxt(out / "rhythmic_updates.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(upd["cost"], rhythmic.costs)
    assert (out / "summary.md").read_text().startswith("| file |")


def test_script_format_and_directory(discrete, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    (src / "a.mcap").write_bytes(discrete.path.read_bytes())
    out = tmp_path / "o"
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import analyse_runs
    finally:
        sys.path.remove(str(SCRIPT.parent))
    assert analyse_runs.main([str(src), "--out", str(out), "--format", "csv", "--no-plots"]) == 0
    assert (out / "summary.csv").is_file() and not (out / "summary.md").exists()
    assert (out / "a_updates.csv").is_file() and not list(out.glob("*.png"))
    assert analyse_runs._stems([Path("x/run.mcap"), Path("y/run.mcap")]) == ["x_run", "y_run"]


def test_script_exit_codes(discrete, tmp_path):
    p = _script(str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "o1"))
    assert p.returncode == 2 and "missing.mcap: no such file" in p.stderr
    assert not (tmp_path / "o1").exists()
    foreign = make_foreign(tmp_path / "foreign.mcap")
    p = _script(str(foreign), "--out", str(tmp_path / "o2"))
    assert p.returncode == 2 and "foreign.mcap: not a recording of a pi2 run" in p.stderr
    assert not (tmp_path / "o2").exists()
    text = tmp_path / "x.mcap"
    text.write_text("not mcap")
    p = _script(str(text), "--out", str(tmp_path / "o3"))
    assert p.returncode == 2 and "not an MCAP file" in p.stderr
    p = _script(str(discrete.path), "--format", "xml")
    assert p.returncode == 2  # argparse usage error
    p = _script(str(tmp_path / "o9"))  # a missing directory is a missing file
    assert p.returncode == 2

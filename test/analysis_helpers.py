"""Shared helpers of the post-analysis tests (test_analysis_reading, test_analysis_tables,
test_analysis_plots, test_analysis_script, test_analysis_robot_time): the synthetic recordings they
read, as module fixtures (``rec_dir``, ``discrete``, ``rhythmic``, ``interrupted``), and
checks of what the analysis writes (``check_png``, ``parse_markdown``, ``script``).

Recordings are synthetic but exact: test/tools/make_recording.py runs the in-process learner and
writes every message in the recorder's layout with BagWriter and the contract's encoders, so the
expected numbers are known.  A test module binds the fixtures it uses to names of its own
(``discrete = analysis_helpers.discrete``) so that pytest finds them there; each module makes its
recordings once.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import make_recording  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "scripts" / "analyse_runs.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
U, K = 20, 10


@pytest.fixture(scope="module")
def rec_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("recordings")


@pytest.fixture(scope="module")
def discrete(rec_dir):
    return make_recording(
        rec_dir / "discrete.mcap",
        task="discrete_2d",
        variant="pibb-cma",
        updates=U,
        n_rollouts=K,
        seed=3,
        run_id="disc-run",
    )


@pytest.fixture(scope="module")
def rhythmic(rec_dir):
    return make_recording(
        rec_dir / "rhythmic.mcap",
        task="rhythmic_2d",
        variant="pi2",
        updates=U,
        n_rollouts=K,
        seed=4,
        run_id="rhy-run",
        namespace="/exp1",
        rollout_trajectories=True,
    )


@pytest.fixture(scope="module")
def interrupted(rec_dir):
    return make_recording(
        rec_dir / "interrupted.mcap",
        task="discrete_2d",
        variant="pibb",
        updates=U,
        n_rollouts=K,
        seed=5,
        run_id="int-run",
        stop_after=8,
    )


def check_png(path: Path, min_bytes: int = 15_000) -> tuple[int, int]:
    """A PNG of more than 300 x 200 pixels and ``min_bytes``, that decodes and is not blank; its size."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 300 and height > 200
    assert len(data) > min_bytes, f"{path}: only {len(data)} bytes"
    import matplotlib.image as mpimg

    img = mpimg.imread(path)  # decodes the whole file
    assert img.shape[:2] == (height, width)
    assert float(np.std(img[..., :3])) > 0.01  # not a blank canvas
    return width, height


def parse_markdown(text: str) -> tuple[list[str], list[list[str]]]:
    """A Markdown table's header cells and its rows' cells."""
    lines = [ln for ln in text.strip().splitlines()]
    cells = [[x.strip() for x in ln.strip().strip("|").split("|")] for ln in lines]
    assert all(set(x) <= set("-:") for x in cells[1]), "second line must be the separator"
    return cells[0], cells[2:]


def script(*args: str) -> subprocess.CompletedProcess:
    """``scripts/analyse_runs.py args`` to its end, its output captured."""
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)

"""The documentation's pages (README.md, docs/**/*.md) hold together: every marked command is run (or
its stated output checked) by some test, every relative link and image resolves to a file (and a
heading, for a link to a Markdown page's section), the quick start's test command is what .ci/run
calls, and the paper tutorial's first command runs as written with the outcome it states."""

from __future__ import annotations

import json
import re
from pathlib import Path

import doc_commands
import pytest
from doc_commands import command, markers, pages, run, workspace

ROOT = doc_commands.ROOT
TESTS = Path(__file__).resolve().parent
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.M | re.S)


def _used_markers() -> set[str]:
    """The marker names that tests pass, as string literals, to ``command`` or ``run`` (test/*.py)."""
    used = set()
    for path in TESTS.glob("*.py"):
        used |= set(re.findall(r"""\b(?:command|run)\(\s*["']([A-Za-z0-9_.-]+)["']""", path.read_text()))
    return used


def test_every_marked_command_is_used_by_a_test_and_every_used_marker_exists():
    found, used = set(markers()), _used_markers() - {"one", "two", "three"}  # test_doc_commands' own pages
    assert found - used == set(), f"marked blocks that no test runs: {sorted(found - used)}"
    assert used - found == set(), f"markers tests use that no page has: {sorted(used - found)}"


_SHELL = ("bash", "sh", "shell", "console")


def test_every_shell_block_is_marked_so_a_test_runs_it():
    """Every fenced bash/sh/shell/console block of README.md and docs/ stands directly after a
    ``<!-- command: NAME -->`` line, so (with the test above) no command can be added to a page unrun.
    A record of what was run, not an instruction (docs/reproduction/report.md), is a ``text`` block."""
    unmarked = []
    for page in pages():
        lines, fence = page.read_text(encoding="utf-8").splitlines(), None
        for n, line in enumerate(lines):
            if not line.startswith("```"):
                continue
            if fence is None:
                fence = line[3:].strip()
                if fence in _SHELL and not (n and re.fullmatch(r"<!-- command: [A-Za-z0-9_.-]+ -->", lines[n - 1])):
                    unmarked.append(f"{page.relative_to(ROOT)}:{n + 1}")
            else:
                fence = None
    assert unmarked == [], f"shell blocks without a '<!-- command: NAME -->' line before them: {unmarked}"


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but - and _ dropped, spaces to -."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    return {_anchor(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", text, re.M)}


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    broken = []
    for target in _LINK.findall(text):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{page.relative_to(ROOT)}: broken links {broken}"


def test_the_quick_start_runs_the_test_command_ci_runs():
    lines = [line.split("#")[0].strip() for line in command("quickstart").splitlines()]
    assert lines == ["bash scripts/quickstart.sh", "bash scripts/test.sh"]
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert lines[1] in ci  # .ci/run calls exactly the README's test command
    quickstart = (ROOT / "scripts" / "quickstart.sh").read_text()
    assert "bash scripts/bootstrap.sh" in quickstart and "--record runs/quickstart.mcap --overwrite" in quickstart
    assert "analyse_runs.py runs/quickstart.mcap --out runs/quickstart" in quickstart


def test_the_papers_first_run_as_written(tmp_path):
    """docs/tutorials/reproduce_the_paper.md: 100 PI^BB-CMA updates on discrete 2-D end within 0.1 % of
    J*, first within 1 % at update 70 (a seeded run: the same on this machine every time)."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cwd = workspace(tmp_path / "ws")
    p = run("paper-first-run", cwd, env, timeout=120)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    result = json.loads((cwd / "runs" / "first.json").read_text())["runs"][0]
    conv = result["convergence"]
    assert result["costs"][-1] / conv["reference_cost"] < 1.001 and conv["reference"] == "J*"
    assert conv["within_1pct_at"] == 70


@pytest.mark.slow
def test_the_reach_around_a_disc_as_written(tmp_path):
    """docs/tutorials/your_own_movement.md, block reach-2d: 300 PI^BB-CMA updates take the cost from the
    stated 9.75e8 to 1.72e7, clear of the disc and inside the limits; the path is drawn."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cwd = workspace(tmp_path / "ws")
    p = run("reach-2d", cwd, env, timeout=120)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    result = json.loads((cwd / "runs" / "reach_2d.json").read_text())["runs"][0]
    assert result["costs"][0] == pytest.approx(9.75e8, rel=5e-3) and result["costs"][-1] == pytest.approx(
        1.72e7, rel=5e-3
    )
    assert result["constraints"]["region_clearance"] > 0 and result["constraints"]["limit_violation"] == 0
    assert (cwd / "runs" / "reach_2d.png").stat().st_size > 20_000


def test_the_papers_set_up_as_written():
    """docs/tutorials/reproduce_the_paper.md, block paper-setup, in the checkout itself (scripts/
    bootstrap.sh sets up the .venv of the checkout it is in: in a copy it would re-point the editable
    installs at the copy): set up once already, it finds everything in place and says ready; then
    scripts/env.sh gives the venv's python, localhost-only discovery and a domain id of its own."""
    import os
    import subprocess

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "ROS_DOMAIN_ID")}
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    shown = 'echo "python=$(command -v python) domain=$ROS_DOMAIN_ID range=$ROS_AUTOMATIC_DISCOVERY_RANGE"'
    p = subprocess.run(
        ["bash", "-c", "set -euo pipefail\n" + command("paper-setup") + shown],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert f"bootstrap: ready: {ROOT / '.venv'}" in p.stdout, p.stdout
    said = re.search(r"^python=(\S+) domain=(\d+) range=(\S+)$", p.stdout, re.M)
    assert said and said.group(1) == str(ROOT / ".venv" / "bin" / "python"), p.stdout
    assert 1 <= int(said.group(2)) <= 232 and said.group(3) == "LOCALHOST"


def test_the_analysis_how_to_as_written(tmp_path):
    """docs/howto/analyse_a_run.md, block analyse-runs, as written in a temporary copy of the workspace
    whose runs/ holds two recordings (test/tools/make_recording.py): a run off a robot, and
    runs/robot.mcap, a run on a robot (robot time, executed trajectories).  Each command writes, in its
    --out, the summary table (summary.md, summary.csv), a per-update CSV per run and the cost,
    exploration and trajectory plots; against robot time only the robot's run is analysed."""
    import os
    import sys

    sys.path.insert(0, str(TESTS / "tools"))
    from make_recording import make_recording

    cwd = workspace(tmp_path / "ws")
    (cwd / "runs").mkdir()
    make_recording(cwd / "runs" / "sim.mcap", task="discrete_2d", updates=12, n_rollouts=8, run_id="rsim")
    make_recording(
        cwd / "runs" / "robot.mcap", updates=12, n_rollouts=8, run_id="rrobot", robot_time=(0.5, 1.0), executed=True
    )
    p = run("analyse-runs", cwd, {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, timeout=300)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stdout[-3000:] + p.stderr[-3000:]
    for out, n_runs in (("analysis", 2), ("by_rollouts", 2), ("by_time", 1)):
        made = sorted(f.name for f in (cwd / "runs" / out).iterdir())
        assert {"summary.md", "summary.csv"} <= set(made), (out, made)
        assert len([n for n in made if n.endswith(".csv")]) == 1 + n_runs, (out, made)  # a per-update CSV per run
        for kind in ("cost", "exploration", "trajectory"):
            assert any(kind in n and n.endswith(".png") for n in made), (out, kind, made)
        rows = (cwd / "runs" / out / "summary.csv").read_text().splitlines()
        assert len(rows) == 1 + n_runs, (out, rows)

"""docs/architecture.md stays true: every module of src/ is named in its package's entry (its row of
the package table and its sub-section), every topic in the data-flow picture, the "where to add" guide
covers what it promises, and every path and every dotted name it gives in backticks exists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

from pi2_msgs_py import topics as t

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
PACKAGES = sorted(p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").is_file())
OURS = tuple(PACKAGES)


def rows() -> dict[str, str]:
    """Each package's entry: package name -> its row of the package table and its sub-section
    (``### `name```, a list of its modules) under "Packages and where each concern lives"."""
    out = {}
    for line in DOC.splitlines():
        m = re.match(r"\| \[?`(\w+)`", line)
        if m:
            out[m.group(1)] = line
    packages = section("Packages and where each concern lives")
    for m in re.finditer(r"^### `(\w+)`\n(.*?)(?=^### |\Z)", packages, re.S | re.M):
        if m.group(1) in out:
            out[m.group(1)] += "\n" + m.group(2)
    return out


def section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", DOC, re.S | re.M)
    assert m, f"no section {title!r}"
    return m.group(1)


def backticked() -> list[str]:
    return re.findall(r"`([^`\n]+)`", DOC)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_module_is_named_in_its_packages_row(package):
    row = rows().get(package)
    assert row and "\n" in row, f"package {package} has no row in the table or no sub-section"
    code = ROOT / "src" / package / package
    missing = [
        str(p.relative_to(code))
        for p in sorted(code.rglob("*.py"))
        if p.name != "__init__.py" and f"`{p.relative_to(code)}`" not in row and f"`{p.name}`" not in row
    ]
    assert not missing, f"{package}: modules not named in docs/architecture.md: {', '.join(missing)}"


def test_every_topic_is_in_the_data_flow_picture():
    picture = section("The data flow of one iteration").split("```")[1]
    missing = [tp.name for tp in t.ALL_TOPICS + t.ROBOT_INTERFACE_TOPICS if tp.name.lstrip("/") not in picture]
    assert not missing, f"topics missing from the data-flow picture: {missing}"
    assert t.RESET_SIMULATION in picture


def test_the_guide_says_where_to_add_each_kind_of_thing():
    guide = section("Where to add a thing")
    for thing in ("A learner variant", "An executor kind (a robot)", "A cost term", "An analysis plot"):
        assert f"**{thing}**" in guide, thing


def test_every_path_in_backticks_exists():
    missing = []
    for token in backticked():
        if not re.fullmatch(r"[\w./-]+\.(py|xml|yaml|md|sh)", token) or "/" not in token:
            continue
        first = token.split("/")[0]
        candidates = [ROOT / token, ROOT / "src" / first / token, *(ROOT / "src").glob(f"*/*/{token}")]
        if not any(c.exists() for c in candidates):
            missing.append(token)
    assert not missing, f"paths in docs/architecture.md that do not exist: {missing}"


def test_every_dotted_name_in_backticks_exists():
    missing = []
    for token in sorted(set(backticked())):
        if not re.fullmatch(r"\w+(\.\w+)+", token) or token.split(".")[0] not in OURS:
            continue
        parts = token.split(".")
        for n in range(len(parts), 0, -1):  # the longest importable module, then attributes
            try:
                obj = importlib.import_module(".".join(parts[:n]))
            except ModuleNotFoundError:
                continue
            try:
                for attr in parts[n:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                missing.append(token)
            break
        else:
            missing.append(token)
    assert not missing, f"names in docs/architecture.md that do not exist: {missing}"

"""The commands the documentation shows, found by their marker, not by the prose around them.

A command that a test runs stands in a fenced block directly after a marker line::

    <!-- command: NAME -->
    ```bash
    ...
    ```

`command(NAME)` returns the block's text from whichever page holds it (README.md or a page under docs/), so
rewording or moving the prose never loses it; `markers()` lists every marker with its page, so a test can
check that each documented command is run by some test.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MARKER = re.compile(r"^<!-- command: ([A-Za-z0-9_.-]+) -->\n```[a-z]*\n(.*?)^```$", re.M | re.S)


def pages() -> list[Path]:
    """README.md and every Markdown page under docs/, in a fixed order."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def markers() -> dict[str, tuple[Path, str]]:
    """Every marked command: NAME -> (page, the block's text). A NAME used twice is an error."""
    found: dict[str, tuple[Path, str]] = {}
    for page in pages():
        for match in _MARKER.finditer(page.read_text()):
            name = match.group(1)
            if name in found:
                raise ValueError(f"command marker {name!r} is in {found[name][0]} and in {page}")
            found[name] = (page, match.group(2))
    return found


def command(name: str) -> str:
    """The text of the block marked NAME (its lines as written, comments included)."""
    found = markers()
    if name not in found:
        raise KeyError(f"no block marked '<!-- command: {name} -->' in README.md or docs/ (markers: {sorted(found)})")
    return found[name][1]

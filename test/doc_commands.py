"""The commands the documentation shows, found by their marker, not by the prose around them.

A command that a test runs stands in a fenced block directly after a marker line::

    <!-- command: NAME -->
    ```bash
    ...
    ```

`command(NAME)` returns the block's text from whichever page holds it (README.md or a page under docs/), so
rewording or moving the prose never loses it; `markers()` lists every marker with its page, so a test can
check that each documented command is run by some test (test_docs.py).  `workspace(tmp)` is a directory
that looks like the repository's root to a command written for it, and `run(NAME, cwd, env)` runs a block
there as written, so that what it writes (runs/, a task file in config/) stays in the temporary directory.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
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


#: entries of the repository root a documented command may write into: copied, not linked
_COPIED = ("config",)
_LEFT_OUT = (".git", "runs", "log")


def workspace(tmp: Path) -> Path:
    """``tmp`` made to look like the repository's root: ``config/`` copied (a command may write a task
    file there), every other entry a symlink to the repository's, no ``runs/``.  Returns ``tmp``."""
    tmp.mkdir(parents=True, exist_ok=True)
    for entry in ROOT.iterdir():
        if entry.name in _LEFT_OUT:
            continue
        if entry.name in _COPIED:
            shutil.copytree(entry, tmp / entry.name)
        else:
            (tmp / entry.name).symlink_to(entry)
    return tmp


def run(name: str, cwd: Path, env: dict, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """The block marked NAME run as written by bash (``set -euo pipefail``) in ``cwd``.  Past ``timeout``
    its process group gets SIGINT (a launcher in it then stops the nodes it started), then SIGKILL after
    15 s; the TimeoutExpired carries the output."""
    args = ["bash", "-c", "set -euo pipefail\n" + command(name)]
    p = subprocess.Popen(
        args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGINT)
        try:
            out, err = p.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, err = p.communicate()
        raise subprocess.TimeoutExpired(args, timeout, output=out, stderr=err) from None
    return subprocess.CompletedProcess(args, p.returncode, out, err)


def run_until(
    script: str, cwd: Path, env: dict, ready, timeout: float = 300.0, prefix: tuple[str, ...] | list[str] = ()
) -> subprocess.CompletedProcess:
    """``script`` (a marked block's text, or lines of it) run as :func:`run` runs a block, and stopped
    as Ctrl-C in a terminal stops it: once ``ready`` holds, its process group gets SIGINT, and it has
    60 s to end by itself.  ``ready`` is a regular expression searched in what it printed so far
    (stdout and stderr), or a callable of (stdout, stderr) -> bool.  A command that ends before
    ``ready`` holds is not signalled.  The CompletedProcess has ``interrupted`` (True when it got
    SIGINT); past ``timeout`` without ``ready`` it is stopped the same way and TimeoutExpired raised.
    ``prefix``: a command that runs the shell, e.g. ``ip netns exec NAME`` (it must exec it)."""
    import threading
    import time

    if isinstance(ready, str):
        pattern = re.compile(ready, re.M)

        def ready(out, err, pattern=pattern):  # noqa: ANN001
            return bool(pattern.search(out) or pattern.search(err))

    args = [*prefix, "bash", "-c", "set -euo pipefail\n" + script]
    p = subprocess.Popen(
        args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    chunks: dict[str, list[str]] = {"out": [], "err": []}

    def pump(stream, into):  # noqa: ANN001
        for line in iter(stream.readline, ""):
            into.append(line)
        stream.close()

    pumps = [
        threading.Thread(target=pump, args=(p.stdout, chunks["out"]), daemon=True),
        threading.Thread(target=pump, args=(p.stderr, chunks["err"]), daemon=True),
    ]
    for t in pumps:
        t.start()
    deadline, interrupted, timed_out = time.monotonic() + timeout, False, False
    while p.poll() is None:
        if ready("".join(chunks["out"]), "".join(chunks["err"])):
            interrupted = True
            break
        if time.monotonic() > deadline:
            interrupted = timed_out = True
            break
        time.sleep(0.2)
    if interrupted:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    for t in pumps:
        t.join(timeout=10)
    out, err = "".join(chunks["out"]), "".join(chunks["err"])
    if timed_out:
        raise subprocess.TimeoutExpired(args, timeout, output=out, stderr=err)
    done = subprocess.CompletedProcess(args, p.returncode, out, err)
    done.interrupted = interrupted
    return done

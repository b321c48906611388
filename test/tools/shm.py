"""Fast DDS shared-memory files in /dev/shm: which exist, which a live process maps, and removing
the stale ones a test session left (a SIGKILLed participant cannot remove its own).

Only files that appeared after a snapshot and that no process has open or mapped are removed, so
that other runs on the machine (other domains, other users) are never touched.

    python test/tools/shm.py            # list Fast DDS files, in use or stale
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

SHM = Path("/dev/shm")
PREFIXES = ("fastrtps_", "sem.fastrtps_", "fastdds_", "sem.fastdds_")


def fastdds_files(shm: Path = SHM) -> set[str]:
    """Names of the Fast DDS files in ``shm``."""
    try:
        return {p.name for p in shm.iterdir() if p.name.startswith(PREFIXES)}
    except OSError:
        return set()


def in_use(shm: Path = SHM) -> set[str]:
    """Names of the files in ``shm`` that some process maps or has open (all of /proc that we may read)."""
    used: set[str] = set()
    prefix = str(shm) + "/"
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as f:
                for line in f:
                    i = line.find(prefix)
                    if i >= 0:
                        used.add(line[i + len(prefix) :].strip().split()[0].removesuffix(" (deleted)"))
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith(prefix):
                    used.add(target[len(prefix) :])
        except OSError:
            continue
    return used


def _age(path: Path) -> float:
    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return 0.0


def remove_stale(since: set[str], shm: Path = SHM, min_age: float = 5.0) -> list[str]:
    """Remove the Fast DDS files that were not there in ``since``, that nothing uses and that are at
    least ``min_age`` seconds old (a file being created is not mapped yet); their names.  A file's
    ``_el`` companion (its lock) goes with it."""
    new = fastdds_files(shm) - since
    used = in_use(shm)
    stale = sorted(n for n in new if n not in used and n.removesuffix("_el") not in used and _age(shm / n) >= min_age)
    removed = []
    for name in stale:
        try:
            (shm / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


if __name__ == "__main__":
    files, used = fastdds_files(), in_use()
    for name in sorted(files):
        print(f"{'in use' if name in used else 'stale '}  {name}")
    sys.exit(0)

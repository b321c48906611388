"""Output paths checked before anything is computed: a clear message instead of a traceback at the end."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PathError", "check_output_path", "make_missing_directory"]


class PathError(ValueError):
    """An output path that cannot be written; the message names the option and the path."""


def check_output_path(
    path: str | os.PathLike | None, what: str, *, exists_ok: bool = True, one_new_directory: bool = False
) -> Path | None:
    """Refuse ``path`` (named ``what`` in the message, e.g. ``--record``) unless a file can be
    written there: its directory exists and is writable, and it is not a directory itself (an
    existing file is overwritten, unless ``exists_ok`` is False).  With ``one_new_directory`` the
    directory may be missing if its own parent exists (``runs/`` of a fresh checkout): it is
    returned, for the caller to create (:func:`make_missing_directory`) once everything is checked.
    Nothing is created here."""
    if path is None or str(path) == "":
        return None
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise PathError(f"{what}: {str(p)!r} is a directory; give a file name")
    if not parent.is_dir():
        grand = parent.parent if str(parent.parent) else Path(".")
        if one_new_directory and grand.is_dir() and not parent.exists():
            if not os.access(grand, os.W_OK | os.X_OK):
                raise PathError(f"{what}: cannot create the directory {str(parent)!r} (permission denied)")
            return parent
        raise PathError(f"{what}: the directory {str(parent)!r} of {str(p)!r} does not exist (create it first)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{what}: cannot write into the directory {str(parent)!r} (permission denied)")
    if p.exists():
        if not exists_ok:
            raise PathError(f"{what}: {str(p)!r} exists already")
        if not os.access(p, os.W_OK):
            raise PathError(f"{what}: cannot overwrite {str(p)!r} (permission denied)")
    return None


def make_missing_directory(directory: Path | None, what: str) -> None:
    """Create the one missing directory :func:`check_output_path` returned, and say so."""
    if directory is not None and not directory.is_dir():
        directory.mkdir()
        print(f"{what}: created the directory {str(directory)!r}", flush=True)

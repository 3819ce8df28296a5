"""The files of a recorded sequence: a folder, a glob pattern or a list, in natural order."""

from __future__ import annotations

import glob
import os
from pathlib import Path

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import natural_key
from problems.formats.reader import CLOUD_EXTENSIONS

__all__ = ["sequence_files", "natural_key"]


def sequence_files(clouds) -> list[Path]:
    """The cloud files of a folder or a glob pattern, in natural name order.

    Parameters
    ----------
    clouds : str, path-like, or a list of paths
        A folder (its files with a cloud extension; others are ignored), a glob pattern
        (``"rec/frame_*.ply"``), or an explicit list (kept in the order given).

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> for n in ("f10.ply", "f2.ply", "f1.ply", "notes.md"):
    ...     _ = open(os.path.join(d, n), "w").write("")
    >>> [p.name for p in sequence_files(d)]
    ['f1.ply', 'f2.ply', 'f10.ply']
    """
    if isinstance(clouds, (list, tuple)):
        files = [Path(p) for p in clouds]
        where = "the list of files"
    else:
        text = os.fspath(clouds)
        p = Path(text)
        if p.is_dir():
            files = [f for f in p.iterdir()
                     if f.suffix.lower() in CLOUD_EXTENSIONS and not f.name.startswith(".")]
            where = text
        elif glob.has_magic(text):
            files = [Path(f) for f in glob.glob(text)]
            where = text
        elif p.exists():
            files = [p]
            where = text
        else:
            raise InvalidFileError(text, "no such folder, file or matching files")
        files = sorted((f for f in files if not f.is_dir()), key=lambda f: natural_key(f.name))
    if not files:
        raise InvalidFileError(where, "no point-cloud files (extensions "
                                      f"{', '.join(CLOUD_EXTENSIONS)})")
    return files

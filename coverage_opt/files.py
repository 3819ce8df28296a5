"""Atomic file output: a temporary file beside the target, renamed over it on success.

The lowest layer (it needs only the errors module), so that every layer can write
files without ever leaving a damaged one behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from coverage_opt.errors import InvalidFileError

__all__ = ["atomic_path", "atomic_write"]


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    For writers that need a file name rather than a handle (e.g. HiGHS's
    ``writeModel``, which picks the format from ``suffix``). On any error the
    temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidFileError(path, f"folder {str(folder)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        yield tmp
        # mkstemp creates 0600; give the file the permissions open() would have
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write(path, write, *, binary: bool = False) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it over."""
    with atomic_path(path) as tmp, open(tmp, "wb" if binary else "w") as fh:
        write(fh)

"""Safe file input and output: bounded reads, checked and atomic writes.

The lowest layer (it needs only the errors module), so that every layer can read
files without running out of memory and write files without ever leaving a damaged
one behind.

Output rules (every writer of coverage-opt goes through :func:`atomic_path`):

- the data goes to a temporary file beside the target, renamed over it on success,
  so a failure leaves the target as it was;
- a target that is a symbolic link is followed: the file it points to is replaced
  (the link stays a link);
- a target that is a folder (or a name ending in ``/``), a device, a pipe or a socket
  is refused with an error naming the target, before anything is written;
- :func:`check_output` also refuses a target that is one of the inputs of the same
  command (the same file, by ``os.path.samefile`` or by real path).

Input rules: :func:`read_bytes` reads at most a limit (default
:data:`MAX_READ_BYTES`, overridable with the environment variable
``COVERAGE_OPT_MAX_READ_MB``) and fails with a clear message above it; devices and
pipes are read in blocks up to the same limit.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import stat
import tempfile
from collections.abc import Callable, Collection, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coverage_opt.environment import MAX_MIB, env_number
from coverage_opt.errors import InvalidFileError
from coverage_opt.interrupts import deferred_signals

if TYPE_CHECKING:
    import numpy as np

__all__ = ["atomic_path", "atomic_write", "read_bytes", "check_output", "read_limit",
           "MAX_READ_BYTES", "output_target", "load_npz", "require_folder", "temp_prefix",
           "sibling_temp", "write_error", "remove_quietly", "NAME_MAX", "natural_key"]

#: Default size limit of a file read by coverage-opt (bytes): 2 GiB.
MAX_READ_BYTES = 2 << 30
_BLOCK = 1 << 20


def read_limit() -> int:
    """The read limit in bytes: ``COVERAGE_OPT_MAX_READ_MB`` (MiB) or the default.

    The variable is parsed strictly (:func:`coverage_opt.environment.env_number`):
    ``inf``, ``nan``, a negative or zero value is refused with a message naming it.

    Returns
    -------
    int
        The most bytes a read of coverage-opt takes from one file.

    Raises
    ------
    InvalidEnvironmentError
        When ``COVERAGE_OPT_MAX_READ_MB`` is set to something else than a number > 0.

    Examples
    --------
    >>> read_limit() > 0
    True
    """
    mb = env_number("COVERAGE_OPT_MAX_READ_MB", maximum=MAX_MIB)
    if mb is None:
        return MAX_READ_BYTES
    return max(1, int(mb * (1 << 20)))


def size_text(n: float) -> str:
    """A byte count in readable units.

    Parameters
    ----------
    n : float
        A number of bytes.

    Returns
    -------
    str
        ``n`` in B, KiB (one decimal), MiB (one decimal) or GiB (two decimals).

    Examples
    --------
    >>> size_text(512), size_text(3 << 20), size_text(5 << 30)
    ('512 B', '3.0 MiB', '5.00 GiB')
    """
    if n < 1 << 10:
        return f"{int(n)} B"
    if n < 1 << 20:
        return f"{n / (1 << 10):.1f} KiB"
    if n < 1 << 30:
        return f"{n / (1 << 20):,.1f} MiB"
    return f"{n / (1 << 30):,.2f} GiB"


_mib = size_text


def read_bytes(path: str | os.PathLike[str], *, limit: int | None = None,
               sniff: Callable[[bytes], object] | None = None,
               regular: bool = False) -> bytes:
    """The bytes of ``path``, at most ``limit`` of them (default :func:`read_limit`).

    Parameters
    ----------
    path : str or Path
        The file to read.
    limit : int, optional
        A file larger than this is refused without reading it (a regular file) or
        as soon as more has been read (a device or pipe).
    sniff : callable, optional
        Called with the first block read; raises (e.g. :class:`InvalidFileError`)
        when the start shows the file cannot be what the caller wants, so that
        ``/dev/zero`` fails at once instead of at the limit.
    regular : bool
        Refuse anything but a regular file (for formats that need to seek).

    Returns
    -------
    bytes
        The whole content of the file.

    Raises
    ------
    InvalidFileError
        For a missing or unreadable file, a folder, a non-regular file when
        ``regular``, or a file above the limit.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.txt"
    >>> _ = p.write_text("hello")
    >>> read_bytes(p)
    b'hello'
    """
    path = Path(path)
    limit = read_limit() if limit is None else int(limit)
    data: bytes
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise InvalidFileError(path, "no such file") from None
    except IsADirectoryError:
        raise InvalidFileError(path, "is a folder, not a file") from None
    except OSError as exc:
        raise InvalidFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    with fh:
        st = os.fstat(fh.fileno())
        if stat.S_ISDIR(st.st_mode):
            raise InvalidFileError(path, "is a folder, not a file")
        is_reg = stat.S_ISREG(st.st_mode)
        if regular and not is_reg:
            raise InvalidFileError(path, "is not a regular file (a device, pipe or socket)")
        if is_reg and st.st_size > limit:
            raise InvalidFileError(path, f"is {_mib(st.st_size)}, larger than the read limit "
                                         f"of {_mib(limit)} (set COVERAGE_OPT_MAX_READ_MB "
                                         "to raise it)")
        try:
            if is_reg:
                data = fh.read(limit + 1)
                if sniff is not None:
                    sniff(data[:_BLOCK])
            else:
                parts: list[bytes] = []
                total = 0
                while total <= limit:
                    block = fh.read(min(_BLOCK, limit + 1 - total))
                    if not block:
                        break
                    if not parts and sniff is not None:
                        sniff(block)
                    parts.append(block)
                    total += len(block)
                data = b"".join(parts)
        except OSError as exc:
            raise InvalidFileError(path, f"cannot be read ({exc.strerror or exc})") from None
        except MemoryError:
            raise InvalidFileError(path, f"too large to read into this machine's memory "
                                         f"({_mib(st.st_size) if is_reg else 'a stream'}; "
                                         "lower COVERAGE_OPT_MAX_READ_MB to refuse such "
                                         "files up front)") from None
    if len(data) > limit:
        raise InvalidFileError(path, f"is larger than the read limit of {_mib(limit)} (set "
                                     "COVERAGE_OPT_MAX_READ_MB to raise it)")
    return data


def output_target(path: str | os.PathLike[str]) -> Path:
    """The file a write to ``path`` replaces: ``path``, or the target of a symlink.

    Raises :class:`InvalidFileError` (naming ``path``) for a folder, a name ending in
    a path separator, a device, pipe or socket, or a missing folder.

    Parameters
    ----------
    path : str or Path
        The output name given by the caller.

    Returns
    -------
    Path
        ``path`` itself, or the real path a symbolic link ``path`` points to.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> output_target(d / "out.json") == d / "out.json"
    True
    """
    text = os.fspath(path)
    if not text:
        raise InvalidFileError(path, "empty output name")
    if text.endswith(("/", os.sep)):
        raise InvalidFileError(path, "names a folder; give a file name (e.g. "
                                     f"{text}out.json)")
    p = Path(text)
    real = Path(os.path.realpath(p)) if p.is_symlink() else p
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InvalidFileError(path, f"cannot be written ({exc.strerror or exc})") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InvalidFileError(path, "is a folder; give a file name")
        if not stat.S_ISREG(st.st_mode):
            raise InvalidFileError(path, "is not a regular file (a device, pipe or socket); "
                                         "refusing to replace it")
    folder = real.parent if str(real.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidFileError(path, f"folder {str(folder)!r} does not exist")
    return real


def require_folder(path: str | os.PathLike[str] | None) -> None:
    """Fail early (before long work) when the folder of the file ``path`` does not exist.

    Parameters
    ----------
    path : str or Path or None
        An output file to be written later; None (no output) passes.

    Raises
    ------
    InvalidFileError
        When the folder of ``path`` is not an existing folder.
    """
    if path is None:
        return
    folder = Path(path).parent
    if str(folder) and not folder.is_dir():
        raise InvalidFileError(path, f"folder {str(folder)!r} does not exist")


def _same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    try:
        if os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def check_output(path: str | os.PathLike[str],
                 inputs: Iterable[str | os.PathLike[str] | None] = ()) -> Path:
    """Check an output path before any work: :func:`output_target`'s rules, and not
    one of ``inputs`` (the files the same command reads). Returns the target.

    Parameters
    ----------
    path : str or Path
        The output name given by the caller.
    inputs : iterable of str or Path or None
        The files the same command reads; None entries (an input not given) are skipped.

    Returns
    -------
    Path
        The file the write will replace (:func:`output_target`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "in.json").write_text("{}")
    >>> check_output(d / "in.json", [d / "in.json"])
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: ...in.json: is also an input of this command; refusing to overwrite it
    """
    target = output_target(path)
    for src in inputs:
        if src is None:
            continue
        if _same_file(src, path) or _same_file(src, target):
            raise InvalidFileError(path, "is also an input of this command; refusing to "
                                         "overwrite it")
    return target


#: Longest file name (bytes) when the file system does not say (POSIX NAME_MAX).
NAME_MAX = 255
#: errno values of a write that failed for lack of room, quota or a read-only disk.
_WRITE_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS",
                                                      "EIO") if hasattr(errno, n))


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def temp_prefix(target: str | os.PathLike[str], suffix: str = ".tmp") -> str:
    """The start of a temporary file's name beside ``target``, within the name limit.

    ``.NAME.`` when ``.NAME.`` + 8 random characters + ``suffix`` fits the file
    system's limit on a name (NAME_MAX, 255 bytes); else the name is cut and a hash of
    the whole name keeps temporaries of different targets apart, so that a legal
    255-byte output name can be written.

    Parameters
    ----------
    target : str or Path
        The file to be written.
    suffix : str
        The ending the temporary file will have.

    Returns
    -------
    str
        The prefix for :func:`tempfile.mkstemp`.

    Examples
    --------
    >>> temp_prefix("out.json")
    '.out.json.'
    >>> len(temp_prefix("x" * 255).encode()) + 8 + len(".tmp") <= 255
    True
    """
    target = Path(target)
    name = target.name
    limit = _name_max(target.parent if str(target.parent) else Path("."))
    room = limit - 8 - len(os.fsencode(suffix))
    prefix = f".{name}."
    if len(os.fsencode(prefix)) <= room:
        return prefix
    tag = hashlib.sha1(os.fsencode(name)).hexdigest()[:12]
    keep = os.fsencode(name)[: max(0, room - len(tag) - 3)].decode("utf-8", "ignore")
    return f".{keep}~{tag}."


def sibling_temp(target: str | os.PathLike[str], suffix: str = ".tmp",
                 folder: str | os.PathLike[str] | None = None) -> tuple[int, str]:
    """Create a temporary file beside ``target`` (:func:`temp_prefix`); its fd and path.

    Parameters
    ----------
    target : str or Path
        The file the temporary belongs to (named in a failure).
    suffix : str
        The ending of the temporary's name.
    folder : str or Path, optional
        Where to create it (default: the folder of ``target``).

    Returns
    -------
    fd : int
        The open file descriptor (the caller closes it).
    path : str
        The temporary file.

    Raises
    ------
    InvalidFileError
        When it cannot be created (a read-only or full folder), naming ``target``.
    """
    t = Path(target)
    where = Path(folder) if folder is not None else (t.parent if str(t.parent) else Path("."))
    try:
        return tempfile.mkstemp(prefix=temp_prefix(t, suffix), suffix=suffix, dir=where)
    except OSError as exc:
        raise write_error(target, exc) from None


def write_error(path: str | os.PathLike[str], exc: OSError) -> InvalidFileError:
    """The one-line error of a write to ``path`` that failed with ``exc``.

    Parameters
    ----------
    path : str or Path
        The output the user named (not the temporary file).
    exc : OSError
        What the write raised (``ENOSPC``: the disk is full).

    Returns
    -------
    InvalidFileError
        ``PATH: cannot be written (No space left on device: the file system is full)``.

    Examples
    --------
    >>> print(write_error("rows.jsonl", OSError(errno.ENOSPC, "No space left on device")))
    rows.jsonl: cannot be written (No space left on device: the file system is full)
    """
    why = exc.strerror or str(exc) or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        why += ": the file system is full"
    elif exc.errno == getattr(errno, "EDQUOT", None):
        why += ": the disk quota is used up"
    elif exc.errno == errno.ENAMETOOLONG:
        why += ": the name is longer than the file system allows"
    return InvalidFileError(path, f"cannot be written ({why})")


def remove_quietly(*paths: str | os.PathLike[str] | None) -> None:
    """Remove files, ignoring those already gone; signals wait until it is done.

    Parameters
    ----------
    *paths : str or Path or None
        The files (None entries are skipped).
    """
    with deferred_signals():
        for p in paths:
            if p is None:
                continue
            with contextlib.suppress(OSError):
                os.unlink(p)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    For writers that need a file name rather than a handle (e.g. HiGHS's
    ``writeModel``, which picks the format from ``suffix``). On any error, and on
    an interrupt (SIGINT, or SIGTERM under :func:`coverage_opt.interrupts.signal_handlers`),
    the temporary file is removed and ``path`` is left as it was. A symlink is
    followed (its target is replaced); a folder, device, pipe or socket is refused.
    A write that fails for lack of room (``ENOSPC``), quota or a read-only disk is an
    :class:`InvalidFileError` naming ``path``.

    Parameters
    ----------
    path : str or Path
        The file to write.
    suffix : str
        The ending of the temporary file's name.

    Yields
    ------
    str
        The temporary file to write to, in the folder of the target.
    """
    target = output_target(path)
    tmp: str | None = None
    try:
        # a signal between creating the file and the cleanup's reach left it behind:
        # it is held until tmp is known, then removes it below
        with deferred_signals():
            fd, tmp = sibling_temp(target, suffix)
            os.close(fd)
        try:
            yield tmp
        except OSError as exc:
            if exc.errno in _WRITE_ERRNOS or exc.filename in (None, tmp):
                raise write_error(path, exc) from None
            raise
        # mkstemp creates 0600; give the file the permissions open() would have
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        try:
            with deferred_signals():  # renamed, or not: never half-way
                os.replace(tmp, target)
        except IsADirectoryError:  # became a folder meanwhile
            raise InvalidFileError(path, "is a folder; give a file name") from None
        except OSError as exc:
            raise write_error(path, exc) from None
    except BaseException:
        if tmp is not None:
            remove_quietly(tmp)
        raise


def atomic_write(path: str | os.PathLike[str], write: Callable[[Any], object], *,
                 binary: bool = False) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it over.

    Parameters
    ----------
    path : str or Path
        The file to write (rules of :func:`atomic_path`).
    write : callable
        Called once with the open file handle; writes the content.
    binary : bool
        Open the handle in binary mode (``"wb"``) instead of text mode (``"w"``).
    """
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "wb" if binary else "w") as fh:
                write(fh)
        except OSError as exc:  # disk full, quota: name the output, not the temp file
            raise write_error(path, exc) from None


def load_npz(path: str | os.PathLike[str], keys: Collection[str], *,
             optional: Collection[str] = (), extra_ok: bool = False) -> dict[str, np.ndarray]:
    """Arrays of an ``.npz`` file, read without pickle; the members (``keys`` required,
    ``optional`` allowed, nothing else) and their uncompressed sizes (against
    :func:`read_limit`) are checked before anything is decompressed. Every problem
    is an :class:`InvalidFileError` naming ``path``.

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file.
    keys : collection of str
        Members that must be there.
    optional : collection of str
        Members that may be there.
    extra_ok : bool
        Allow (and skip) members that are neither in ``keys`` nor in ``optional``.

    Returns
    -------
    dict of str to numpy.ndarray
        The arrays of ``keys`` and of the ``optional`` members present.
    """
    import zipfile

    import numpy as np

    path = Path(path)
    if path.is_dir():
        raise InvalidFileError(path, "is a folder, not a file")
    if path.exists() and not path.is_file():
        raise InvalidFileError(path, "is not a regular file (a device, pipe or socket)")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except FileNotFoundError:
        raise InvalidFileError(path, "no such file") from None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        raise InvalidFileError(path, "not an .npz archive (a zip of .npy arrays)") from None
    names = {info.filename.removesuffix(".npy"): info for info in infos}
    missing = [k for k in keys if k not in names]
    if missing:
        raise InvalidFileError(path, f"lacks {', '.join(missing)}")
    extra = sorted(set(names) - set(keys) - set(optional))
    if extra and not extra_ok:
        raise InvalidFileError(path, f"unexpected member {extra[0]!r}")
    total = sum(info.file_size for info in infos)
    if total > read_limit():
        raise InvalidFileError(path, f"holds {total / (1 << 20):,.1f} MiB uncompressed, more "
                               "than the read limit (set COVERAGE_OPT_MAX_READ_MB to raise it)")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.array(z[k]) for k in list(keys) + [k for k in optional if k in names]}
    except MemoryError:
        raise InvalidFileError(path, f"too large to load into this machine's memory ("
                                     f"{size_text(total)} uncompressed)") from None
    except Exception as exc:  # noqa: BLE001 - zip, pickle refusal, short reads: one line
        raise InvalidFileError(path, f"not a readable .npz ({type(exc).__name__}: "
                                     f"{str(exc).splitlines()[0] if str(exc) else 'corrupt'})"
                               ) from None


def natural_key(name: str) -> list[tuple[int, int, str]]:
    """Sort key that orders the digit runs of a name by value (``f2`` before ``f10``).

    Parameters
    ----------
    name : str
        A file name.

    Returns
    -------
    list of tuple
        One ``(0, value, text)`` per digit run and one ``(1, 0, lowercase text)`` per
        other run, in order.

    Examples
    --------
    >>> sorted(["f10.ply", "F2.ply", "f1.ply"], key=natural_key)
    ['f1.ply', 'F2.ply', 'f10.ply']
    """
    return [(0, int(t), t) if t.isdecimal() else (1, 0, t.lower())
            for t in re.split(r"(\d+)", name) if t]

"""Text tables: ``.csv``, ``.txt``, ``.xyz``, ``.xyzn``, ``.xyzrgb``, ``.pts`` and the vertices of
``.obj``."""

from __future__ import annotations

import re

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes
from problems.formats.checks import _normal_columns

__all__ = ["is_number"]

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)",
                     re.IGNORECASE)
# Characters of plain numbers: a table made only of these parses strictly in numpy
# (which rejects malformed numbers such as "1e" or "--1" but accepts "1_000").
_NUMBER_CHARS = frozenset("0123456789+-.eE")
_NAME_START = re.compile(r"[\"']?[A-Za-z_]")


def _text(path) -> str:
    try:
        return read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InvalidFileError(path, "not a text file (not UTF-8)") from None


def _rows(text, first_line=1):
    """(line number, stripped text) of the lines that are neither blank nor comments."""
    out = []
    for i, ln in enumerate(text.splitlines()):
        s = ln.strip()
        if s and not s.startswith("#"):
            out.append((first_line + i, s))
    return out


def _splitter(first: str):
    delim = "," if "," in first else (";" if ";" in first else None)
    if delim is None:
        return str.split
    # a delimiter that ends the line (``1,2,3,``, as spreadsheets write) opens no column
    return lambda line: [c.strip() for c in line.rstrip().removesuffix(delim).split(delim)]


def is_number(token: str) -> bool:
    """Whether ``token`` is a plain decimal number (or nan / inf).

    Parameters
    ----------
    token : str
        One field of a text table, stripped.

    Returns
    -------
    bool
        True for ``1.5``, ``-2e3``, ``.5``, ``nan``, ``inf``; False for ``1_000``,
        ``0x10``, ``1,5`` or anything else.

    Examples
    --------
    >>> is_number("-2e3"), is_number("nan"), is_number("1_000")
    (True, True, False)
    """
    return _NUMBER.fullmatch(token) is not None


def _numbers(path, toks, numbers, width, prefix=""):
    """A float table (rows, width) from token rows, numbers parsed strictly."""
    flat = [t for row in toks for t in row]
    fast = all(_NUMBER_CHARS.issuperset(t) and t for t in flat)
    if fast:
        try:
            return np.array(flat, dtype=float).reshape(len(toks), width)
        except ValueError:
            pass
    for no, row in zip(numbers, toks, strict=True):
        for v in row:
            if not is_number(v):
                raise InvalidFileError(path, f"{prefix}line {no}: {v!r} is not a number")
    return np.array(flat, dtype=float).reshape(len(toks), width)


def _uniform_width(path, rows, toks, width=None, minimum=None, prefix=""):
    if width is None:
        width = len(toks[0])
        if minimum is not None and width < minimum:
            raise InvalidFileError(path, f"{prefix}line {rows[0][0]}: expected at least "
                                         f"{minimum} columns, got {width}")
    for (lineno, _), t in zip(rows, toks, strict=True):
        if len(t) != width:
            raise InvalidFileError(path, f"{prefix}line {lineno}: expected {width} columns, "
                                         f"got {len(t)}")
    return width


def _load_csv(path):
    rows = _rows(_text(path))
    if not rows:
        raise InvalidFileError(path, "no data rows")
    split = _splitter(rows[0][1])
    head = split(rows[0][1])
    names = None
    if not all(is_number(c) for c in head) and any(_NAME_START.match(c) for c in head):
        names = [c.strip("\"'").lower() for c in head]
        rows = rows[1:]
        if not rows:
            raise InvalidFileError(path, "a header but no data rows")
    width = len(head)
    if names is not None and all(n in names for n in ("x", "y", "z")):
        cols = [names.index(n) for n in ("x", "y", "z")]
        normal_cols = _normal_columns(path, names, "the header")
    elif width in (3, 6):
        cols, normal_cols = [0, 1, 2], ([3, 4, 5] if width == 6 else None)
    else:
        what = "header" if names is not None else "first row"
        raise InvalidFileError(path, f"the {what} has {width} columns; expected 3 (x, y, z), "
                                     "6 (x, y, z, nx, ny, nz), or a header naming x, y, z")
    toks = [split(ln) for _, ln in rows]
    _uniform_width(path, rows, toks, width)
    table = _numbers(path, toks, [n for n, _ in rows], width)
    return table[:, cols], (table[:, normal_cols] if normal_cols else None)


def _load_xyz_like(path, *, exact=None, count_line=False):
    rows = _rows(_text(path))
    if not rows:
        raise InvalidFileError(path, "no data rows")
    declared = None
    if count_line:
        first = rows[0][1].split()
        if len(first) == 1:
            if not re.fullmatch(r"\d+", first[0]):
                raise InvalidFileError(path, f"line {rows[0][0]}: the point count {first[0]!r} "
                                             "is not a non-negative integer")
            declared = int(first[0])
            rows = rows[1:]
            if not rows:
                raise InvalidFileError(path, f"the file declares {declared} points but has no "
                                             "data rows")
    split = _splitter(rows[0][1])
    toks = [split(ln) for _, ln in rows]
    if exact is None:  # x, y, z first; further columns (intensity, colour) are skipped
        for (lineno, _), t in zip(rows, toks, strict=True):
            if len(t) < 3:
                least = "at least " if lineno == rows[0][0] else ""
                raise InvalidFileError(path, f"line {lineno}: expected {least}3 columns, got "
                                             f"{len(t)} (x, y, z; further ones are skipped)")
        toks = [t[:3] for t in toks]
    width = _uniform_width(path, rows, toks, exact, minimum=3)
    if declared is not None and declared != len(rows):
        raise InvalidFileError(path, f"the file declares {declared} points but holds "
                                     f"{len(rows)}")
    table = _numbers(path, toks, [n for n, _ in rows], width)
    return table[:, :3], (table[:, 3:6] if exact == 6 else None)


def _load_xyz(path):
    return _load_xyz_like(path)


def _load_xyzn(path):
    return _load_xyz_like(path, exact=6)


def _load_xyzrgb(path):
    points, _ = _load_xyz_like(path, exact=6)  # x y z r g b: the colours are skipped
    return points, None


def _load_pts(path):
    return _load_xyz_like(path, count_line=True)


def _load_obj(path):
    rows = []
    toks = []
    for no, ln in _rows(_text(path)):
        words = ln.split()
        if words[0] != "v":
            continue
        if len(words) < 4:
            raise InvalidFileError(path, f"line {no}: a vertex needs x, y, z, got "
                                         f"{len(words) - 1} values")
        rows.append((no, ln))
        toks.append(words[1:4])
    if not rows:
        raise InvalidFileError(path, "no vertex ('v') lines")
    table = _numbers(path, toks, [n for n, _ in rows], 3)
    return table, None

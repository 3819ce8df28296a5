"""PCD files (PCL, Open3D): ``DATA ascii``, ``DATA binary`` and ``DATA binary_compressed``."""

from __future__ import annotations

import os
import re

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes, read_limit, size_text
from problems.formats.checks import _normal_columns, _one_line
from problems.formats.lzf import MAX_EXPANSION, lzf_decompress
from problems.formats.text import _NUMBER_CHARS, _numbers, _rows, _uniform_width, is_number

__all__ = []

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
              ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
             "POINTS", "DATA")


def _pcd_int(path: str | os.PathLike[str], header: dict[str, list[str]], key: str,
             no: dict[str, int]) -> int:
    words = header[key]
    if len(words) != 1 or not re.fullmatch(r"[0-9]+", words[0]):
        raise InvalidFileError(path, f"malformed PCD header: line {no[key]}: {key} must be a "
                                     f"non-negative integer, got {' '.join(words)!r}")
    return int(words[0])


def _load_pcd(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    data = read_bytes(path)
    header: dict[str, list[str]] = {}
    no: dict[str, int] = {}
    pos = 0
    line_no = 0
    while "DATA" not in header:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise InvalidFileError(path, "truncated PCD header (no DATA line)")
        line = data[pos:nl].decode("latin-1").strip()
        pos = nl + 1
        line_no += 1
        if not line or line.startswith("#"):
            continue
        key, *words = line.split()
        if key not in _PCD_KEYS:
            raise InvalidFileError(path, f"malformed PCD header: line {line_no}: unknown "
                                         f"keyword {key!r}" if line_no > 1 or header else
                                   "not a PCD file (unknown first keyword "
                                   f"{_one_line(key)[:20]!r})")
        header[key], no[key] = words, line_no
    for key in ("FIELDS", "SIZE", "TYPE", "POINTS"):
        if key not in header:
            raise InvalidFileError(path, f"malformed PCD header: no {key} line")
    fields = header["FIELDS"]
    n_f = len(fields)
    count_words = header.get("COUNT", ["1"] * n_f)
    for key, vals in (("SIZE", header["SIZE"]), ("TYPE", header["TYPE"]),
                      ("COUNT", count_words)):
        if len(vals) != n_f:
            raise InvalidFileError(path, f"malformed PCD header: {key} has {len(vals)} entries "
                                         f"for {n_f} FIELDS")
    if not all(re.fullmatch(r"[1-9][0-9]*", c) for c in count_words):
        raise InvalidFileError(path, "malformed PCD header: COUNT entries must be positive "
                                     "integers")
    counts = [int(c) for c in count_words]
    types = []
    for f, s, t in zip(fields, header["SIZE"], header["TYPE"], strict=True):
        code = _PCD_TYPES.get((t, int(s) if re.fullmatch(r"[0-9]{1,2}", s) else -1))
        if code is None:
            raise InvalidFileError(path, f"malformed PCD header: field {f!r} has an unknown "
                                         f"TYPE {t!r} with SIZE {s!r}")
        types.append(code)
    n_points = _pcd_int(path, header, "POINTS", no)
    if "WIDTH" in header and "HEIGHT" in header:
        w = _pcd_int(path, header, "WIDTH", no)
        h = _pcd_int(path, header, "HEIGHT", no)
        if w * h != n_points:
            raise InvalidFileError(path, f"the PCD header's counts disagree: WIDTH {w} x "
                                         f"HEIGHT {h} != POINTS {n_points}")
    for name in ("x", "y", "z"):
        if name not in fields:
            raise InvalidFileError(path, f"the PCD file has no field {name!r}")
    normal_cols = _normal_columns(path, fields, "the PCD file")
    wanted = [fields.index(n) for n in ("x", "y", "z")] + (normal_cols or [])
    for i in wanted:
        if counts[i] != 1:
            raise InvalidFileError(path, f"PCD field {fields[i]!r} has COUNT {counts[i]}, "
                                         "expected 1")
    mode = " ".join(header["DATA"])
    if mode == "binary":
        dtype = np.dtype([(f"f{i}", "<" + t, (c,)) if c > 1 else (f"f{i}", "<" + t)
                          for i, (t, c) in enumerate(zip(types, counts, strict=True))])
        body = len(data) - pos
        need = n_points * dtype.itemsize
        if body < need:
            raise InvalidFileError(path, f"truncated PCD body: {n_points} points declared, the "
                                         f"file holds {body // dtype.itemsize}")
        if body > need:
            raise InvalidFileError(path, f"PCD body longer than its count: {n_points} points "
                                         f"declared, {body - need} bytes more")
        rec = np.frombuffer(data, dtype=dtype, count=n_points, offset=pos)
        table = np.column_stack([rec[f"f{i}"].astype(float) for i in wanted]) \
            if n_points else np.zeros((0, len(wanted)))
    elif mode == "binary_compressed":
        table = _compressed_table(path, data, pos, n_points, types, counts, wanted)
    elif mode == "ascii":
        rows = _rows(data[pos:].decode("latin-1"), line_no + 1)
        if len(rows) < n_points:
            raise InvalidFileError(path, f"truncated PCD body: {n_points} points declared, "
                                         f"{len(rows)} found")
        if len(rows) > n_points:
            raise InvalidFileError(path, f"PCD body longer than its count: {n_points} points "
                                         f"declared, {len(rows)} rows found")
        width = sum(counts)
        toks = [ln.split() for _, ln in rows]
        _uniform_width(path, rows, toks, width)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        table = _numbers(path, [[t[starts[i]] for i in wanted] for t in toks],
                         [n for n, _ in rows], len(wanted)) if rows else np.zeros((0, 3))
        # the skipped columns must be numbers too: a row of junk is not a point
        for (lineno, _), t in zip(rows, toks, strict=True):
            if not all(_NUMBER_CHARS.issuperset(v) for v in t):
                for v in t:
                    if not is_number(v):
                        raise InvalidFileError(path, f"line {lineno}: {v!r} is not a number")
    else:
        raise InvalidFileError(path, f"malformed PCD header: line {no['DATA']}: unknown DATA "
                                     f"{mode!r} (expected ascii, binary or "
                                     "binary_compressed)")
    return table[:, :3], (table[:, 3:6] if normal_cols else None)


def _compressed_table(path: str | os.PathLike[str], data: bytes, pos: int, n_points: int,
                      types: list[str], counts: list[int], wanted: list[int]) -> np.ndarray:
    """The wanted columns of a ``DATA binary_compressed`` body starting at ``pos``.

    The body (PCL's layout): uint32 compressed size, uint32 decompressed size, then the
    LZF stream of the points field by field (all x, then all y, ...; each field
    ``COUNT * SIZE`` bytes a point).
    """
    body = len(data) - pos
    if body < 8:
        raise InvalidFileError(path, f"truncated PCD body: binary_compressed needs 8 bytes "
                                     f"of sizes, the file holds {body}")
    packed, unpacked = (int(v) for v in np.frombuffer(data, "<u4", count=2, offset=pos))
    widths = [np.dtype(t).itemsize * c for t, c in zip(types, counts, strict=True)]
    need = n_points * sum(widths)
    if unpacked != need:
        raise InvalidFileError(path, f"the PCD body decompresses to {unpacked} bytes, but "
                                     f"{n_points} points of {sum(widths)} bytes are {need}")
    if body - 8 < packed:
        raise InvalidFileError(path, f"truncated PCD body: the compressed data is {packed} "
                                     f"bytes, the file holds {body - 8}")
    if body - 8 > packed:
        raise InvalidFileError(path, f"PCD body longer than its compressed size: {packed} "
                                     f"bytes declared, {body - 8 - packed} bytes more")
    if unpacked > MAX_EXPANSION * packed:
        raise InvalidFileError(path, f"malformed PCD body: {packed} compressed bytes cannot "
                                     f"decompress to {unpacked}")
    if unpacked > read_limit():
        raise InvalidFileError(path, f"decompresses to {size_text(unpacked)}, larger than the "
                               f"read limit of {size_text(read_limit())} (set "
                               "COVERAGE_OPT_MAX_READ_MB to raise it)")
    try:
        raw = lzf_decompress(memoryview(data)[pos + 8:pos + 8 + packed], unpacked)
    except ValueError as exc:
        raise InvalidFileError(path, f"malformed PCD body (LZF): {exc}") from None
    starts = np.concatenate([[0], np.cumsum(widths)[:-1]]) * n_points
    if not n_points:
        return np.zeros((0, len(wanted)))
    return np.column_stack([np.frombuffer(raw, "<" + types[i], count=n_points,
                                          offset=int(starts[i])).astype(float)
                            for i in wanted])

"""Point-cloud file formats: one reader per extension, strict about what a file says.

Formats (chosen by the file's extension, case-insensitive):

- ``.npz``: an array ``points`` (N, 3) and optionally ``normals`` (N, 3). A scene file
  (``points`` of shape (F, N, 3)) is refused: load it with ``--scene`` /
  :func:`problems.scene.load_scene` instead.
- ``.npy``: one array (N, 3) of x, y, z, or (N, 6) of x, y, z, nx, ny, nz.
- ``.ply`` (read with plyfile): ASCII, ``binary_little_endian`` or
  ``binary_big_endian``. The ``vertex`` element must have scalar properties ``x``,
  ``y``, ``z``; ``nx``, ``ny``, ``nz`` (or ``normal_x``, ``normal_y``, ``normal_z``)
  are read when present. Other vertex properties and other elements (faces, edges) are
  skipped, whatever their order in the file. A body shorter or longer than the
  header's counts is refused.
- ``.pcd`` (PCL, Open3D): ``DATA ascii`` or ``DATA binary``, fields ``x y z`` and
  optionally ``normal_x normal_y normal_z`` (or ``nx ny nz``), any other fields
  (``rgb``, ``intensity``, ``curvature``, ...) skipped; ``POINTS`` must equal ``WIDTH *
  HEIGHT`` and the body must hold exactly that many points. ``DATA binary_compressed``
  is refused (convert it with ``pcl_convert_pcd_ascii_binary`` or Open3D first). The
  ``VIEWPOINT`` is not applied: the points are taken as they are stored.
- ``.csv`` and ``.txt``: comma-, semicolon- or whitespace-separated, ``#`` comment
  lines and blank lines ignored. With a header naming ``x``, ``y``, ``z`` (and
  optionally ``nx``, ``ny``, ``nz``) those columns are used and the others ignored;
  otherwise there must be 3 columns (x, y, z) or 6 (x, y, z, nx, ny, nz).
- ``.xyz``: rows of at least 3 numbers, x y z first (further columns, e.g. colours,
  skipped); no header. ``.xyzn``: rows of exactly 6 numbers, x y z nx ny nz.
- ``.pts``: an optional first line holding the point count (checked against the
  body), then rows of at least 3 numbers, x y z first (intensity, colours skipped).
- ``.obj``: the ``v x y z`` vertex lines (a fourth ``w`` or colour values skipped);
  every other line (faces, texture coordinates, ``vn`` normals, which OBJ ties to
  faces rather than vertices) is ignored, so normals are estimated.

Numbers must be plain decimal numbers (``1.5``, ``-2e3``, ``nan`` and ``inf`` are
recognised and then refused as non-finite): ``1_000``, ``0x10`` or ``1,5`` are not
numbers. A cloud needs at least :data:`MIN_POINTS` = 3 points and coordinates of
magnitude at most :data:`MAX_COORDINATE`. Given normals are scaled to unit length but
keep their direction; a zero-length given normal is an error. Every problem with a
file raises :class:`coverage_opt.errors.InvalidFileError` with a one-line message
naming the file.

Units: the coordinates are in the file's units; :func:`load_cloud` converts them to
millimetres (``units="m"`` multiplies by 1000) and :func:`resolve_units` checks that
the cloud's extent is consistent with the camera model.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from problems.normals import MIN_POINTS

__all__ = ["load_cloud", "read_cloud", "resolve_units", "CLOUD_EXTENSIONS", "MIN_POINTS",
           "MAX_COORDINATE", "UNITS"]

CLOUD_EXTENSIONS = (".npz", ".npy", ".ply", ".pcd", ".csv", ".txt", ".xyz", ".xyzn", ".pts",
                    ".obj")
#: Largest coordinate magnitude accepted in a file (in its own units): far beyond any
#: scene, and small enough that distances and squares stay finite.
MAX_COORDINATE = 1e9
#: Unit names and their factor to millimetres.
UNITS = {"mm": 1.0, "m": 1000.0}
_NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)",
                     re.IGNORECASE)
# Characters of plain numbers: a table made only of these parses strictly in numpy
# (which rejects malformed numbers such as "1e" or "--1" but accepts "1_000").
_NUMBER_CHARS = frozenset("0123456789+-.eE")
_NAME_START = re.compile(r"[\"']?[A-Za-z_]")
# What numpy and zipfile raise on a damaged .npy / .npz is an open set (zlib, tokenize,
# struct, ... errors): every failure to read such a file is the file's problem.
_NUMPY_READ_ERRORS = (Exception,)


def _one_line(text) -> str:
    return " ".join(str(text).split())


# --------------------------------------------------------------------------- checks

def _check_cloud(path, points, normals):
    """Shape, finiteness, size and unit normals of a loaded cloud."""
    points = np.asarray(points, dtype=float)
    n = points.shape[0]
    if n < MIN_POINTS:
        raise InvalidFileError(path, f"the cloud has {n} point{'s' if n != 1 else ''}; "
                                     f"at least {MIN_POINTS} are needed")
    bad = ~np.all(np.isfinite(points), axis=1)
    if bad.any():
        raise InvalidFileError(path, f"point {int(np.argmax(bad))} has a NaN or infinite "
                                     f"coordinate ({int(bad.sum())} such points)")
    big = np.any(np.abs(points) > MAX_COORDINATE, axis=1)
    if big.any():
        i = int(np.argmax(big))
        raise InvalidFileError(path, f"point {i} has a coordinate of magnitude "
                                     f"{float(np.max(np.abs(points[i]))):.3g}, above the "
                                     f"limit {MAX_COORDINATE:.0e} ({int(big.sum())} such points)")
    if normals is None:
        return np.ascontiguousarray(points), None
    normals = np.asarray(normals, dtype=float)
    bad = ~np.all(np.isfinite(normals), axis=1)
    if bad.any():
        raise InvalidFileError(path, f"the normal of point {int(np.argmax(bad))} has a NaN or "
                                     f"infinite component ({int(bad.sum())} such normals)")
    length = np.linalg.norm(normals, axis=1)
    zero = length < 1e-12
    if zero.any():
        raise InvalidFileError(path, f"the normal of point {int(np.argmax(zero))} has zero "
                                     f"length ({int(zero.sum())} such normals)")
    return np.ascontiguousarray(points), normals / length[:, None]


def _check_array_shape(path, arr, what, allowed):
    if arr.dtype.kind not in "iuf":
        raise InvalidFileError(path, f"{what} must hold real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in allowed:
        cols = " or ".join(f"(N, {c})" for c in allowed)
        raise InvalidFileError(path, f"{what} must have shape {cols}, got {arr.shape}")


def _normal_columns(path, names, where):
    """Indices of the normal columns among ``names`` (None when there are none)."""
    for nn in _NORMAL_NAMES:
        have = [n in names for n in nn]
        if all(have):
            return [names.index(n) for n in nn]
        if any(have):
            missing = ", ".join(n for n, h in zip(nn, have, strict=True) if not h)
            raise InvalidFileError(path, f"{where} has only some normal components "
                                         f"(missing {missing})")
    return None


# --------------------------------------------------------------------- text tables

def _text(path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8-sig")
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
    return lambda line: [c.strip() for c in line.split(delim)]


def is_number(token: str) -> bool:
    """Whether ``token`` is a plain decimal number (or nan / inf)."""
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


# ---------------------------------------------------------------------- npz / npy

def _load_npz(path):
    # numpy is given an open file, so that a damaged archive never leaks a handle
    with open(path, "rb") as fh:
        try:
            obj = np.load(fh, allow_pickle=False)
        except MemoryError:
            raise
        except _NUMPY_READ_ERRORS as exc:
            raise InvalidFileError(path, f"not a readable .npz file "
                                         f"({_one_line(exc)})") from None
        if not isinstance(obj, np.lib.npyio.NpzFile):
            raise InvalidFileError(path, "holds a single .npy array, not an .npz archive "
                                         "(rename it to .npy)")
        try:
            with obj as z:
                if "points" not in z.files:
                    found = ", ".join(z.files) or "none"
                    raise InvalidFileError(path, f"no array 'points' in the archive "
                                                 f"(arrays found: {found})")
                points = np.array(z["points"])
                normals = np.array(z["normals"]) if "normals" in z.files else None
        except (InvalidFileError, MemoryError):
            raise
        except _NUMPY_READ_ERRORS as exc:
            raise InvalidFileError(path, f"not a readable .npz file "
                                         f"({_one_line(exc)})") from None
    if points.ndim == 3:
        raise InvalidFileError(path, f"points has shape {points.shape}: this is a scene file "
                                     "(frames x points x 3); load it with --scene instead of "
                                     "--points")
    _check_array_shape(path, points, "points", (3,))
    if normals is not None:
        _check_array_shape(path, normals, "normals", (3,))
        if normals.shape != points.shape:
            raise InvalidFileError(path, f"normals has shape {normals.shape} but points has "
                                         f"{points.shape}")
    return points, normals


def _load_npy(path):
    with open(path, "rb") as fh:
        try:
            arr = np.load(fh, allow_pickle=False)
        except MemoryError:
            raise
        except _NUMPY_READ_ERRORS as exc:
            raise InvalidFileError(path, f"not a readable .npy file "
                                         f"({_one_line(exc)})") from None
        if not isinstance(arr, np.ndarray):
            arr.close()
            raise InvalidFileError(path, "not an .npy array (an .npz archive? rename it to "
                                         ".npz)")
    _check_array_shape(path, arr, "the array", (3, 6))
    return arr[:, :3], (arr[:, 3:6] if arr.shape[1] == 6 else None)


# ---------------------------------------------------------------------------- PLY

def _ply_header_end(path, data: bytes) -> int:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or data[3:4] not in (b"\n", b"\r"):
        raise InvalidFileError(path, "not a PLY file (the first line must be 'ply')")
    if end < 0:
        raise InvalidFileError(path, "truncated PLY header (no 'end_header' line)")
    nl = data.find(b"\n", end)
    return len(data) if nl < 0 else nl + 1


def _check_ply_header(path, head: str):
    """Checks plyfile leaves to chance: numeric counts, a known format line."""
    for no, line in enumerate(head.splitlines(), 1):
        words = line.split()
        if not words:
            continue
        if words[0] == "element":
            if len(words) != 3 or not re.fullmatch(r"[0-9]+", words[2]):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: expected "
                                             f"'element NAME COUNT', got {_one_line(line)!r}")
        elif words[0] == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian",
                                                   "binary_big_endian"):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: unknown "
                                             f"format {_one_line(line)!r}")
            if words[2] not in ("1.0", "1"):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: unsupported "
                                             f"PLY version {words[2]!r}")


def _check_ascii_ply_body(path, body: str, first_line: int, n_lines: int):
    lines = [(first_line + i, ln) for i, ln in enumerate(body.splitlines()) if ln.strip()]
    if len(lines) > n_lines:
        raise InvalidFileError(path, f"PLY body longer than its counts: the header declares "
                               f"{n_lines} element lines, the body has {len(lines)}")
    for no, ln in lines:
        words = ln.split()
        if not all(_NUMBER_CHARS.issuperset(w) for w in words):
            for w in words:
                if not is_number(w):
                    raise InvalidFileError(path, f"malformed PLY body: line {no}: {w!r} is "
                                                 "not a number")


def _load_ply(path):
    import plyfile

    data = Path(path).read_bytes()
    offset = _ply_header_end(path, data)
    head = data[:offset].decode("latin-1")
    _check_ply_header(path, head)
    ascii_body = "format ascii" in head
    import io

    def check_ascii_body():
        if ascii_body:
            counts = sum(int(w.split()[2]) for w in head.splitlines()
                         if w.startswith("element") and len(w.split()) == 3)
            _check_ascii_ply_body(path, data[offset:].decode("latin-1"),
                                  head.count("\n") + 1, counts)

    stream = io.BytesIO(data)
    try:
        with warnings.catch_warnings():  # numpy's "input contained no data" on empty lists
            warnings.simplefilter("ignore", UserWarning)
            ply = plyfile.PlyData.read(stream)
    except MemoryError:
        raise
    except plyfile.PlyElementParseError as exc:
        check_ascii_body()  # a more precise message where it finds one
        what = "truncated" if "early end-of-file" in str(exc) else "malformed"
        raise InvalidFileError(path, f"{what} PLY body ({_one_line(exc)})") from None
    except Exception as exc:  # noqa: BLE001 - plyfile raises many kinds on bad files
        raise InvalidFileError(path, f"malformed PLY file ({_one_line(exc)})") from None
    check_ascii_body()
    if not ascii_body and stream.tell() != len(data):
        raise InvalidFileError(path, f"PLY body longer than its counts: "
                                     f"{len(data) - stream.tell()} bytes after the declared "
                                     "elements")
    names = [e.name for e in ply.elements]
    if "vertex" not in names:
        raise InvalidFileError(path, "the PLY file has no 'vertex' element")
    if names.count("vertex") > 1:
        raise InvalidFileError(path, "the PLY file has more than one 'vertex' element")
    vertex = ply["vertex"]
    props = {p.name: p for p in vertex.properties}
    for name in ("x", "y", "z"):
        if name not in props:
            raise InvalidFileError(path, f"the PLY vertex element has no property {name!r}")
    normal_cols = _normal_columns(path, list(props), "the PLY vertex element")
    wanted = ["x", "y", "z"] + ([list(props)[i] for i in normal_cols] if normal_cols else [])
    for name in wanted:
        if isinstance(props[name], plyfile.PlyListProperty):
            raise InvalidFileError(path, f"PLY vertex property {name!r} is a list, expected a "
                                         "scalar")
    table = np.column_stack([np.asarray(vertex[n], dtype=float) for n in wanted]) \
        if vertex.count else np.zeros((0, len(wanted)))
    return table[:, :3], (table[:, 3:6] if normal_cols else None)


# ---------------------------------------------------------------------------- PCD

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
              ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
             "POINTS", "DATA")


def _pcd_int(path, header, key, no):
    words = header[key]
    if len(words) != 1 or not re.fullmatch(r"[0-9]+", words[0]):
        raise InvalidFileError(path, f"malformed PCD header: line {no[key]}: {key} must be a "
                                     f"non-negative integer, got {' '.join(words)!r}")
    return int(words[0])


def _load_pcd(path):
    data = Path(path).read_bytes()
    header: dict = {}
    no: dict = {}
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
    counts = header.get("COUNT", ["1"] * n_f)
    for key, vals in (("SIZE", header["SIZE"]), ("TYPE", header["TYPE"]), ("COUNT", counts)):
        if len(vals) != n_f:
            raise InvalidFileError(path, f"malformed PCD header: {key} has {len(vals)} entries "
                                         f"for {n_f} FIELDS")
    if not all(re.fullmatch(r"[1-9][0-9]*", c) for c in counts):
        raise InvalidFileError(path, "malformed PCD header: COUNT entries must be positive "
                                     "integers")
    counts = [int(c) for c in counts]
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
    if mode == "binary_compressed":
        raise InvalidFileError(path, "PCD 'DATA binary_compressed' is not supported; save it "
                                     "as 'binary' or 'ascii' (e.g. pcl_convert_pcd_ascii_binary "
                                     "or Open3D's write_point_cloud)")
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
                                     f"{mode!r} (expected ascii or binary)")
    return table[:, :3], (table[:, 3:6] if normal_cols else None)


_LOADERS = {".npz": _load_npz, ".npy": _load_npy, ".ply": _load_ply, ".pcd": _load_pcd,
            ".csv": _load_csv, ".txt": _load_csv, ".xyz": _load_xyz, ".xyzn": _load_xyzn,
            ".pts": _load_pts, ".obj": _load_obj}


# ------------------------------------------------------------------------- public

def _unit_factor(units) -> float:
    if units not in UNITS:
        raise InvalidParameterError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]


def read_cloud(path) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a point-cloud file in its own units (see :func:`load_cloud`)."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in _LOADERS:
        raise InvalidFileError(path, f"unknown point-cloud extension {p.suffix or '(none)'!r}; "
                                     f"expected one of {', '.join(CLOUD_EXTENSIONS)}")
    if not p.exists():
        raise InvalidFileError(path, "no such file")
    if not p.is_file():
        raise InvalidFileError(path, "not a regular file")
    if p.stat().st_size == 0:
        raise InvalidFileError(path, "empty file")
    try:
        points, normals = _LOADERS[ext](p)
    except PermissionError:
        raise InvalidFileError(path, "permission denied") from None
    except MemoryError:
        raise InvalidFileError(path, "too large to load into memory") from None
    return _check_cloud(path, points, normals)


def load_cloud(path, *, units: str = "mm") -> tuple[np.ndarray, np.ndarray | None]:
    """Read a point-cloud file (any of :data:`CLOUD_EXTENSIONS`), in millimetres.

    Parameters
    ----------
    path : str or path-like
        The file; its extension (case-insensitive) picks the format (module docstring).
    units : {"mm", "m"}
        The file's unit; coordinates are converted to millimetres.

    Returns
    -------
    points : ndarray (N, 3)
        Coordinates (mm), float64, N >= :data:`MIN_POINTS`.
    normals : ndarray (N, 3) or None
        The file's normals scaled to unit length, or None when it has none.

    Raises
    ------
    InvalidFileError
        Missing or empty file, unknown extension, malformed or truncated content, counts
        that disagree with the body, numbers that do not parse, wrong shapes or column
        counts, NaN or infinite values, zero-length normals, fewer than 3 points.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> f = os.path.join(d, "cloud.xyz")
    >>> _ = open(f, "w").write("0 0 0\\n0.1 0 0\\n0 0.1 0\\n")
    >>> points, normals = load_cloud(f, units="m")
    >>> points[1].tolist(), normals is None
    ([100.0, 0.0, 0.0], True)
    """
    factor = _unit_factor(units)
    points, normals = read_cloud(path)
    return (points * factor if factor != 1.0 else points), normals


def resolve_units(path, points, units: str | None = None, camera=None) -> tuple[str, float]:
    """The unit of a cloud and its factor to mm, checked against the camera model.

    A cloud in mm should be at least as large as the camera's near plane and at most
    ten times its far plane (bounding-box diagonal in [near, 10 far]; 10 mm to 6 m
    for the default camera).

    Parameters
    ----------
    path : path-like
        Named in the error.
    points : ndarray (N, 3)
        The coordinates as stored in the file.
    units : {None, "mm", "m", "auto"}
        None (the default: the file is taken to be in mm, and a cloud whose extent
        does not fit mm is refused with a message naming the likely unit); ``"mm"`` or
        ``"m"`` given on purpose (no check: the user insists); ``"auto"`` (mm or m,
        whichever fits; refused when neither does).
    camera : CameraModel, optional
        Default ``CameraModel()``.

    Returns
    -------
    (unit, factor)

    Examples
    --------
    >>> pts = np.array([[0, 0, 0], [0.3, 0.3, 0.1], [0.1, 0, 0]])
    >>> resolve_units("c.ply", pts, "auto")
    ('m', 1000.0)
    >>> resolve_units("c.ply", pts)
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: c.ply: the cloud's extent is 0.436 mm, smaller than the camera's near plane (10 mm): the file is probably in metres; give --units m (or --units mm to insist on millimetres)
    """
    from coverage_opt.geometry import CameraModel

    cam = CameraModel() if camera is None else camera
    if units in UNITS and units is not None:
        return units, UNITS[units]
    if units not in (None, "auto"):
        raise InvalidParameterError(f"units must be mm, m or auto, got {units!r}")
    pts = np.asarray(points, dtype=float)
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    lo, hi = cam.near, 10.0 * cam.far

    def fits(factor):
        return lo <= diag * factor <= hi

    if units == "auto":
        for name, factor in UNITS.items():
            if fits(factor):
                return name, factor
        raise InvalidFileError(path, f"--units auto: the cloud's extent ({diag:.3g} in the "
                                     f"file's units) fits neither mm nor m for the camera "
                                     f"model (a scene spans {lo:g} mm to {hi:g} mm)")
    if fits(1.0):
        return "mm", 1.0
    if diag * 1.0 < lo:
        likely = "metres; give --units m" if fits(1000.0) else \
            "another unit (convert it to mm or m)"
        raise InvalidFileError(path, f"the cloud's extent is {diag:.3g} mm, smaller than the "
                                     f"camera's near plane ({cam.near:g} mm): the file is "
                                     f"probably in {likely} (or --units mm to insist on "
                                     "millimetres)")
    likely = "micrometres" if lo <= diag / 1000.0 <= hi else "another unit"
    raise InvalidFileError(path, f"the cloud's extent is {diag:.3g} mm, more than ten times "
                                 f"the camera's far plane ({cam.far:g} mm): the file is "
                                 f"probably in {likely}; convert it to mm or m (or give "
                                 "--units mm to insist)")

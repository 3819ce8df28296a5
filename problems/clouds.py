"""Loaders for a user's own point clouds, and PCA normals where a cloud has none.

Formats (chosen by the file's extension, case-insensitive):

- ``.npz``: an array ``points`` (N, 3) and optionally ``normals`` (N, 3). A scene file
  (``points`` of shape (F, N, 3)) is refused: load it with ``--scene`` /
  :func:`problems.scene.load_scene` instead.
- ``.npy``: one array (N, 3) of x, y, z, or (N, 6) of x, y, z, nx, ny, nz.
- ``.ply``: ASCII, ``binary_little_endian`` or ``binary_big_endian`` (version 1.0).
  The ``vertex`` element must have scalar properties ``x``, ``y``, ``z``; ``nx``,
  ``ny``, ``nz`` (or ``normal_x``, ``normal_y``, ``normal_z``) are read when present.
  Other vertex properties (colours, confidence, ...) and other elements (faces, edges)
  are skipped, whatever their order in the file.
- ``.csv``: comma-, semicolon- or whitespace-separated, ``#`` comment lines and blank
  lines ignored. With a header naming ``x``, ``y``, ``z`` (and optionally ``nx``,
  ``ny``, ``nz``) those columns are used and the others ignored; otherwise (no header,
  or a header of other names) there must be 3 columns (x, y, z) or 6 (x, y, z, nx, ny,
  nz).

A cloud needs at least :data:`MIN_POINTS` = 3 points: the fewest that span a plane, so
that the PCA normal of a point's neighbourhood is defined. Coordinates are in mm.
Given normals are scaled to unit length but keep their direction (they are trusted,
not re-oriented); a zero-length given normal is an error. Every problem with a file
raises :class:`coverage_opt.errors.InvalidFileError` with a one-line message naming
the file.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import Wall

__all__ = ["load_cloud", "estimate_normals", "cloud_scene", "MIN_POINTS", "CLOUD_EXTENSIONS"]

MIN_POINTS = 3
CLOUD_EXTENSIONS = (".npz", ".npy", ".ply", ".csv")

# PLY scalar types (both the classic and the sized spellings) to numpy type codes.
_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))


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


# ---------------------------------------------------------------------- npz / npy

def _load_npz(path):
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise InvalidFileError(path, "not an .npz archive")
            if "points" not in z.files:
                found = ", ".join(z.files) or "none"
                raise InvalidFileError(path, f"no array 'points' in the archive "
                                             f"(arrays found: {found})")
            points = np.array(z["points"])
            normals = np.array(z["normals"]) if "normals" in z.files else None
    except InvalidFileError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise InvalidFileError(path, f"not a readable .npz file ({_one_line(exc)})") from None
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
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InvalidFileError(path, f"not a readable .npy file ({_one_line(exc)})") from None
    if not isinstance(arr, np.ndarray):
        arr.close()
        raise InvalidFileError(path, "not an .npy array (an .npz archive?)")
    _check_array_shape(path, arr, "the array", (3, 6))
    return arr[:, :3], (arr[:, 3:6] if arr.shape[1] == 6 else None)


# ---------------------------------------------------------------------------- PLY

def _ply_header(path, data: bytes):
    """Parse a PLY header: (format, elements, body offset, header line count).

    ``elements`` is a list of ``(name, count, props)`` with ``props`` a list of
    ``(name, type_code)`` for scalars or ``(name, (count_code, item_code))`` for lists.
    """
    pos = 0
    lines = 0
    fmt = None
    elements = []
    while True:
        nl = data.find(b"\n", pos)
        raw = data[pos:] if nl < 0 else data[pos:nl]
        pos = len(data) if nl < 0 else nl + 1
        lines += 1
        line = raw.decode("latin-1").strip()
        if lines == 1:
            if line != "ply":
                raise InvalidFileError(path, "not a PLY file (the first line must be 'ply')")
        elif line == "end_header":
            break
        elif not line or line.startswith(("comment", "obj_info")):
            pass
        else:
            words = line.split()
            key = words[0]
            if key == "format":
                if len(words) != 3 or words[1] not in _PLY_FORMATS:
                    raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                 f"unknown format {line!r}")
                if words[2] not in ("1.0", "1"):
                    raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                 f"unsupported PLY version {words[2]!r}")
                fmt = words[1]
            elif key == "element":
                if len(words) != 3 or not words[2].isdigit():
                    raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                 f"expected 'element NAME COUNT', got {line!r}")
                elements.append((words[1], int(words[2]), []))
            elif key == "property":
                if not elements:
                    raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                 "property before any element")
                if len(words) == 5 and words[1] == "list":
                    ct, it = _PLY_TYPES.get(words[2]), _PLY_TYPES.get(words[3])
                    if ct is None or it is None or ct[0] == "f":
                        raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                     f"bad list property {line!r}")
                    elements[-1][2].append((words[4], (ct, it)))
                elif len(words) == 3 and words[1] in _PLY_TYPES:
                    elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
                else:
                    raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                                 f"bad property {line!r}")
            else:
                raise InvalidFileError(path, f"malformed PLY header: line {lines}: "
                                             f"unknown keyword {key!r}")
        if nl < 0:
            raise InvalidFileError(path, "truncated PLY header (no 'end_header' line)")
    if fmt is None:
        raise InvalidFileError(path, "malformed PLY header: no 'format' line")
    return fmt, elements, pos, lines


def _vertex_columns(path, props):
    """Indices of x, y, z and of the normals (or None) among the vertex properties."""
    index = {name: i for i, (name, t) in enumerate(props)}
    for name in ("x", "y", "z"):
        if name not in index:
            raise InvalidFileError(path, f"the PLY vertex element has no property {name!r}")
    cols = [index[n] for n in ("x", "y", "z")]
    normal_cols = None
    for names in _NORMAL_NAMES:
        have = [n in index for n in names]
        if all(have):
            normal_cols = [index[n] for n in names]
            break
        if any(have):
            missing = ", ".join(n for n, h in zip(names, have, strict=True) if not h)
            raise InvalidFileError(path, f"the PLY vertex element has only some normal "
                                         f"components (missing {missing})")
    for i in cols + (normal_cols or []):
        if isinstance(props[i][1], tuple):
            raise InvalidFileError(path, f"PLY vertex property {props[i][0]!r} is a list, "
                                         "expected a scalar")
    return cols, normal_cols


def _ply_ascii(path, data, offset, header_lines, elements):
    # (file line number, text) of the non-blank body lines
    lines = [(header_lines + i + 1, ln) for i, ln in
             enumerate(data[offset:].decode("latin-1").splitlines()) if ln.strip()]
    row = 0  # index into lines
    for name, count, props in elements:
        if name != "vertex":
            row += count  # one element instance per line in ASCII PLY
            continue
        chunk = lines[row:row + count]
        if len(chunk) < count:
            raise InvalidFileError(path, f"truncated PLY body: {count} vertices declared, "
                                         f"{max(len(chunk), 0)} found")
        has_list = any(isinstance(t, tuple) for _, t in props)
        numbers = [no for no, _ in chunk]
        toks = [ln.split() for _, ln in chunk]
        if not has_list:
            width = len(props)
            for no, t in zip(numbers, toks, strict=True):
                if len(t) != width:
                    raise InvalidFileError(path, f"malformed PLY body: line {no}: expected "
                                                 f"{width} vertex values, got {len(t)}")
            try:
                return np.array(toks, dtype=float).reshape(count, width)
            except ValueError:
                _raise_bad_number(path, toks, numbers, "malformed PLY body: ")
        return _ascii_rows_with_lists(path, toks, props, numbers)
    raise AssertionError("unreachable: the vertex element was checked")


def _ascii_rows_with_lists(path, toks, props, numbers):
    """Scalar values of ASCII rows whose element has list properties (lists dropped)."""
    table = np.zeros((len(toks), len(props)))
    for i, t in enumerate(toks):
        j = 0
        try:
            for p, (_, typ) in enumerate(props):
                if isinstance(typ, tuple):
                    j += 1 + int(t[j])
                else:
                    table[i, p] = float(t[j])
                    j += 1
            if j != len(t):
                raise IndexError
        except (IndexError, ValueError):
            raise InvalidFileError(path, f"malformed PLY body: line {numbers[i]}: does not "
                                         "match the vertex properties") from None
    return table


def _raise_bad_number(path, toks, numbers, prefix):
    for no, t in zip(numbers, toks, strict=True):
        for v in t:
            try:
                float(v)
            except ValueError:
                raise InvalidFileError(path, f"{prefix}line {no}: {v!r} is not a "
                                             "number") from None
    raise InvalidFileError(path, f"{prefix}non-numeric values")


def _ply_binary(path, data, offset, elements, endian):
    pos = offset
    for name, count, props in elements:
        has_list = any(isinstance(t, tuple) for _, t in props)
        if not has_list:
            dtype = np.dtype([(f"p{i}", endian + t) for i, (_, t) in enumerate(props)])
            need = count * dtype.itemsize
            if pos + need > len(data):
                have = (len(data) - pos) // max(dtype.itemsize, 1)
                raise InvalidFileError(path, f"truncated PLY body: element {name!r} declares "
                                             f"{count} entries, the file holds {have}")
            if name == "vertex":
                rec = np.frombuffer(data, dtype=dtype, count=count, offset=pos)
                return np.column_stack([rec[f"p{i}"].astype(float) for i in range(len(props))])
            pos += need
            continue
        # Lists make rows variable-sized: walk them one by one.
        table = np.zeros((count, len(props))) if name == "vertex" else None
        try:
            for r in range(count):
                for p, (_, typ) in enumerate(props):
                    if isinstance(typ, tuple):
                        ct = np.dtype(endian + typ[0])
                        n = int(np.frombuffer(data, dtype=ct, count=1, offset=pos)[0])
                        if n < 0:
                            raise InvalidFileError(path, f"malformed PLY body: element "
                                                         f"{name!r} row {r}: negative list "
                                                         "length")
                        pos += ct.itemsize + n * np.dtype(typ[1]).itemsize
                    else:
                        dt = np.dtype(endian + typ)
                        if table is not None:
                            table[r, p] = np.frombuffer(data, dtype=dt, count=1, offset=pos)[0]
                        pos += dt.itemsize
                if pos > len(data):
                    raise ValueError
        except InvalidFileError:
            raise
        except ValueError:
            raise InvalidFileError(path, f"truncated PLY body: element {name!r} ends before "
                                         f"its {count} declared entries") from None
        if table is not None:
            return table
    raise AssertionError("unreachable: the vertex element was checked")


def _load_ply(path):
    data = Path(path).read_bytes()
    fmt, elements, offset, header_lines = _ply_header(path, data)
    vertex = [e for e in elements if e[0] == "vertex"]
    if not vertex:
        raise InvalidFileError(path, "the PLY file has no 'vertex' element")
    if len(vertex) > 1:
        raise InvalidFileError(path, "the PLY file has more than one 'vertex' element")
    cols, normal_cols = _vertex_columns(path, vertex[0][2])
    if fmt == "ascii":
        table = _ply_ascii(path, data, offset, header_lines, elements)
    else:
        table = _ply_binary(path, data, offset, elements, _PLY_FORMATS[fmt])
    return table[:, cols], (table[:, normal_cols] if normal_cols else None)


# ---------------------------------------------------------------------------- CSV

def _load_csv(path):
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InvalidFileError(path, "not a text CSV file (not UTF-8)") from None
    rows = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    rows = [(i, ln) for i, ln in rows if ln and not ln.startswith("#")]
    if not rows:
        raise InvalidFileError(path, "no data rows")
    first = rows[0][1]
    delim = "," if "," in first else (";" if ";" in first else None)

    def split(line):
        return [c.strip() for c in line.split(delim)] if delim else line.split()

    head = split(first)
    try:
        [float(c) for c in head]
        names = None
    except ValueError:
        names = [c.strip("\"'").lower() for c in head]
        rows = rows[1:]
        if not rows:
            raise InvalidFileError(path, "a header but no data rows") from None
    width = len(head)
    if names is not None and all(n in names for n in ("x", "y", "z")):
        cols = [names.index(n) for n in ("x", "y", "z")]
        normal_cols = None
        for nn in _NORMAL_NAMES:
            have = [n in names for n in nn]
            if all(have):
                normal_cols = [names.index(n) for n in nn]
                break
            if any(have):
                missing = ", ".join(n for n, h in zip(nn, have, strict=True) if not h)
                raise InvalidFileError(path, f"the header names only some normal components "
                                             f"(missing {missing})")
    elif width in (3, 6):
        cols, normal_cols = [0, 1, 2], ([3, 4, 5] if width == 6 else None)
    else:
        what = "header" if names is not None else "first row"
        raise InvalidFileError(path, f"the {what} has {width} columns; expected 3 (x, y, z), "
                                     "6 (x, y, z, nx, ny, nz), or a header naming x, y, z")
    toks = [split(ln) for _, ln in rows]
    for (lineno, _), t in zip(rows, toks, strict=True):
        if len(t) != width:
            raise InvalidFileError(path, f"line {lineno}: expected {width} columns, "
                                         f"got {len(t)}")
    try:
        table = np.array(toks, dtype=float).reshape(len(toks), width)
    except ValueError:
        for (lineno, _), t in zip(rows, toks, strict=True):
            for v in t:
                try:
                    float(v)
                except ValueError:
                    raise InvalidFileError(path, f"line {lineno}: {v!r} is not a "
                                                 "number") from None
        raise InvalidFileError(path, "non-numeric values") from None
    return table[:, cols], (table[:, normal_cols] if normal_cols else None)


_LOADERS = {".npz": _load_npz, ".npy": _load_npy, ".ply": _load_ply, ".csv": _load_csv}


# ------------------------------------------------------------------------- public

def load_cloud(path) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a point cloud file (``.npz``, ``.npy``, ``.ply`` or ``.csv``).

    Parameters
    ----------
    path : str or path-like
        The file; its extension (case-insensitive) picks the format (module docstring).

    Returns
    -------
    points : ndarray (N, 3)
        Coordinates (mm), float64, N >= :data:`MIN_POINTS`.
    normals : ndarray (N, 3) or None
        The file's normals scaled to unit length, or None when it has none.

    Raises
    ------
    InvalidFileError
        Missing or empty file, unknown extension, malformed or truncated content, wrong
        shapes or column counts, NaN or infinite values, zero-length normals, fewer
        than 3 points.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> f = os.path.join(d, "cloud.csv")
    >>> _ = open(f, "w").write("x,y,z\\n0,0,0\\n1,0,0\\n0,1,0\\n")
    >>> points, normals = load_cloud(f)
    >>> points.shape, normals is None
    ((3, 3), True)
    """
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


def estimate_normals(points, k: int = 16) -> np.ndarray:
    """Unit normals by PCA over each point's k nearest neighbours, oriented toward +Z.

    For every point, the covariance of its ``k`` nearest neighbours (itself included;
    ``min(k, N)`` when the cloud is smaller) is decomposed and the eigenvector of the
    smallest eigenvalue is the normal. It is flipped so that ``n_z >= 0``: the cameras
    sit above the scene (SPEC section 1). Where the normal is horizontal
    (``|n_z| <= 1e-9``, a vertical surface, from which +Z cannot choose a side) the tie
    is broken deterministically: ``n_x > 0``, or ``n_y > 0`` when ``n_x`` is 0 too, and
    ``n_z`` is then set to exactly 0. Degenerate neighbourhoods (all points on a line
    or coincident) get a unit vector perpendicular to them, with no better guarantee.

    Parameters
    ----------
    points : array_like (N, 3)
        Finite coordinates, N >= 3.
    k : int
        Neighbourhood size, >= 3.

    Returns
    -------
    ndarray (N, 3)
        Unit normals, ``n_z >= 0``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> plane = np.column_stack([rng.uniform(0, 10, (50, 2)), np.zeros(50)])
    >>> n = estimate_normals(plane, k=8)
    >>> bool(np.allclose(n, [0, 0, 1]))
    True
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InvalidParameterError(f"points must have shape (N, 3), got {pts.shape}")
    if pts.shape[0] < MIN_POINTS:
        raise InvalidParameterError(f"estimate_normals needs at least {MIN_POINTS} points, "
                                    f"got {pts.shape[0]}")
    if not np.all(np.isfinite(pts)):
        raise InvalidParameterError("points contain NaN or infinite values")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 3:
        raise InvalidParameterError(f"k must be an integer >= 3, got {k!r}")
    kk = int(min(k, pts.shape[0]))
    _, idx = cKDTree(pts).query(pts, k=kk)
    nb = pts[idx]                                    # (N, k, 3)
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.matmul(nb.transpose(0, 2, 1), nb)      # batched matmul beats einsum here
    _, vecs = np.linalg.eigh(cov)                    # eigenvalues ascending
    n = vecs[:, :, 0].copy()
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    tie = np.abs(n[:, 2]) <= 1e-9
    sign = np.where(tie, np.where(n[:, 0] != 0, np.sign(n[:, 0]), np.sign(n[:, 1])),
                    np.sign(n[:, 2]))
    n *= np.where(sign == 0, 1.0, sign)[:, None]
    if tie.any():
        n[tie, 2] = 0.0
        n[tie] /= np.linalg.norm(n[tie], axis=1, keepdims=True)
    return n


def cloud_scene(path, tool_tip, *, wall: Wall | None = None, k: int = 16):
    """A one-frame :class:`~problems.scene.Scene` from a point-cloud file.

    Parameters
    ----------
    path : str or path-like
        A cloud file (see :func:`load_cloud`).
    tool_tip : array_like (3,)
        Tool tip position (mm).
    wall : Wall, optional
        The wall (default ``Wall()``); the single frame has breathing offset 0.
    k : int
        Neighbourhood size of :func:`estimate_normals` when the file has no normals.

    Returns
    -------
    Scene
        F = 1, the cloud and its unit normals (given or estimated), the tool tip, zero
        tool velocity and rotation, wall offset 0, name ``"custom"``, metadata
        ``{"source": str(path)}``.

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "cloud.npy")
    >>> g = np.mgrid[-50:51:10, -50:51:10].reshape(2, -1).T
    >>> np.save(f, np.column_stack([g, np.full(len(g), 20.0)]))
    >>> s = cloud_scene(f, [0, 0, 30])
    >>> s.n_frames, s.n_points, s.name
    (1, 121, 'custom')
    """
    try:
        tip = np.asarray(tool_tip, dtype=float)
    except (TypeError, ValueError):
        tip = np.empty(0)
    if tip.shape != (3,) or not np.all(np.isfinite(tip)):
        raise InvalidParameterError(f"tool_tip must be 3 finite numbers, got {tool_tip!r}")
    points, normals = load_cloud(path)
    if normals is None:
        normals = estimate_normals(points, k=k)
    from problems.scene import Scene

    return Scene(points[None], normals[None], tip[None], np.zeros((1, 3)), np.zeros((1, 2)),
                 np.zeros(1), Wall() if wall is None else wall, name="custom", metadata={"source": str(path)})

"""The JSON files of the project's conventions (docs/formats.rst), read and written with schema checks.

Writers go through :func:`atomic_write` (a temporary file in the same folder,
renamed on success), so a failure never leaves a damaged output file. Readers raise
:class:`~coverage_opt.errors.InvalidFileError` naming the file and the problem.
"""

from __future__ import annotations

import enum
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from coverage_opt.errors import CoverageOptError, InvalidFileError
from coverage_opt.files import atomic_path, atomic_write, load_npz, read_bytes
from coverage_opt.geometry import camera_to_world, quaternion
from coverage_opt.model import Instance, Solution, SolveStatus

__all__ = [
    "INSTANCE_SCHEMA", "SOLUTION_SCHEMA", "POSES_SCHEMA", "RUN_SCHEMA",
    "atomic_path", "atomic_write", "write_json", "read_json",
    "instance_to_dict", "instance_from_dict", "save_instance", "load_instance",
    "load_instance_npz", "loads_strict", "number_array", "write_instance_json",
    "solution_from_dict", "save_solution", "load_solution",
    "poses_to_dict", "poses_from_dict", "save_poses", "load_poses",
]

INSTANCE_SCHEMA = "coverage-opt/instance@1"
SOLUTION_SCHEMA = "coverage-opt/solution@1"
POSES_SCHEMA = "coverage-opt/goal-poses@1"
RUN_SCHEMA = "coverage-opt/run@1"


def _clean(obj):
    """JSON-safe copy: numpy scalars and arrays to Python, NaN refused."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        if not math.isfinite(f):
            raise CoverageOptError("refusing to write a NaN or infinite number to JSON")
        return f
    if isinstance(obj, enum.Enum):
        return obj.value
    return obj


def write_json(path, data: dict) -> None:
    """Write ``data`` as JSON atomically (NaN and infinity are refused)."""
    clean = _clean(data)
    text = json.dumps(clean, indent=1, allow_nan=False)
    atomic_write(path, lambda fh: fh.write(text + "\n"))


class _Refused(ValueError):
    """A JSON value that parses but that coverage-opt refuses (raised by the hooks)."""


def _reject_constant(name):
    raise _Refused(f"non-finite number {name} is not allowed")


_INT_LIMIT = 2 ** 63


def _check_tree(data, path, skip=()) -> None:
    """Depth, integer range and finiteness of every value but the ``skip`` fields
    (bulk numeric fields whose readers check them as arrays); iterative."""
    from coverage_opt.limits import MAX_DEPTH

    stack = [(v, 2) for k, v in data.items() if k not in skip] if isinstance(data, dict) \
        else [(data, 1)]
    while stack:
        v, d = stack.pop()
        t = type(v)
        if t is float:
            if not math.isfinite(v):
                raise InvalidFileError(path, "a number is out of the range of a double")
        elif t is int:
            if not -_INT_LIMIT <= v < _INT_LIMIT:
                raise InvalidFileError(path, "an integer is out of range (beyond 2**63 in magnitude)")
        elif t is dict or t is list:
            if d > MAX_DEPTH:
                raise InvalidFileError(path, f"nested more than {MAX_DEPTH} levels deep")
            stack.extend((x, d + 1) for x in (v.values() if t is dict else v))


def _pairs(pairs):
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise _Refused(f"duplicate key {k!r}")
            seen.add(k)
    return out


def loads_strict(text, path="<json>", *, top_object: bool = True, skip_depth=()):
    """Parse JSON strictly: duplicate keys, NaN and infinity, integers of 2**63 or
    more, doubles out of range, and nesting deeper than
    :data:`coverage_opt.limits.MAX_DEPTH` are refused with an
    :class:`InvalidFileError` naming ``path``.

    Examples
    --------
    >>> loads_strict('{"a": [1, 2.5]}')
    {'a': [1, 2.5]}
    >>> loads_strict('{"a": 1, "a": 2}', "f.json")
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: f.json: duplicate key 'a'
    """
    import gc

    # The cyclic collector would walk the millions of lists a large file makes, again
    # and again while they are created (half the parse time); none of them is cyclic.
    gc_was = gc.isenabled()
    gc.disable()
    try:
        data = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_pairs)
    except json.JSONDecodeError as exc:
        raise InvalidFileError(path, f"malformed or truncated JSON (line {exc.lineno}, "
                                     f"column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise InvalidFileError(path, "nested too deeply to be a coverage-opt file") from None
    except UnicodeDecodeError as exc:
        raise InvalidFileError(path, f"not UTF-8 text ({exc.reason} at byte "
                                     f"{exc.start})") from None
    except ValueError as exc:  # _Refused, and int() digit limits (4300 digits)
        msg = str(exc)
        if "integer string conversion" in msg:
            msg = "an integer literal is too long (more than 4300 digits)"
        raise InvalidFileError(path, msg or "invalid JSON value") from None
    finally:
        if gc_was:
            gc.enable()
    if top_object and not isinstance(data, dict):
        raise InvalidFileError(path, "expected a JSON object at the top level")
    _check_tree(data, path, skip_depth)
    return data


def _sniff_json(path):
    def sniff(block: bytes) -> None:
        head = block.lstrip(b" \t\r\n")
        if head.startswith(b"\xef\xbb\xbf"):
            head = head[3:].lstrip(b" \t\r\n")
        if head and head[:1] != b"{":
            raise InvalidFileError(path, f"not a JSON object (starts with byte "
                                         f"0x{head[0]:02x})")
    return sniff


def read_json(path, schema: str | None = None, *, skip_depth=()) -> dict:
    """Read a JSON object strictly (:func:`loads_strict`; at most
    :func:`coverage_opt.files.read_limit` bytes) and check its ``schema`` field
    (exact name and version)."""
    path = Path(path)
    raw = read_bytes(path, sniff=_sniff_json(path))
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    data = loads_strict(raw, path, skip_depth=skip_depth)
    if schema is not None:
        _check_schema(data, schema, path)
    return data


def _check_schema(data: dict, schema: str, path) -> None:
    got = data.get("schema")
    if got is None:
        raise InvalidFileError(path, f"missing field 'schema' (expected {schema!r})")
    if got != schema:
        base = schema.split("@")[0]
        if isinstance(got, str) and got.split("@")[0] == base:
            raise InvalidFileError(path, f"unsupported version {got!r}; this version of "
                                         f"coverage-opt reads {schema!r}")
        shown = got if isinstance(got, str) else type(got).__name__
        raise InvalidFileError(path, f"unknown schema {shown!r}, expected {schema!r}")


# -- field helpers -------------------------------------------------------------------

def _field(data: dict, key: str, path):
    if key not in data:
        raise InvalidFileError(path, f"missing field {key!r}")
    return data[key]


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _int_field(data, key, path, minimum=None):
    v = _field(data, key, path)
    if isinstance(v, bool) or not isinstance(v, int):
        raise InvalidFileError(path, f"field {key!r} must be an integer, got {_short(v)}")
    if minimum is not None and v < minimum:
        raise InvalidFileError(path, f"field {key!r} must be >= {minimum}, got {v}")
    return v


def _number_or_null(data, key, path, *, required=True):
    v = _field(data, key, path) if required else data.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InvalidFileError(path, f"field {key!r} must be a number or null, got "
                                     f"{_short(v)}")
    v = float(v)
    if not math.isfinite(v):
        raise InvalidFileError(path, f"field {key!r} must be finite")
    return v


def _has_non_number(value) -> object:
    """The first leaf of nested lists that is not an int or float (bools included),
    or a sentinel ``_OK``."""
    stack = [value]
    while stack:
        v = stack.pop()
        if type(v) is list:
            if not all(type(x) in (int, float) for x in v):
                stack.extend(v)
        elif type(v) not in (int, float):
            return v
    return _OK


_OK = object()


def _array(value, key, path, shape=None) -> np.ndarray:
    """A float array from nested lists of numbers: strings, booleans and null refused."""
    if not isinstance(value, list):
        raise InvalidFileError(path, f"field {key!r} must be an array of numbers, got "
                                     f"{_short(value)}")
    bad = _has_non_number(value)
    if bad is not _OK:
        what = ("a boolean" if isinstance(bad, bool) else "a string" if isinstance(bad, str)
                else "null" if bad is None else "an object")
        raise InvalidFileError(path, f"field {key!r} must hold numbers only, found {what} "
                                     f"({_short(bad)})")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidFileError(path, f"field {key!r} must be a regular array of numbers "
                                     "(rows of equal length)") from None
    if shape is not None and arr.shape != shape:
        raise InvalidFileError(path, f"field {key!r} must have shape {list(shape)}, "
                                     f"got {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidFileError(path, f"field {key!r} contains NaN or infinite values")
    return arr


def number_array(value, key, path, shape=None) -> np.ndarray:
    """A finite float array from nested JSON lists of numbers, strictly (booleans,
    strings and null refused); errors name ``path`` and ``key``.

    Examples
    --------
    >>> number_array([[1, 2.5]], "x", "f.json").tolist()
    [[1.0, 2.5]]
    >>> number_array([1, "2"], "x", "f.json")
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidFileError: f.json: field 'x' must hold numbers only, found a string ('2')
    """
    return _array(value, key, path, shape)


# -- instance ------------------------------------------------------------------------

def _header_dict(instance: Instance) -> dict:
    return {
        "schema": INSTANCE_SCHEMA,
        "n_cameras": instance.n_cameras,
        "n_candidates": instance.n_candidates,
        "n_points": instance.n_points,
        "semantics": instance.semantics,
        "budget": instance.budget,
    }


_COO_BLOCK = 1 << 22


def _coverage_blocks(instance: Instance):
    """The non-zeros of the coverage as (i, k, j, value) arrays, block by block of
    the flat tensor, so that writing needs memory of one block, not of all rows."""
    a = instance.coverage
    flat = a.reshape(-1)
    for s in range(0, flat.size, _COO_BLOCK):
        nz = np.flatnonzero(flat[s:s + _COO_BLOCK])
        if nz.size:
            i, k, j = np.unravel_index(nz + s, a.shape)
            yield i, k, j, flat[s + nz]


def _coverage_coo(instance: Instance):
    """All non-zeros: index (nnz, 3) int32 and values (nnz,) float64."""
    nnz = int(np.count_nonzero(instance.coverage))
    idx = np.empty((nnz, 3), dtype=np.int32)
    vals = np.empty(nnz)
    n = 0
    for i, k, j, v in _coverage_blocks(instance):
        m = v.size
        idx[n:n + m, 0], idx[n:n + m, 1], idx[n:n + m, 2] = i, k, j
        vals[n:n + m] = v
        n += m
    return idx, vals


def instance_to_dict(instance: Instance) -> dict:
    """The ``coverage-opt/instance@1`` object of an instance."""
    idx, v = _coverage_coo(instance)
    rows = [[*r, x] for r, x in zip(idx.tolist(), v.tolist(), strict=True)]
    return {
        **_header_dict(instance),
        "weights": instance.weights.tolist(),
        "motion_cost": instance.motion_cost.tolist(),
        "coverage": rows,
        "metadata": instance.metadata,
        **({} if instance.conflicts is None else
           {"conflicts": instance.conflicts.tolist()}),
    }


def _header_fields(data: dict, path):
    """Counts, semantics and budget of an instance header (JSON object or .npz header)."""
    n_c = _int_field(data, "n_cameras", path, 2)
    n_k = _int_field(data, "n_candidates", path, 1)
    n_p = _int_field(data, "n_points", path, 1)
    semantics = _field(data, "semantics", path)
    if not isinstance(semantics, str):
        raise InvalidFileError(path, f"field 'semantics' must be a string, got "
                                     f"{_short(semantics)}")
    budget = _field(data, "budget", path)
    if budget is not None and (isinstance(budget, bool) or not isinstance(budget, (int, float))):
        raise InvalidFileError(path, f"field 'budget' must be a number or null, got "
                                     f"{_short(budget)}")
    meta = data.get("metadata", {})
    if not isinstance(meta, dict):
        raise InvalidFileError(path, "field 'metadata' must be an object")
    return n_c, n_k, n_p, semantics, budget, meta


def _rows_array(rows, path) -> np.ndarray:
    """(n, 4) float array of coverage rows [i, k, j, a], types checked column by column
    at C speed: i, k, j integers, a a number (booleans, strings, null refused)."""
    if not isinstance(rows, list):
        raise InvalidFileError(path, "field 'coverage' must be a list of [i, k, j, a] rows")
    if not rows:
        return np.zeros((0, 4))
    if set(map(type, rows)) != {list} or set(map(len, rows)) != {4}:
        r = next(r for r, row in enumerate(rows) if type(row) is not list or len(row) != 4)
        raise InvalidFileError(path, f"coverage row {r} must be [i, k, j, a], got "
                                     f"{_short(rows[r])}")
    from itertools import chain
    from operator import itemgetter

    if not set(map(type, chain.from_iterable(rows))) <= {int, float}:
        r = next(r for r, row in enumerate(rows) if not {type(x) for x in row} <= {int, float})
        raise InvalidFileError(path, f"coverage row {r} must hold numbers only, got "
                                     f"{_short(rows[r])}")
    for c in range(3):
        if set(map(type, map(itemgetter(c), rows))) != {int}:
            r = next(r for r, row in enumerate(rows) if type(row[c]) is not int)
            raise InvalidFileError(path, f"coverage row {r}: {'ikj'[c]} must be an integer, "
                                         f"got {_short(rows[r][c])}")
    try:
        arr = np.fromiter(chain.from_iterable(rows), dtype=float, count=4 * len(rows))
    except OverflowError:
        raise InvalidFileError(path, "coverage: an integer is out of range") from None
    return arr.reshape(-1, 4)


def _coverage_dense(n_c, n_k, n_p, ijk, vals, path) -> np.ndarray:
    from coverage_opt.limits import check_dense_memory

    try:
        check_dense_memory(n_c, n_k, n_p, copies=2)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None
    for col, (name, n) in enumerate((("i", n_c), ("k", n_k), ("j", n_p))):
        bad = np.flatnonzero((ijk[:, col] < 0) | (ijk[:, col] >= n))
        if bad.size:
            raise InvalidFileError(path, f"coverage row {int(bad[0])}: index {name}="
                                         f"{int(ijk[bad[0], col])} out of range [0, {n - 1}]")
    if not np.all(np.isfinite(vals)):
        raise InvalidFileError(path, "coverage contains NaN or infinite values")
    bad = np.flatnonzero((vals < 0) | (vals > 1))
    if bad.size:
        raise InvalidFileError(path, f"coverage row {int(bad[0])}: value {vals[bad[0]]:g} "
                                     "outside [0, 1]")
    flat = np.ravel_multi_index(ijk.T, (n_c, n_k, n_p))
    a = np.zeros(n_c * n_k * n_p)
    if flat.size:
        order = np.sort(flat)
        dup = np.flatnonzero(order[1:] == order[:-1])
        if dup.size:
            idx = np.unravel_index(int(order[dup[0]]), (n_c, n_k, n_p))
            raise InvalidFileError(path, f"duplicate coverage row for (i, k, j) = "
                                         f"{tuple(int(x) for x in idx)}")
        a[flat] = vals
    return a.reshape(n_c, n_k, n_p)


def _make_instance(n_c, n_k, n_p, semantics, budget, meta, w, m, a, path,
                   conflicts=None) -> Instance:
    try:
        return Instance(a, w, m, budget=budget, semantics=semantics, metadata=meta,
                        conflicts=conflicts)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None


def instance_from_dict(data: dict, path="<instance>") -> Instance:
    """Parse and validate an instance object; errors name ``path``."""
    if data.get("schema") != INSTANCE_SCHEMA:
        _check_schema(data, INSTANCE_SCHEMA, path)
    n_c, n_k, n_p, semantics, budget, meta = _header_fields(data, path)
    w = _array(_field(data, "weights", path), "weights", path, (n_p,))
    m = _array(_field(data, "motion_cost", path), "motion_cost", path, (n_c, n_k))
    arr = _rows_array(_field(data, "coverage", path), path)
    ijk = arr[:, :3].astype(np.int64)
    a = _coverage_dense(n_c, n_k, n_p, ijk, arr[:, 3], path)
    conflicts = _conflict_rows(data.get("conflicts"), path)
    return _make_instance(n_c, n_k, n_p, semantics, budget, meta, w, m, a, path, conflicts)


def _conflict_rows(rows, path):
    """Optional ``conflicts``: a list of ``[i, k, i2, k2]`` integer rows (or null)."""
    if rows is None:
        return None
    if not isinstance(rows, list) or any(
            not isinstance(r, list) or len(r) != 4
            or any(isinstance(x, bool) or not isinstance(x, int) for x in r) for r in rows):
        raise InvalidFileError(path, "field 'conflicts' must be a list of [i, k, i2, k2] "
                                     "integer rows")
    try:
        return np.array(rows, dtype=np.int64).reshape(-1, 4)
    except OverflowError:
        raise InvalidFileError(path, "field 'conflicts': an integer is out of range") from None


def write_instance_json(instance: Instance, fh) -> None:
    """Stream the JSON of an instance: the coverage rows are formatted in blocks, so
    memory stays linear in the non-zeros with a small constant (no list of rows)."""
    head = _clean(_header_dict(instance))
    fh.write("{\n")
    for key, value in head.items():
        fh.write(f" {json.dumps(key)}: {json.dumps(value, allow_nan=False)},\n")
    fh.write(f' "weights": {json.dumps(_clean(instance.weights), allow_nan=False)},\n')
    fh.write(f' "motion_cost": {json.dumps(_clean(instance.motion_cost), allow_nan=False)},\n')
    fh.write(' "coverage": [')
    first = True
    for bi, bk, bj, bv in _coverage_blocks(instance):
        for s in range(0, bv.size, 1 << 16):
            sl = slice(s, s + (1 << 16))
            rows = zip(bi[sl].tolist(), bk[sl].tolist(), bj[sl].tolist(),
                       map(repr, bv[sl].tolist()), strict=True)
            text = ",\n  ".join(f"[{a},{b},{c},{d}]" for a, b, c, d in rows)
            fh.write(("\n  " if first else ",\n  ") + text)
            first = False
    fh.write("\n ],\n")
    if instance.conflicts is not None:
        fh.write(f' "conflicts": {json.dumps(instance.conflicts.tolist())},\n')
    fh.write(f' "metadata": {json.dumps(_clean(instance.metadata), allow_nan=False)}\n}}\n')


def _save_instance_npz(instance: Instance, fh) -> None:
    idx, v = _coverage_coo(instance)
    head = {**_header_dict(instance), "metadata": instance.metadata}
    extra = {} if instance.conflicts is None else {
        "conflicts": np.asarray(instance.conflicts, dtype=np.int64)}
    np.savez(fh, header=np.array(json.dumps(_clean(head), allow_nan=False)),
             weights=np.asarray(instance.weights, dtype=float),
             motion_cost=np.asarray(instance.motion_cost, dtype=float),
             coverage_index=idx, coverage_value=v, **extra)


_NPZ_KEYS = ("header", "weights", "motion_cost", "coverage_index", "coverage_value")


def _npz_header(arr, path) -> dict:
    if arr.shape != () or arr.dtype.kind != "U":
        raise InvalidFileError(path, "member 'header' must be a JSON text")
    data = loads_strict(str(arr), f"{path} (header)")
    return data


def _npz_numbers(arr, key, path, shape, kinds="fiu") -> np.ndarray:
    if arr.dtype.kind not in kinds:
        raise InvalidFileError(path, f"member {key!r} must hold numbers, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise InvalidFileError(path, f"member {key!r} must have shape {list(shape)}, got "
                                     f"{list(arr.shape)}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise InvalidFileError(path, f"member {key!r} contains NaN or infinite values")
    return arr


def load_instance_npz(path) -> Instance:
    """Read the binary companion of ``coverage-opt/instance@1``: an ``.npz`` with a JSON
    ``header`` (schema, counts, semantics, budget, metadata), ``weights`` (N_P,),
    ``motion_cost`` (N_C, N_K), ``coverage_index`` (nnz, 3) integers and
    ``coverage_value`` (nnz,). Read without pickle, with the JSON reader's checks."""
    z = load_npz(path, _NPZ_KEYS, optional=("conflicts",))
    head = _npz_header(z["header"], path)
    _check_schema(head, INSTANCE_SCHEMA, path)
    n_c, n_k, n_p, semantics, budget, meta = _header_fields(head, path)
    w = _npz_numbers(z["weights"], "weights", path, (n_p,)).astype(float)
    m = _npz_numbers(z["motion_cost"], "motion_cost", path, (n_c, n_k)).astype(float)
    idx = z["coverage_index"]
    if idx.ndim != 2 or idx.shape[1] != 3 or idx.dtype.kind not in "iu":
        raise InvalidFileError(path, "member 'coverage_index' must be integers of shape "
                                     f"[nnz, 3], got {idx.dtype} {list(idx.shape)}")
    vals = _npz_numbers(z["coverage_value"], "coverage_value", path, (idx.shape[0],), "f")
    a = _coverage_dense(n_c, n_k, n_p, idx.astype(np.int64), vals.astype(float), path)
    conflicts = None
    if "conflicts" in z:
        conflicts = z["conflicts"]
        if conflicts.ndim != 2 or conflicts.shape[1] != 4 or conflicts.dtype.kind not in "iu":
            raise InvalidFileError(path, "member 'conflicts' must be integers of shape "
                                         f"[n, 4], got {conflicts.dtype} {list(conflicts.shape)}")
        conflicts = conflicts.astype(np.int64)
    return _make_instance(n_c, n_k, n_p, semantics, budget, meta, w, m, a, path, conflicts)


#: Peak memory of parsing a JSON instance, in bytes per byte of file (measured: a
#: 40 MB file peaks at about 400 MB, the Python lists of its coverage rows).
_JSON_PARSE_FACTOR = 12


def _check_parse_memory(path) -> None:
    from coverage_opt.limits import available_memory

    try:
        size = os.stat(path).st_size
    except OSError:
        return  # the reader names the problem
    avail = available_memory()
    need = _JSON_PARSE_FACTOR * size
    if avail is not None and size > (64 << 20) and need > 0.8 * avail:
        raise InvalidFileError(path, f"a JSON instance of {size / 2**20:,.0f} MiB needs about "
                                     f"{need / 2**30:.1f} GiB to parse, but only "
                                     f"{avail / 2**30:.1f} GiB is available; write it as "
                                     ".npz (same fields, about 20 times faster, a fraction "
                                     "of the memory)")


def _is_npz(path) -> bool:
    return str(path).lower().endswith(".npz")


def save_instance(instance: Instance, path) -> None:
    """Write an instance: ``coverage-opt/instance@1`` JSON, or its binary companion when
    the name ends in ``.npz`` (same fields; much faster to read and write)."""
    if _is_npz(path):
        atomic_write(path, lambda fh: _save_instance_npz(instance, fh), binary=True)
    else:
        _clean(instance.metadata)  # refuse NaN before anything is written
        atomic_write(path, lambda fh: write_instance_json(instance, fh))


def load_instance(path) -> Instance:
    """Read an instance file: ``coverage-opt/instance@1`` JSON, or the ``.npz``
    companion (chosen by the name's extension)."""
    if _is_npz(path):
        return load_instance_npz(path)
    _check_parse_memory(path)
    return instance_from_dict(read_json(path, INSTANCE_SCHEMA, skip_depth=("coverage",)),
                              path)


# -- solution ------------------------------------------------------------------------

def solution_to_dict(solution: Solution) -> dict:
    return {"schema": SOLUTION_SCHEMA, **solution.to_dict()}


def solution_from_dict(data: dict, path="<solution>") -> Solution:
    """Parse a solution object strictly (types of every field checked)."""
    for key in ("solver", "status", "selection", "objective", "bound", "motion_cost",
                "wall_time_s"):
        _field(data, key, path)
    if not isinstance(data["solver"], str):
        raise InvalidFileError(path, f"field 'solver' must be a string, got "
                                     f"{_short(data['solver'])}")
    try:
        status = SolveStatus(data["status"])
    except (ValueError, TypeError):
        raise InvalidFileError(path, f"unknown status {_short(data['status'])}") from None
    sel = data["selection"]
    if sel is not None:
        if not isinstance(sel, list) or any(isinstance(x, bool) or not isinstance(x, int)
                                            or x < 0 for x in sel):
            raise InvalidFileError(path, "field 'selection' must be a list of integers "
                                         ">= 0 or null")
    objective = _number_or_null(data, "objective", path)
    bound = _number_or_null(data, "bound", path)
    motion = _number_or_null(data, "motion_cost", path)
    wall = _number_or_null(data, "wall_time_s", path)
    if wall is None or wall < 0:
        raise InvalidFileError(path, "field 'wall_time_s' must be a number >= 0")
    stats = data.get("stats", {})
    if not isinstance(stats, dict):
        raise InvalidFileError(path, "field 'stats' must be an object")
    try:
        return Solution(data["solver"], status, sel, objective, bound, motion, wall, stats)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None


def save_solution(solution: Solution, path) -> None:
    write_json(path, solution_to_dict(solution))


def load_solution(path) -> Solution:
    return solution_from_dict(read_json(path, SOLUTION_SCHEMA), path)


# -- poses ---------------------------------------------------------------------------

#: What every goal-poses file says about itself (written; checked when a file has it).
POSE_CONVENTIONS = {
    "frame": "world: z up out of the patient",
    "units": "mm",
    "angle_units": "rad",
    "view_axis": "-z",
    "angle_order": "R = R_x(-Q_Y) @ R_y(Q_X), rotation_rad = [Q_X, Q_Y]",
    "quaternion_order": "wxyz",
    "matrix": "camera_to_world",
}


def camera_to_dict(camera=None) -> dict:
    """The ``camera`` block of a goal-poses file (default ``CameraModel()``)."""
    from coverage_opt.geometry import CameraModel

    cam = CameraModel() if camera is None else camera
    return {"model": "cone", "fov_half_rad": float(cam.fov_half),
            "fov_half_deg": float(np.rad2deg(cam.fov_half)), "near_mm": float(cam.near),
            "far_mm": float(cam.far)}


def poses_to_dict(poses, *, frame: int | None = None, solver: str | None = None,
                  objective: float | None = None, ids=None, extra: dict | None = None,
                  camera=None) -> dict:
    """The ``coverage-opt/goal-poses@1`` object of poses (N_C, 5), with the
    ``conventions`` block and the camera model (default ``CameraModel()``)."""
    p = np.asarray(poses, dtype=float)
    ids = list(range(p.shape[0])) if ids is None else list(ids)
    cams = []
    for i, pose in enumerate(p):
        cams.append({
            "id": ids[i],
            "position_mm": pose[:3].tolist(),
            "rotation_rad": pose[3:5].tolist(),
            "quaternion_wxyz": quaternion(pose[3], pose[4]).tolist(),
            "matrix": camera_to_world(pose).tolist(),
        })
    out = {"schema": POSES_SCHEMA, "conventions": dict(POSE_CONVENTIONS),
           "camera": camera_to_dict(camera), "frame": frame, "solver": solver,
           "objective": objective, "cameras": cams}
    if extra:
        out.update(extra)
    return out


#: Largest |rotation| a pose file may hold (rad); any real tilt is far inside it.
_ROT_LIMIT = 2 * math.pi
_MAX_CAMERAS = 1000


def poses_from_dict(data: dict, path="<poses>") -> np.ndarray:
    """Poses (N_C, 5) from a goal-poses object (position and rotation are used)."""
    _check_conventions(data, path)
    cams = _field(data, "cameras", path)
    if not isinstance(cams, list) or len(cams) < 2:
        raise InvalidFileError(path, "field 'cameras' must list at least 2 cameras")
    if len(cams) > _MAX_CAMERAS:
        raise InvalidFileError(path, f"field 'cameras' lists {len(cams)} cameras, more "
                                     f"than {_MAX_CAMERAS}")
    out = np.empty((len(cams), 5))
    for i, cam in enumerate(cams):
        if not isinstance(cam, dict):
            raise InvalidFileError(path, f"camera {i} must be an object")
        pos = _array(_field(cam, "position_mm", path), f"cameras[{i}].position_mm", path, (3,))
        rot = _array(_field(cam, "rotation_rad", path), f"cameras[{i}].rotation_rad", path,
                     (2,))
        if np.any(np.abs(rot) > _ROT_LIMIT):
            raise InvalidFileError(path, f"field 'cameras[{i}].rotation_rad' must lie in "
                                         f"[-2 pi, 2 pi], got {rot.tolist()}")
        out[i, :3] = pos
        out[i, 3:] = rot
        _check_pose_consistency(cam, i, pos, rot, path)
    goal_search(data, path)
    return out


def goal_search(data: dict, path="<poses>") -> dict | None:
    """The optional ``search`` block of a goal-poses object (how the goal was found),
    checked: an object whose ``method`` is ``local`` or ``global``; None if absent."""
    block = data.get("search")
    if block is None:
        return None
    if not isinstance(block, dict) or block.get("method") not in ("local", "global"):
        raise InvalidFileError(path, "field 'search' must be an object with 'method' "
                                     "'local' or 'global'")
    return block


def _check_conventions(data: dict, path) -> None:
    conv = data.get("conventions")
    if conv is None:
        return
    if not isinstance(conv, dict):
        raise InvalidFileError(path, "field 'conventions' must be an object")
    for key, want in POSE_CONVENTIONS.items():
        if key in conv and conv[key] != want:
            raise InvalidFileError(path, f"conventions.{key} is {conv[key]!r}; coverage-opt "
                                         f"reads pose files with {key} {want!r}")


def _check_pose_consistency(cam: dict, i: int, pos, rot, path, tol: float = 1e-6) -> None:
    """A quaternion or matrix that a file gives must describe its angles and position."""
    from coverage_opt.geometry import rotation_matrix

    name = f"camera {i} (id {cam.get('id')!r})"
    if "quaternion_wxyz" in cam:
        q = _array(cam["quaternion_wxyz"], f"cameras[{i}].quaternion_wxyz", path, (4,))
        norm = float(np.linalg.norm(q))
        if norm == 0 or abs(abs(float(q @ quaternion(rot[0], rot[1]))) / norm - 1) > tol:
            raise InvalidFileError(path, f"{name}: quaternion_wxyz {q.tolist()} contradicts "
                                         f"rotation_rad {rot.tolist()} (expected "
                                         f"{quaternion(rot[0], rot[1]).round(9).tolist()})")
    if "matrix" in cam:
        m = _array(cam["matrix"], f"cameras[{i}].matrix", path, (4, 4))
        if np.max(np.abs(m[:3, :3] - rotation_matrix(rot[0], rot[1]))) > tol \
                or np.max(np.abs(m[3] - [0, 0, 0, 1])) > tol:
            raise InvalidFileError(path, f"{name}: the rotation of 'matrix' contradicts "
                                         f"rotation_rad {rot.tolist()} (the matrix is "
                                         "camera-to-world)")
        if np.max(np.abs(m[:3, 3] - pos)) > tol * max(1.0, float(np.max(np.abs(pos)))):
            raise InvalidFileError(path, f"{name}: the translation of 'matrix' "
                                         f"{m[:3, 3].tolist()} contradicts position_mm "
                                         f"{pos.tolist()}")


def save_poses(poses, path, **kw) -> None:
    write_json(path, poses_to_dict(poses, **kw))


def load_poses(path, bound: float = 200.0) -> np.ndarray:
    """Read poses (N_C, 5) from a ``coverage-opt/goal-poses@1`` file, checking bounds."""
    from problems.instances import check_poses  # late: io is the top layer

    poses = poses_from_dict(read_json(path, POSES_SCHEMA), path)
    try:
        return check_poses(poses, bound)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None


def jsonable(obj: Any):
    """Public alias of the JSON cleaner for other writers (run files, sweeps)."""
    return _clean(obj)

"""The JSON files of SPEC section 8, read and written with schema checks.

Writers go through :func:`atomic_write` (a temporary file in the same folder,
renamed on success), so a failure never leaves a damaged output file. Readers raise
:class:`~coverage_opt.errors.InvalidFileError` naming the file and the problem.
"""

from __future__ import annotations

import enum
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from coverage_opt.errors import CoverageOptError, InvalidFileError
from coverage_opt.files import atomic_path, atomic_write
from coverage_opt.geometry import camera_to_world, quaternion
from coverage_opt.model import Instance, Solution, SolveStatus

__all__ = [
    "INSTANCE_SCHEMA", "SOLUTION_SCHEMA", "POSES_SCHEMA", "RUN_SCHEMA",
    "atomic_path", "atomic_write", "write_json", "read_json",
    "instance_to_dict", "instance_from_dict", "save_instance", "load_instance",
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


def _reject_constant(name):
    raise ValueError(f"non-finite number {name} is not allowed")


def read_json(path, schema: str | None = None) -> dict:
    """Read a JSON object and check its ``schema`` field (exact name and version)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InvalidFileError(path, "no such file") from None
    except IsADirectoryError:
        raise InvalidFileError(path, "is a folder, not a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidFileError(path, f"cannot be read ({exc})") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise InvalidFileError(path, f"malformed or truncated JSON (line {exc.lineno}, "
                                     f"column {exc.colno}: {exc.msg})") from None
    except ValueError as exc:
        raise InvalidFileError(path, str(exc)) from None
    if not isinstance(data, dict):
        raise InvalidFileError(path, "expected a JSON object at the top level")
    if schema is not None:
        got = data.get("schema")
        if got is None:
            raise InvalidFileError(path, f"missing field 'schema' (expected {schema!r})")
        if got != schema:
            base = schema.split("@")[0]
            if isinstance(got, str) and got.split("@")[0] == base:
                raise InvalidFileError(path, f"unsupported version {got!r}; this version of "
                                             f"coverage-opt reads {schema!r}")
            raise InvalidFileError(path, f"unknown schema {got!r}, expected {schema!r}")
    return data


# -- field helpers -------------------------------------------------------------------

def _field(data: dict, key: str, path):
    if key not in data:
        raise InvalidFileError(path, f"missing field {key!r}")
    return data[key]


def _int_field(data, key, path, minimum=None):
    v = _field(data, key, path)
    if isinstance(v, bool) or not isinstance(v, int):
        raise InvalidFileError(path, f"field {key!r} must be an integer, got {v!r}")
    if minimum is not None and v < minimum:
        raise InvalidFileError(path, f"field {key!r} must be >= {minimum}, got {v}")
    return v


def _array(value, key, path, shape=None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidFileError(path, f"field {key!r} must be an array of numbers") from None
    if shape is not None and arr.shape != shape:
        raise InvalidFileError(path, f"field {key!r} must have shape {list(shape)}, "
                                     f"got {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidFileError(path, f"field {key!r} contains NaN or infinite values")
    return arr


# -- instance ------------------------------------------------------------------------

def instance_to_dict(instance: Instance) -> dict:
    """The ``coverage-opt/instance@1`` object of an instance."""
    a = instance.coverage
    idx = np.argwhere(a != 0)
    rows = [[int(i), int(k), int(j), float(a[i, k, j])] for i, k, j in idx]
    return {
        "schema": INSTANCE_SCHEMA,
        "n_cameras": instance.n_cameras,
        "n_candidates": instance.n_candidates,
        "n_points": instance.n_points,
        "semantics": instance.semantics,
        "budget": instance.budget,
        "weights": instance.weights.tolist(),
        "motion_cost": instance.motion_cost.tolist(),
        "coverage": rows,
        "metadata": instance.metadata,
        **({} if instance.conflicts is None else
           {"conflicts": instance.conflicts.tolist()}),
    }


def instance_from_dict(data: dict, path="<instance>") -> Instance:
    """Parse and validate an instance object; errors name ``path``."""
    if data.get("schema") != INSTANCE_SCHEMA:
        raise InvalidFileError(path, f"unknown schema {data.get('schema')!r}, "
                                     f"expected {INSTANCE_SCHEMA!r}")
    n_c = _int_field(data, "n_cameras", path, 2)
    n_k = _int_field(data, "n_candidates", path, 1)
    n_p = _int_field(data, "n_points", path, 1)
    semantics = _field(data, "semantics", path)
    budget = _field(data, "budget", path)
    if budget is not None and (isinstance(budget, bool) or not isinstance(budget, (int, float))):
        raise InvalidFileError(path, f"field 'budget' must be a number or null, got {budget!r}")
    w = _array(_field(data, "weights", path), "weights", path, (n_p,))
    m = _array(_field(data, "motion_cost", path), "motion_cost", path, (n_c, n_k))
    rows = _field(data, "coverage", path)
    if not isinstance(rows, list):
        raise InvalidFileError(path, "field 'coverage' must be a list of [i, k, j, a] rows")
    a = np.zeros((n_c, n_k, n_p))
    if rows:
        for r, row in enumerate(rows):
            if (not isinstance(row, list) or len(row) != 4
                    or any(isinstance(x, bool) or not isinstance(x, int) for x in row[:3])
                    or isinstance(row[3], bool) or not isinstance(row[3], (int, float))):
                raise InvalidFileError(path, f"coverage row {r} must be [i, k, j, a] with "
                                             f"integer i, k, j, got {row!r}")
        arr = np.array(rows, dtype=float)
        ijk = arr[:, :3].astype(np.int64)
        vals = arr[:, 3]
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
        uniq, counts = np.unique(flat, return_counts=True)
        if np.any(counts > 1):
            dup = np.unravel_index(uniq[counts > 1][0], (n_c, n_k, n_p))
            raise InvalidFileError(path, f"duplicate coverage row for (i, k, j) = "
                                         f"{tuple(int(x) for x in dup)}")
        a[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = vals
    meta = data.get("metadata", {})
    if not isinstance(meta, dict):
        raise InvalidFileError(path, "field 'metadata' must be an object")
    conflicts = _conflict_rows(data.get("conflicts"), path)
    try:
        return Instance(a, w, m, budget=budget, semantics=semantics, metadata=meta,
                        conflicts=conflicts)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None


def _conflict_rows(rows, path):
    """Optional ``conflicts``: a list of ``[i, k, i2, k2]`` integer rows (or null)."""
    if rows is None:
        return None
    if not isinstance(rows, list) or any(
            not isinstance(r, list) or len(r) != 4
            or any(isinstance(x, bool) or not isinstance(x, int) for x in r) for r in rows):
        raise InvalidFileError(path, "field 'conflicts' must be a list of [i, k, i2, k2] "
                                     "integer rows")
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def save_instance(instance: Instance, path) -> None:
    write_json(path, instance_to_dict(instance))


def load_instance(path) -> Instance:
    """Read a ``coverage-opt/instance@1`` file."""
    return instance_from_dict(read_json(path, INSTANCE_SCHEMA), path)


# -- solution ------------------------------------------------------------------------

def solution_to_dict(solution: Solution) -> dict:
    return {"schema": SOLUTION_SCHEMA, **solution.to_dict()}


def solution_from_dict(data: dict, path="<solution>") -> Solution:
    for key in ("solver", "status", "selection", "objective", "bound", "motion_cost",
                "wall_time_s"):
        _field(data, key, path)
    try:
        status = SolveStatus(data["status"])
    except ValueError:
        raise InvalidFileError(path, f"unknown status {data['status']!r}") from None
    sel = data["selection"]
    if sel is not None:
        if not isinstance(sel, list) or any(isinstance(x, bool) or not isinstance(x, int)
                                            for x in sel):
            raise InvalidFileError(path, "field 'selection' must be a list of integers or null")
    return Solution(data["solver"], status, sel, data["objective"], data["bound"],
                    data["motion_cost"], float(data["wall_time_s"]), data.get("stats", {}))


def save_solution(solution: Solution, path) -> None:
    write_json(path, solution_to_dict(solution))


def load_solution(path) -> Solution:
    return solution_from_dict(read_json(path, SOLUTION_SCHEMA), path)


# -- poses ---------------------------------------------------------------------------

def poses_to_dict(poses, *, frame: int | None = None, solver: str | None = None,
                  objective: float | None = None, ids=None, extra: dict | None = None) -> dict:
    """The ``coverage-opt/goal-poses@1`` object of poses (N_C, 5)."""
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
    out = {"schema": POSES_SCHEMA, "frame": frame, "solver": solver, "objective": objective,
           "cameras": cams}
    if extra:
        out.update(extra)
    return out


def poses_from_dict(data: dict, path="<poses>") -> np.ndarray:
    """Poses (N_C, 5) from a goal-poses object (position and rotation are used)."""
    cams = _field(data, "cameras", path)
    if not isinstance(cams, list) or len(cams) < 2:
        raise InvalidFileError(path, "field 'cameras' must list at least 2 cameras")
    out = np.empty((len(cams), 5))
    for i, cam in enumerate(cams):
        if not isinstance(cam, dict):
            raise InvalidFileError(path, f"camera {i} must be an object")
        pos = _array(_field(cam, "position_mm", path), f"cameras[{i}].position_mm", path, (3,))
        rot = _array(_field(cam, "rotation_rad", path), f"cameras[{i}].rotation_rad", path,
                     (2,))
        out[i, :3] = pos
        out[i, 3:] = rot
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

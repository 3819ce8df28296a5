"""Goal-poses files: ``coverage-opt/goal-poses@1``, poses with their conventions and camera.

Each camera is written with its position and rotation, its quaternion and its
camera-to-world matrix; a reader uses the position and rotation and checks that a
quaternion or matrix in the file agrees with them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt.errors import CoverageOptError, InvalidFileError, InvalidParameterError
from coverage_opt.geometry import (
    XY_BOUND,
    CameraModel,
    camera_to_world,
    check_poses,
    quaternion,
    rotation_matrix,
)
from coverage_opt.io.cameras import camera_to_dict
from coverage_opt.io.strict_json import (
    _array,
    _field,
    _int_field,
    _number_or_null,
    _short,
    read_json,
    write_json,
)
from coverage_opt.tolerance import POSE_FILE_ATOL

__all__ = ["POSES_SCHEMA", "POSE_CONVENTIONS", "SOURCE_UNITS", "camera_to_dict", "poses_to_dict",
           "source_units_field", "check_rigid",
           "poses_from_dict", "goal_search", "goal_fields", "save_poses", "load_poses"]

POSES_SCHEMA = "coverage-opt/goal-poses@1"
#: The units a recording may come in (``source_units`` of goal and run files).
SOURCE_UNITS = ("mm", "m")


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


def poses_to_dict(poses: ArrayLike, *, frame: int | None = None, solver: str | None = None,
                  objective: float | None = None, ids: Iterable[Any] | None = None,
                  extra: dict[str, Any] | None = None,
                  camera: CameraModel | None = None,
                  source_units: str = "mm",
                  source_to_world: ArrayLike | None = None) -> dict[str, Any]:
    """The ``coverage-opt/goal-poses@1`` object of poses (N_C, 5), with the
    ``conventions`` block and the camera model (default ``CameraModel()``).

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses ``(x, y, z, Q_X, Q_Y)``.
    frame : int, optional
        The frame the poses are for.
    solver : str, optional
        The solver (or goal method) that chose them.
    objective : float, optional
        Their objective.
    ids : iterable, optional
        One id per camera (default ``0 .. N_C - 1``).
    extra : dict, optional
        More top-level fields, added last (they may replace the ones above).
    camera : CameraModel, optional
        The camera model of the ``camera`` block.
    source_units : {"mm", "m"}
        The unit of the recording the poses were planned on (``source_units``; the
        poses themselves are in mm): what pose exports default to.
    source_to_world : array_like (4, 4), optional
        The recording's own coordinates (mm) to the world of the poses, a rigid
        transform (``source_to_world``; a depth recording's placement): pose exports
        write the poses in the recording's coordinates with it.

    Returns
    -------
    dict
        The goal-poses object, each camera with its position, rotation, quaternion and
        camera-to-world matrix.
    """
    if source_units not in SOURCE_UNITS:
        raise InvalidParameterError(f"source_units must be one of {SOURCE_UNITS}, got "
                                    f"{source_units!r}")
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
    out: dict[str, Any] = {"schema": POSES_SCHEMA, "conventions": dict(POSE_CONVENTIONS),
           "camera": camera_to_dict(camera), "source_units": source_units,
           **({} if source_to_world is None else
              {"source_to_world": check_rigid(source_to_world).tolist()}),
           "frame": frame, "solver": solver,
           "objective": objective, "cameras": cams}
    if extra:
        out.update(extra)
    return out


#: Largest |rotation| a pose file may hold (rad); any real tilt is far inside it.
_ROT_LIMIT = 2 * math.pi
_MAX_CAMERAS = 1000


def poses_from_dict(data: dict[str, Any],
                    path: str | os.PathLike[str] = "<poses>") -> np.ndarray:
    """Poses (N_C, 5) from a goal-poses object (position and rotation are used).

    Parameters
    ----------
    data : dict
        A parsed goal-poses object.
    path : str or Path
        How errors name the source.

    Returns
    -------
    numpy.ndarray
        The poses, shape ``(N_C, 5)`` (bounds not checked; :func:`load_poses` does).

    Raises
    ------
    InvalidFileError
        For a conventions block of other conventions, too few or too many cameras, a
        malformed camera, a rotation beyond 2 pi, a quaternion or matrix that
        contradicts the pose, or a malformed ``search`` block.
    """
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


def goal_search(data: dict[str, Any],
                path: str | os.PathLike[str] = "<poses>") -> dict[str, Any] | None:
    """The optional ``search`` block of a goal-poses object (how the goal was found),
    checked: an object whose ``method`` is ``local`` or ``global``; None if absent.

    Parameters
    ----------
    data : dict
        A parsed goal-poses object.
    path : str or Path
        How errors name the source.

    Returns
    -------
    dict or None
        The ``search`` block, or None when the object has none.
    """
    block = data.get("search")
    if block is None:
        return None
    if not isinstance(block, dict) or block.get("method") not in ("local", "global"):
        raise InvalidFileError(path, "field 'search' must be an object with 'method' "
                                     "'local' or 'global'")
    return block


#: Fields of one ``history`` entry of a goal file (:meth:`GoalIteration.to_dict`).
_HISTORY_KEYS = ("iteration", "objective", "motion_cost", "selection", "moved", "status",
                 "solve_time_s")


def goal_fields(data: dict[str, Any],
                path: str | os.PathLike[str] = "<goal>") -> dict[str, Any]:
    """The fields of a goal file besides its cameras, checked: what
    ``coverage-opt goal`` and :meth:`coverage_opt.goal.GoalResult.save` write.

    Parameters
    ----------
    data : dict
        A parsed goal-poses object.
    path : str or Path
        How errors name the source.

    Returns
    -------
    dict
        ``frame`` (int), ``solver`` (str), ``objective`` and ``objective_start``
        (float), ``converged`` and ``best_kept`` (bool), ``wall_time_s`` (float, 0.0
        when absent), ``start_poses`` (ndarray (N_C, 5)), ``history`` (list of dicts
        with the keys of a history entry) and ``search`` (dict or None).

    Raises
    ------
    InvalidFileError
        For a pose file that is not a goal file (no ``objective_start``, ``history``
        or ``start_poses``: :func:`load_poses` reads the poses of any pose file), or a
        field of the wrong type.
    """
    if "objective_start" not in data or "history" not in data:
        raise InvalidFileError(path, "not a goal file of 'coverage-opt goal' or "
                                     "GoalResult.save (no 'objective_start' or 'history'); "
                                     "load_poses reads the poses of any pose file")
    out: dict[str, Any] = {"frame": _int_field(data, "frame", path, minimum=0)}
    solver = _field(data, "solver", path)
    if not isinstance(solver, str):
        raise InvalidFileError(path, f"field 'solver' must be a string, got {_short(solver)}")
    out["solver"] = solver
    for key in ("objective", "objective_start"):
        value = _number_or_null(data, key, path)
        if value is None:
            raise InvalidFileError(path, f"field {key!r} must be a number, got null")
        out[key] = value
    for key in ("converged", "best_kept"):
        flag = _field(data, key, path)
        if not isinstance(flag, bool):
            raise InvalidFileError(path, f"field {key!r} must be true or false, got "
                                         f"{_short(flag)}")
        out[key] = flag
    wall = _number_or_null(data, "wall_time_s", path, required=False)
    out["wall_time_s"] = 0.0 if wall is None else wall
    n_c = len(data["cameras"]) if isinstance(data.get("cameras"), list) else None
    out["start_poses"] = _array(_field(data, "start_poses", path), "start_poses", path,
                                None if n_c is None else (n_c, 5))
    history = _field(data, "history", path)
    if not isinstance(history, list):
        raise InvalidFileError(path, "field 'history' must be a list of iterations")
    steps = []
    for i, h in enumerate(history):
        where = f"history[{i}]"
        if not isinstance(h, dict):
            raise InvalidFileError(path, f"field {where!r} must be an object")
        missing = [k for k in _HISTORY_KEYS if k not in h]
        if missing:
            raise InvalidFileError(path, f"field {where!r} lacks {missing}")
        step: dict[str, Any] = {"iteration": _int_field(h, "iteration", path, minimum=1),
                                "objective": _number_or_null(h, "objective", path),
                                "motion_cost": _number_or_null(h, "motion_cost", path),
                                "solve_time_s": _number_or_null(h, "solve_time_s", path)}
        for key in ("objective", "motion_cost", "solve_time_s"):
            if step[key] is None:
                raise InvalidFileError(path, f"field '{where}.{key}' must be a number")
        for key in ("selection", "moved"):
            v = h[key]
            if not isinstance(v, list) or not all(type(k) is int and k >= 0 for k in v):
                raise InvalidFileError(path, f"field '{where}.{key}' must be a list of "
                                             "integers >= 0")
            step[key] = list(v)
        if not isinstance(h["status"], str):
            raise InvalidFileError(path, f"field '{where}.status' must be a string")
        step["status"] = h["status"]
        steps.append(step)
    if "iterations" in data and data["iterations"] != len(steps):
        raise InvalidFileError(path, f"field 'iterations' is {_short(data['iterations'])} "
                                     f"but 'history' lists {len(steps)}")
    out["history"] = steps
    out["search"] = goal_search(data, path)
    return out


def _check_conventions(data: dict[str, Any], path: str | os.PathLike[str]) -> None:
    conv = data.get("conventions")
    if conv is None:
        return
    if not isinstance(conv, dict):
        raise InvalidFileError(path, "field 'conventions' must be an object")
    for key, want in POSE_CONVENTIONS.items():
        if key in conv and conv[key] != want:
            raise InvalidFileError(path, f"conventions.{key} is {conv[key]!r}; coverage-opt "
                                         f"reads pose files with {key} {want!r}")


def _check_pose_consistency(cam: dict[str, Any], i: int, pos: np.ndarray, rot: np.ndarray,
                            path: str | os.PathLike[str],
                            tol: float = POSE_FILE_ATOL) -> None:
    """A quaternion or matrix that a file gives must describe its angles and position."""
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


def source_units_field(data: dict[str, Any], path: str | os.PathLike[str]) -> str:
    """The ``source_units`` of a goal-poses or run object (``"mm"`` when absent).

    Parameters
    ----------
    data : dict
        The parsed file.
    path : str or Path
        How errors name the file.

    Returns
    -------
    str
        ``"mm"`` or ``"m"``.

    Raises
    ------
    InvalidFileError
        When the field holds anything else.
    """
    unit = data.get("source_units", "mm")
    if unit not in SOURCE_UNITS:
        raise InvalidFileError(path, f"field 'source_units' must be one of "
                                     f"{', '.join(SOURCE_UNITS)}, got {_short(unit)}")
    return str(unit)


def check_rigid(m: ArrayLike, path: str | os.PathLike[str] | None = None) -> np.ndarray:
    """A 4 x 4 rigid transform (rotation and translation), checked.

    Parameters
    ----------
    m : array_like (4, 4)
        The transform.
    path : str or Path, optional
        The file it came from: errors are then :class:`InvalidFileError` naming it.

    Returns
    -------
    numpy.ndarray (4, 4)
        ``m`` as floats.

    Raises
    ------
    InvalidParameterError
        (or :class:`InvalidFileError` with ``path``) when ``m`` is not finite, not 4 x
        4, not orthonormal with determinant 1, or its last row is not ``0 0 0 1``.
    """
    try:
        a = np.asarray(m, dtype=float)
    except (TypeError, ValueError):
        a = np.full(1, np.nan)
    r = a[:3, :3] if a.shape == (4, 4) else np.zeros((3, 3))
    ok = (a.shape == (4, 4) and bool(np.all(np.isfinite(a)))
          and np.allclose(r @ r.T, np.eye(3), atol=POSE_FILE_ATOL)
          and abs(np.linalg.det(r) - 1.0) <= POSE_FILE_ATOL
          and np.array_equal(a[3], [0.0, 0.0, 0.0, 1.0]))
    if not ok:
        msg = "source_to_world must be a 4 x 4 rigid transform (a rotation and a translation)"
        raise InvalidFileError(path, msg) if path is not None else InvalidParameterError(msg)
    return a


def save_poses(poses: ArrayLike, path: str | os.PathLike[str], **kw: Any) -> None:
    """Write poses (N_C, 5) as a ``coverage-opt/goal-poses@1`` file, atomically.

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The poses to write.
    path : str or Path
        The file to write.
    **kw
        Keywords of :func:`poses_to_dict` (``frame``, ``solver``, ``objective``,
        ``ids``, ``extra``, ``camera``, ``source_units``).

    See Also
    --------
    coverage_opt.goal.GoalResult.save : The goal file of ``coverage-opt goal``, with
        its objective, solver, history and search block, from a computed goal.
    """
    write_json(path, poses_to_dict(poses, **kw))


def load_poses(path: str | os.PathLike[str], bound: float = XY_BOUND) -> np.ndarray:
    """Read poses (N_C, 5) from a ``coverage-opt/goal-poses@1`` file, checking bounds.

    Parameters
    ----------
    path : str or Path
        The file to read.
    bound : float
        Cameras must lie within ``|x|, |y| <= bound`` (mm) and on the wall's footprint.

    Returns
    -------
    numpy.ndarray
        The poses, shape ``(N_C, 5)``.

    Raises
    ------
    InvalidFileError
        For a file that is not a valid goal-poses file or poses out of bounds.
    """
    poses = poses_from_dict(read_json(path, POSES_SCHEMA), path)
    try:
        return check_poses(poses, bound)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None

"""Scene files (``coverage-opt/scene@1``, ``.npz``): the arrays and a JSON header.

The :class:`~problems.scenes.base.Scene` type lives with the scenes; this module reads
and writes its file without knowing it: arrays by name, the wall and the header.
"""

from __future__ import annotations

import contextlib
import json
import os
import zipfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import (
    atomic_path,
    atomic_write,
    load_npz,
    remove_quietly,
    sibling_temp,
    write_error,
)
from coverage_opt.geometry import Wall
from coverage_opt.interrupts import deferred_signals
from coverage_opt.io.strict_json import loads_strict
from coverage_opt.validation import is_number

__all__ = ["SCENE_SCHEMA", "SCENE_ARRAYS", "write_scene_npz", "read_scene_npz",
           "stream_scene_npz"]

SCENE_SCHEMA = "coverage-opt/scene@1"
#: The arrays of a scene file, by member name.
SCENE_ARRAYS = ("points", "normals", "tool_tip", "tool_velocity", "tool_rotation",
                "wall_offset")


def write_scene_npz(path: str | os.PathLike[str], arrays: dict[str, np.ndarray],
                    meta: dict[str, Any]) -> None:
    """Write the arrays and the JSON header ``meta`` of a scene file, atomically.

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file; replaced only once it is whole.
    arrays : dict of str to ndarray
        Every member of :data:`SCENE_ARRAYS`.
    meta : dict
        The header (``schema``, ``name``, ``metadata``, ``wall``).
    """
    members: dict[str, Any] = {**arrays, "header": np.array(json.dumps(meta))}

    def _write(fh: IO[bytes]) -> None:
        np.savez_compressed(fh, **members)

    atomic_write(path, _write, binary=True)


def read_scene_npz(path: str | os.PathLike[str]
                   ) -> tuple[dict[str, np.ndarray], Wall, str, dict[str, Any]]:
    """Read a scene file: its arrays, wall, name and metadata, every field checked.

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file.

    Returns
    -------
    arrays : dict of str to ndarray
        The members of :data:`SCENE_ARRAYS`.
    wall : Wall
        The wall of the header (defaults for the fields it leaves out).
    name : str
        The scene's name (``"custom"`` when the header has none).
    metadata : dict
        The header's free metadata.

    Raises
    ------
    InvalidFileError
        On anything wrong, naming the file and the field.
    """
    path = Path(path)
    z = load_npz(path, SCENE_ARRAYS, optional=("header",), extra_ok=True)
    header: dict[str, Any] = {}
    if "header" in z:
        h = z["header"]
        if h.shape != () or h.dtype.kind != "U":
            raise InvalidFileError(path, "member 'header' must be a JSON text")
        header = loads_strict(str(h), f"{path} (header)")
    for k in SCENE_ARRAYS:
        if z[k].dtype.kind not in "fiu":
            raise InvalidFileError(path, f"member {k!r} must hold numbers, got dtype "
                                         f"{z[k].dtype}")
    if header.get("schema", SCENE_SCHEMA) != SCENE_SCHEMA:
        raise InvalidFileError(path, f"unknown schema {header.get('schema')!r}, "
                                     f"expected {SCENE_SCHEMA!r}")
    w = header.get("wall", {})
    meta = header.get("metadata", {})
    name = header.get("name", "custom")
    if not isinstance(w, dict):
        raise InvalidFileError(path, "header field 'wall' must be an object")
    if not isinstance(meta, dict):
        raise InvalidFileError(path, "header field 'metadata' must be an object")
    if not isinstance(name, str):
        raise InvalidFileError(path, "header field 'name' must be a string")
    bad = [k for k, v in w.items() if not is_number(v)]
    if bad:
        raise InvalidFileError(path, f"header field 'wall.{bad[0]}' must be a number")
    unknown = sorted(set(w) - {"radius", "center_z", "amplitude", "period", "bound"})
    if unknown:
        raise InvalidFileError(path, f"header field 'wall' has unknown key {unknown[0]!r}")
    wall = Wall(**{k: float(v) for k, v in w.items()})
    if not (wall.radius > wall.bound > 0 and wall.period > 0 and wall.amplitude >= 0
            and all(np.isfinite([wall.radius, wall.center_z, wall.amplitude, wall.period,
                                 wall.bound]))):
        raise InvalidFileError(path, "header field 'wall' must have radius > bound > 0, "
                                     "period > 0, amplitude >= 0, all finite")
    return {k: z[k] for k in SCENE_ARRAYS}, wall, name, meta


def stream_scene_npz(path: str | os.PathLike[str], shape: tuple[int, int], frames: Iterable[tuple[np.ndarray, np.ndarray]],
                     tail: Callable[[float], tuple[dict[str, np.ndarray], dict[str, Any]]]) -> Path:
    """Write a scene file frame by frame, in the memory of about one frame.

    The points go straight into the archive and the normals into a temporary file
    beside it that is appended at the end (zip members are written one after the
    other); the file at ``path`` appears only once it is whole.

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file.
    shape : tuple of int
        ``(F, N)``: frames and points per frame.
    frames : iterable of (ndarray, ndarray)
        The ``F`` frames' points and normals, each ``(N, 3)``.
    tail : callable
        Called once after the last frame with the bounding box diagonal of all points
        (mm); returns the other arrays (tool and wall members) and the header.

    Returns
    -------
    Path
        ``path``.
    """
    output = Path(path)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    full = (int(shape[0]), int(shape[1]), 3)
    with atomic_path(output, suffix=".npz") as tmp:
        tmp_normals: str | None = None
        try:
            with deferred_signals():  # no signal between creating it and its cleanup's reach
                fd, tmp_normals = sibling_temp(output, ".normals", folder=Path(tmp).parent)
            with _whole(zipfile.ZipFile, tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf, \
                    os.fdopen(fd, "wb") as nfh:
                with _whole(zf.open, "points.npy", "w", force_zip64=True) as fh:
                    _npy_header(fh, full)
                    for pts, nrm in frames:
                        p = np.ascontiguousarray(pts, dtype="<f8")
                        lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
                        fh.write(p.tobytes())
                        nfh.write(np.ascontiguousarray(nrm, dtype="<f8").tobytes())
                nfh.flush()
                with _whole(zf.open, "normals.npy", "w", force_zip64=True) as fh, \
                        open(tmp_normals, "rb") as src:
                    _npy_header(fh, full)
                    while chunk := src.read(1 << 24):
                        fh.write(chunk)
                arrays, header = tail(float(np.linalg.norm(hi - lo)))
                for name in ("tool_tip", "tool_velocity", "tool_rotation", "wall_offset"):
                    with _whole(zf.open, f"{name}.npy", "w") as fh:
                        np.lib.format.write_array(
                            fh, np.ascontiguousarray(arrays[name], dtype="<f8"))
                with _whole(zf.open, "header.npy", "w") as fh:
                    np.lib.format.write_array(fh, np.array(json.dumps(header)))
        except OSError as exc:  # disk full while streaming: name the output
            if exc.filename not in (None, tmp, tmp_normals):
                raise
            raise write_error(path, exc) from None
        finally:
            remove_quietly(tmp_normals)
    return output


@contextlib.contextmanager
def _whole(make: Callable[..., Any], *args: Any, **kwargs: Any) -> Iterator[Any]:
    """``make(*args, **kwargs)`` as a context: opened and closed with the signals held
    back.

    A zip member or archive whose open or close a signal cuts in half can be closed
    no more (``ValueError``, and a warning when it is collected); the data written in
    between stays interruptible.
    """
    with deferred_signals():
        obj = make(*args, **kwargs)
    try:
        yield obj
    finally:
        with deferred_signals():
            obj.close()


def _npy_header(fh: IO[bytes], shape: Iterable[int]) -> None:
    np.lib.format.write_array_header_2_0(
        fh, {"descr": "<f8", "fortran_order": False, "shape": tuple(int(s) for s in shape)})

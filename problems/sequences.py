"""Scenes from recorded sequences: one point-cloud file per frame, plus a tool track.

A recorded sequence (e.g. the clouds a stereo endoscope reconstructs, one file per
frame) becomes a :class:`~problems.scene.Scene` that every command takes with
``--scene``. Frame by frame:

1. **Order**: the files of a folder (those with a cloud extension, see
   :data:`problems.formats.CLOUD_EXTENSIONS`) or of a glob pattern, in natural name
   order (``f2.ply`` before ``f10.ply``); frame f is the f-th file.
2. **Units**: converted to mm; the unit is resolved on the first frame (see
   :func:`problems.formats.resolve_units`) and every frame is checked with it.
3. **Normals**: the file's own, or estimated on the frame's full cloud (PCA over the
   k nearest neighbours, oriented toward +Z) before resampling.
4. **Resampling** to a fixed N points a frame (``points``; default: the first frame's
   count): a frame with more points keeps a uniform random subset of N of them,
   without replacement, in file order; a frame with fewer keeps all its points and
   repeats ``N - n`` of them drawn uniformly with replacement; a frame with exactly N is
   kept as it is. Frame f draws from ``numpy.random.default_rng([seed, f])``, so the
   result does not depend on the order in which frames are processed, and the same
   seed gives the same bytes.

What the metrics mean then: in a recorded sequence, point j of frame f and point j of
frame f + 1 are in general not the same piece of tissue (the built-in scene keeps that
identity, a reconstruction does not). Every per-frame quantity (coverage objective,
VR, V, R, W scores, reconstructed points) is a sum over that frame's N points, i.e.
an estimate of the same quantity over the frame's surface as sampled by the
reconstruction (dense regions weigh more); a repeated point counts once per copy
(the solvers' presolve merges identical points and adds their weights). Per-point
series across frames (which point was covered when) have no meaning for such a scene.

Tool track: a CSV file with a header naming ``frame, x, y, z`` (the tool tip, in the
clouds' unit) and optionally ``rot_x, rot_y`` (tool rotation about X and Y, radians);
one row per frame, frames ``0 .. F-1`` each exactly once (any order). The velocity is
the forward difference of the tip (mm per frame; the last frame repeats the one
before). Without a track the tool tip of each frame is its cloud's centroid, with zero
velocity and rotation (the weights then favour the middle of the scene).

The wall is the default one with breathing offset 0 in every frame: the recording
already holds the tissue's motion, and nothing in it says how the wall moved.

Large sequences stream: with ``output`` the scene file is written frame by frame
(the points go straight into the archive, the normals into a temporary file beside
it that is appended at the end), so memory stays about one frame's worth whatever
the number of frames. Commands that then read the scene load it whole.
"""

from __future__ import annotations

import glob
import json
import os
import re
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.files import atomic_path
from coverage_opt.geometry import Wall
from problems.formats import CLOUD_EXTENSIONS, is_number, read_cloud, resolve_units
from problems.normals import MIN_POINTS, estimate_normals

__all__ = ["scene_from_clouds", "sequence_files", "read_tool_track", "resample",
           "iter_frames", "natural_key"]

RECORDED_SCENE = "recorded"


def natural_key(name: str):
    """Sort key that orders the digit runs of a name by value (``f2`` before ``f10``)."""
    return [(0, int(t), t) if t.isdecimal() else (1, 0, t.lower())
            for t in re.split(r"(\d+)", name) if t]


def sequence_files(clouds) -> list[Path]:
    """The cloud files of a folder or a glob pattern, in natural name order.

    Parameters
    ----------
    clouds : str, path-like, or a list of paths
        A folder (its files with a cloud extension; others are ignored), a glob pattern
        (``"rec/frame_*.ply"``), or an explicit list (kept in the order given).

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> for n in ("f10.ply", "f2.ply", "f1.ply", "notes.md"):
    ...     _ = open(os.path.join(d, n), "w").write("")
    >>> [p.name for p in sequence_files(d)]
    ['f1.ply', 'f2.ply', 'f10.ply']
    """
    if isinstance(clouds, (list, tuple)):
        files = [Path(p) for p in clouds]
        where = "the list of files"
    else:
        text = os.fspath(clouds)
        p = Path(text)
        if p.is_dir():
            files = [f for f in p.iterdir()
                     if f.suffix.lower() in CLOUD_EXTENSIONS and not f.name.startswith(".")]
            where = text
        elif glob.has_magic(text):
            files = [Path(f) for f in glob.glob(text)]
            where = text
        elif p.exists():
            files = [p]
            where = text
        else:
            raise InvalidFileError(text, "no such folder, file or matching files")
        files = sorted((f for f in files if not f.is_dir()), key=lambda f: natural_key(f.name))
    if not files:
        raise InvalidFileError(where, "no point-cloud files (extensions "
                                      f"{', '.join(CLOUD_EXTENSIONS)})")
    return files


def read_tool_track(path, n_frames: int, factor: float = 1.0):
    """Tool tip (F, 3) in mm, velocity (F, 3) and rotation (F, 2) from a track CSV.

    Parameters
    ----------
    path : path-like
        CSV with header ``frame, x, y, z[, rot_x, rot_y]`` (comma, semicolon or
        whitespace separated; ``#`` comments and blank lines ignored).
    n_frames : int
        Frames of the sequence: the track needs each of ``0 .. n_frames - 1`` once.
    factor : float
        Unit factor of x, y, z to mm (the clouds').
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InvalidFileError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidFileError(path, f"cannot be read ({exc})") from None
    rows = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    rows = [(i, ln) for i, ln in rows if ln and not ln.startswith("#")]
    if not rows:
        raise InvalidFileError(path, "empty tool track (expected a header frame,x,y,z)")
    first = rows[0][1]
    delim = "," if "," in first else (";" if ";" in first else None)

    def split(line):
        return [c.strip() for c in line.split(delim)] if delim else line.split()

    names = [c.strip("\"'").lower() for c in split(first)]
    need = ["frame", "x", "y", "z"]
    missing = [n for n in need if n not in names]
    if missing:
        raise InvalidFileError(path, f"the tool track's header lacks {', '.join(missing)} "
                                     f"(expected frame, x, y, z[, rot_x, rot_y]; got "
                                     f"{', '.join(names)})")
    rot = [n for n in ("rot_x", "rot_y") if n in names]
    if len(rot) == 1:
        raise InvalidFileError(path, "the tool track has only one of rot_x, rot_y")
    cols = [names.index(n) for n in need + rot]
    tip = np.full((n_frames, 3), np.nan)
    rotation = np.zeros((n_frames, 2))
    seen = np.zeros(n_frames, dtype=bool)
    for lineno, line in rows[1:]:
        t = split(line)
        if len(t) != len(names):
            raise InvalidFileError(path, f"line {lineno}: expected {len(names)} columns, "
                                         f"got {len(t)}")
        vals = [t[c] for c in cols]
        if not re.fullmatch(r"[0-9]+", vals[0]):
            raise InvalidFileError(path, f"line {lineno}: frame {vals[0]!r} is not a "
                                         "non-negative integer")
        for v in vals[1:]:
            if not is_number(v):
                raise InvalidFileError(path, f"line {lineno}: {v!r} is not a number")
        f = int(vals[0])
        if f >= n_frames:
            raise InvalidFileError(path, f"line {lineno}: frame {f} is out of range: the "
                                         f"sequence has frames 0 to {n_frames - 1}")
        if seen[f]:
            raise InvalidFileError(path, f"line {lineno}: frame {f} appears twice")
        seen[f] = True
        nums = np.array([float(v) for v in vals[1:]])
        if not np.all(np.isfinite(nums)):
            raise InvalidFileError(path, f"line {lineno}: NaN or infinite value")
        tip[f] = nums[:3] * factor
        if rot:
            rotation[f] = nums[3:5]
    if not seen.all():
        absent = np.flatnonzero(~seen)
        raise InvalidFileError(path, f"the tool track has no row for frame {int(absent[0])} "
                                     f"({absent.size} of {n_frames} frames missing)")
    return tip, _velocity(tip), rotation


def _velocity(tip):
    if tip.shape[0] == 1:
        return np.zeros_like(tip)
    vel = np.diff(tip, axis=0)
    return np.vstack([vel, vel[-1:]])


def resample(n: int, n_points: int, seed: int, frame: int) -> np.ndarray:
    """Indices of a frame's ``n`` points that make its ``n_points`` (module docstring).

    Examples
    --------
    >>> resample(5, 5, 0, 0).tolist()
    [0, 1, 2, 3, 4]
    >>> idx = resample(3, 5, 0, 0)
    >>> idx[:3].tolist(), len(idx)
    ([0, 1, 2], 5)
    >>> bool(np.all(np.diff(resample(100, 10, 0, 7)) > 0))
    True
    """
    if n == n_points:
        return np.arange(n)
    rng = np.random.default_rng([int(seed), int(frame)])
    if n > n_points:
        return np.sort(rng.choice(n, n_points, replace=False))
    return np.concatenate([np.arange(n), np.sort(rng.integers(0, n, n_points - n))])


def _check_int(value, name, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def iter_frames(files, *, n_points: int | None = None, units: str | None = None,
                seed: int = 0, k: int = 16, camera=None) -> Iterator[dict]:
    """Yield each frame of a sequence, read, converted, with normals and resampled.

    Each item: ``points`` and ``normals`` (N, 3) in mm, ``count`` (the file's point
    count), ``normals_given`` (bool), ``unit`` and ``file``. ``n_points`` None: the
    first frame's count.
    """
    unit = factor = None
    for f, path in enumerate(files):
        points, normals = read_cloud(path)
        if unit is None:
            unit, factor = resolve_units(path, points, units, camera)
            n_points = points.shape[0] if n_points is None else n_points
        elif units is None:  # the default checks every frame against mm
            resolve_units(path, points, None, camera)
        points = points * factor if factor != 1.0 else points
        given = normals is not None
        if not given:
            normals = estimate_normals(points, k=k)
        idx = resample(points.shape[0], n_points, seed, f)
        yield {"points": points[idx], "normals": normals[idx], "count": points.shape[0],
               "normals_given": given, "unit": unit, "file": str(path)}


def scene_from_clouds(clouds, *, tool_track=None, units: str | None = None,
                      points: int | None = None, seed: int = 0, k: int = 16, camera=None,
                      wall: Wall | None = None, output=None,
                      progress: Callable[[int, int], None] | None = None):
    """A scene from a recorded sequence of point clouds (module docstring).

    Parameters
    ----------
    clouds : str, path-like or list
        A folder, a glob pattern or a list of cloud files (see :func:`sequence_files`).
    tool_track : path-like, optional
        Tool track CSV ``frame, x, y, z[, rot_x, rot_y]``; default: each frame's centroid.
    units : {None, "mm", "m", "auto"}
        The clouds' unit (see :func:`problems.formats.resolve_units`).
    points : int, optional
        Points per frame N (>= 3); default: the first frame's count.
    seed : int
        Seed of the resampling.
    k : int
        Neighbourhood size of the normal estimate.
    camera : CameraModel, optional
        Camera model of the unit check.
    wall : Wall, optional
        Default ``Wall()``; its breathing offset is 0 in every frame.
    output : path-like, optional
        Write the scene ``.npz`` there frame by frame (memory of about one frame)
        instead of building it in memory; the file is complete only on success.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.

    Returns
    -------
    Scene, or the output Path when ``output`` is given.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> g = np.mgrid[-60:61:20, -60:61:20].reshape(2, -1).T
    >>> for f in range(3):
    ...     z = 30 + 5 * f + 0.01 * (g ** 2).sum(axis=1)
    ...     np.save(os.path.join(d, f"frame{f}.npy"), np.column_stack([g, z]))
    >>> s = scene_from_clouds(d, points=40, seed=1)
    >>> s.points.shape, s.name, s.metadata["units"]
    ((3, 40, 3), 'recorded', 'mm')
    """
    from problems.scene import SCENE_SCHEMA, Scene

    files = sequence_files(clouds)
    if output is not None:  # a scene written into the folder of its clouds is no frame
        files = [f for f in files if f.resolve() != Path(output).resolve()] or files
    seed = _check_int(seed, "seed", 0)
    if points is not None:
        points = _check_int(points, "points", MIN_POINTS)
    if units not in (None, "mm", "m", "auto"):
        raise InvalidParameterError(f"units must be mm, m or auto, got {units!r}")
    wall = Wall() if wall is None else wall
    n_f = len(files)
    frames = iter_frames(files, n_points=points, units=units, seed=seed, k=k, camera=camera)
    first = next(frames)
    n_p = first["points"].shape[0]
    factor = {"mm": 1.0, "m": 1000.0}[first["unit"]]
    if tool_track is not None:
        tip, vel, rot = read_tool_track(tool_track, n_f, factor)
    else:
        tip = vel = rot = None
    meta = {"source": "recorded sequence", "files": [str(f) for f in files],
            "units": first["unit"], "points": n_p, "seed": seed, "k": k,
            "tool_track": None if tool_track is None else str(tool_track),
            "resampling": "uniform subset without replacement above N, all points plus "
                          "repeats drawn with replacement below N; rng([seed, frame])",
            "point_identity": False}
    counts = []
    given = []
    centroids = []

    def frames_all():
        yield first
        yield from frames

    def note(fr, done):
        counts.append(fr["count"])
        given.append(fr["normals_given"])
        centroids.append(fr["points"].mean(axis=0))
        if progress is not None:
            progress(done, n_f)

    def finish_meta():
        meta["counts"] = counts
        meta["normals"] = ("given" if all(given) else "estimated" if not any(given)
                           else f"given in {sum(given)} frames, estimated in the others")

    if output is None:
        pts = np.empty((n_f, n_p, 3))
        nrm = np.empty((n_f, n_p, 3))
        for f, fr in enumerate(frames_all()):
            pts[f], nrm[f] = fr["points"], fr["normals"]
            note(fr, f + 1)
        finish_meta()
        if tip is None:
            tip, vel, rot = np.array(centroids), np.zeros((n_f, 3)), np.zeros((n_f, 2))
        return Scene(pts, nrm, tip, vel, rot, np.zeros(n_f), wall, name=RECORDED_SCENE,
                     metadata=meta)

    output = Path(output)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    shape = (n_f, n_p, 3)
    with atomic_path(output, suffix=".npz") as tmp:
        # the normals wait in a file of their own beside the output (zip entries are
        # written one after the other)
        fd, tmp_normals = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".normals",
                                           dir=Path(tmp).parent)
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf, \
                    os.fdopen(fd, "wb") as nfh:
                with zf.open("points.npy", "w", force_zip64=True) as fh:
                    _npy_header(fh, shape)
                    for f, fr in enumerate(frames_all()):
                        p = np.ascontiguousarray(fr["points"], dtype="<f8")
                        lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
                        fh.write(p.tobytes())
                        nfh.write(np.ascontiguousarray(fr["normals"], dtype="<f8").tobytes())
                        note(fr, f + 1)
                nfh.flush()
                with zf.open("normals.npy", "w", force_zip64=True) as fh, \
                        open(tmp_normals, "rb") as src:
                    _npy_header(fh, shape)
                    while chunk := src.read(1 << 24):
                        fh.write(chunk)
                finish_meta()
                if tip is None:
                    tip, vel, rot = np.array(centroids), np.zeros((n_f, 3)), np.zeros((n_f, 2))
                for name, arr in (("tool_tip", tip), ("tool_velocity", vel),
                                  ("tool_rotation", rot), ("wall_offset", np.zeros(n_f))):
                    with zf.open(f"{name}.npy", "w") as fh:
                        np.lib.format.write_array(fh, np.ascontiguousarray(arr, dtype="<f8"))
                meta["d_m"] = float(np.linalg.norm(hi - lo))
                header = {"schema": SCENE_SCHEMA, "name": RECORDED_SCENE, "metadata": meta,
                          "wall": {"radius": wall.radius, "center_z": wall.center_z,
                                   "amplitude": wall.amplitude, "period": wall.period,
                                   "bound": wall.bound}}
                with zf.open("header.npy", "w") as fh:
                    np.lib.format.write_array(fh, np.array(json.dumps(header)))
        finally:
            os.unlink(tmp_normals)
    return output


def _npy_header(fh, shape) -> None:
    np.lib.format.write_array_header_2_0(
        fh, {"descr": "<f8", "fortran_order": False, "shape": tuple(int(s) for s in shape)})

"""Scenes from recorded sequences: one point-cloud file per frame, plus a tool track.

A recorded sequence (e.g. the clouds a stereo endoscope reconstructs, one file per
frame) becomes a :class:`~problems.scenes.Scene` that every command takes with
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
clouds' unit unless ``tool_track_units`` names its own) and optionally ``rot_x,
rot_y`` (tool rotation about X and Y, radians); one row per frame, frames
``0 .. F-1`` each exactly once (any order). The velocity is
the forward difference of the tip (mm per frame; the last frame repeats the one
before). Without a track the tool tip of each frame is its cloud's centroid, with zero
velocity and rotation (the weights then favour the middle of the scene). A track
read in the clouds' unit whose tip lands, in some frame, farther from that frame's
cloud than the cloud's bounding-box diagonal is refused: the track is then most likely
in another unit (pass ``tool_track_units``); a track in its own, named unit may lie up
to ten diagonals away (:data:`problems.clouds.EXPLICIT_TIP_RANGE`). The scene's
metadata records the track's unit (``tool_track_units``) beside the clouds'
(``units``), and goal and run files planned on the scene carry the clouds' unit as
``source_units``.

The wall is the default one with breathing offset 0 in every frame: the recording
already holds the tissue's motion, and nothing in it says how the wall moved.

Large sequences stream: with ``output`` the scene file is written frame by frame
(the points go straight into the archive, the normals into a temporary file beside
it that is appended at the end), so memory stays about one frame's worth whatever
the number of frames. Commands that then read the scene load it whole.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, Wall
from coverage_opt.io.scenes import SCENE_SCHEMA, stream_scene_npz
from coverage_opt.tolerance import ZERO_LENGTH
from coverage_opt.validation import check_choice, check_int
from problems.clouds import check_tip_near_cloud
from problems.formats import UNITS, read_cloud, read_tool_track, resolve_units, sequence_files
from problems.normals import MIN_POINTS, estimate_normals

if TYPE_CHECKING:
    from problems.formats import DroppedPoints
    from problems.scenes import Scene

__all__ = ["scene_from_clouds", "resample", "iter_frames", "check_frame_motion", "check_tool_motion",
           "MAX_EXTENT_RATIO"]

RECORDED_SCENE = "recorded"


#: Most an extent may change between two frames of a recording (the tissue breathes by
#: a fraction of its size; mm among m is a factor 1000).
MAX_EXTENT_RATIO = 10.0


def resample(n: int, n_points: int, seed: int, frame: int) -> np.ndarray:
    """Indices of a frame's ``n`` points that make its ``n_points`` (module docstring).

    Parameters
    ----------
    n : int
        The number of points the frame's file holds.
    n_points : int
        The number of points every frame of the scene gets (N).
    seed : int
        Seed of the resampling.
    frame : int
        The frame index; with ``seed`` it seeds the frame's own generator.

    Returns
    -------
    numpy.ndarray
        ``n_points`` indices into the frame's points: all of them when ``n ==
        n_points``, a sorted subset without replacement when ``n > n_points``, else all
        ``n`` followed by ``n_points - n`` sorted repeats drawn with replacement.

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


def iter_frames(files: Iterable[Any], *, n_points: int | None = None,
                units: str | None = None, seed: int = 0, k: int = 16,
                camera: CameraModel | None = None, strict: bool = False,
                report: Callable[[DroppedPoints], object] | None = None,
                read: Callable[[Any], tuple[np.ndarray, np.ndarray | None]] | None = None
                ) -> Iterator[dict]:
    """Yield each frame of a sequence, read, converted, with normals and resampled.

    Each item: ``points`` and ``normals`` (N, 3) in mm, ``count`` (the file's point
    count, after dropping), ``dropped`` (the points dropped for NaN or infinite values),
    ``normals_given`` (bool), ``unit`` and ``file``. ``n_points`` None: the first
    frame's count.

    Parameters
    ----------
    files : iterable of path-like
        The frames' cloud files, in frame order (see :func:`sequence_files`).
    n_points : int, optional
        Points per frame N after resampling; default: the first frame's count.
    units : {None, "mm", "m", "auto"}
        The clouds' unit, resolved on the first frame (see
        :func:`problems.formats.resolve_units`); with None every frame is checked
        against mm.
    seed : int
        Seed of the resampling (:func:`resample`).
    k : int
        Neighbourhood size of the normal estimate of a file without normals.
    camera : CameraModel, optional
        Camera model of the unit check.
    strict : bool
        Refuse a point with a NaN or infinite value instead of dropping it (see
        :func:`problems.formats.load_cloud`).
    report : callable, optional
        Called with a :class:`~problems.formats.DroppedPoints` for each file that had
        points dropped.
    read : callable, optional
        Reads one item of ``files`` as ``(points, normals or None)`` in the frame's
        own unit (default :func:`problems.formats.read_cloud`, a cloud file); other
        loaders (e.g. :func:`problems.depth.scene_from_depth`'s back-projection) pass
        their frames through the same conversion, normals and resampling
        (``strict`` and ``report`` then do not apply: such a loader drops and counts
        what it cannot use itself).

    Yields
    ------
    dict
        One frame, with the keys listed above.
    """
    unit: str | None = None
    factor = 1.0
    n_out = 0  # the points per frame, set on the first frame
    last: tuple[np.ndarray, float] | None = None  # the previous frame's centroid, extent
    for f, path in enumerate(files):
        drops: list[DroppedPoints] = []
        if read is None:
            points, normals = read_cloud(path, strict=strict, report=drops.append)
        else:
            points, normals = read(path)
        if drops and report is not None:
            report(drops[0])
        if unit is None:
            unit, factor = resolve_units(path, points, units, camera)
            n_out = points.shape[0] if n_points is None else n_points
        elif units is None:  # the default checks every frame against mm
            resolve_units(path, points, None, camera)
        elif units == "auto":  # every frame in the unit of the first
            own, _ = _frame_unit(path, f, points, camera)
            if own != unit:
                raise InvalidFileError(path, f"frame {f}: its extent fits {own}, but the "
                                             f"sequence is in {unit} (resolved on frame 0); "
                                             "one frame in another unit is a glitch of the "
                                             "recording: convert or remove it")
        points = points * factor if factor != 1.0 else points
        last = check_frame_motion(path, f, points, last)
        given = normals is not None
        if normals is None:
            normals = estimate_normals(points, k=k)
        idx = resample(points.shape[0], n_out, seed, f)
        yield {"points": points[idx], "normals": normals[idx], "count": points.shape[0],
               "normals_given": given, "unit": unit, "file": str(path),
               "dropped": drops[0].dropped if drops else 0}


def _frame_unit(path, f: int, points: np.ndarray, camera) -> tuple[str, float]:
    """The unit ``"auto"`` finds for frame ``f``; its error names the frame."""
    try:
        return resolve_units(path, points, "auto", camera)
    except InvalidFileError as exc:
        raise InvalidFileError(path, f"frame {f}: {exc.problem}") from None


def check_frame_motion(path: str | os.PathLike[str], f: int, points: np.ndarray,
                       last: tuple[np.ndarray, float] | None) -> tuple[np.ndarray, float]:
    """Refuse a frame whose cloud jumps or changes size beyond what tissue motion allows.

    Between two frames the tissue breathes and deforms by a fraction of its size; a
    cloud whose centroid moves by more than the larger of the two bounding-box
    diagonals, or whose diagonal changes more than :data:`MAX_EXTENT_RATIO` fold, is a
    glitch of the recording (a frame displaced by a kilometre, a frame in another
    unit read with ``units='mm'``), never motion.

    Parameters
    ----------
    path : path-like
        The frame's file, named in the error.
    f : int
        The frame's number.
    points : ndarray (N, 3)
        The frame's points (mm).
    last : tuple of (ndarray, float) or None
        The previous frame's centroid and diagonal (None for the first frame).

    Returns
    -------
    tuple of (ndarray, float)
        This frame's centroid and diagonal, for the next call.

    Raises
    ------
    InvalidFileError
        Naming the file and the frame.
    """
    centroid = points.mean(axis=0)
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if last is not None:
        c0, d0 = last
        jump = float(np.linalg.norm(centroid - c0))
        if jump > max(d0, diag):
            raise InvalidFileError(path, f"frame {f}: the cloud's centre moved {jump:.3g} mm "
                                         f"from frame {f - 1}, more than the cloud's extent "
                                         f"({max(d0, diag):.3g} mm): a displaced frame (a "
                                         "glitch of the recording), not tissue motion")
        ratio = max(diag, d0) / max(min(diag, d0), ZERO_LENGTH)
        if ratio > MAX_EXTENT_RATIO:
            raise InvalidFileError(path, f"frame {f}: the cloud's extent is {diag:.3g} mm, "
                                         f"frame {f - 1}'s {d0:.3g} mm ({ratio:.3g} times "
                                         "apart): a frame in another unit or a glitch of the "
                                         "recording, not tissue motion")
    return centroid, diag


def check_tool_motion(track_path: str | os.PathLike[str], f: int, tip: np.ndarray,
                      extent: float) -> None:
    """Refuse a tool tip that jumps from frame ``f - 1`` to ``f`` by more than ``extent``.

    Parameters
    ----------
    track_path : path-like
        The tool track, named in the error.
    f : int
        The frame (>= 1).
    tip : ndarray (F, 3)
        The track's tips (mm).
    extent : float
        The larger bounding-box diagonal of frames ``f - 1`` and ``f`` (mm).

    Raises
    ------
    InvalidFileError
        Naming the track and the frame.
    """
    jump = float(np.linalg.norm(tip[f] - tip[f - 1]))
    if jump > extent:
        raise InvalidFileError(track_path, f"frame {f}: the tool tip moved {jump:.3g} mm from "
                                           f"frame {f - 1}, more than the scene's extent "
                                           f"({extent:.3g} mm): a glitch of the track")


def scene_from_clouds(clouds: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], *,
                      tool_track: str | os.PathLike[str] | None = None,
                      units: str | None = None, tool_track_units: str | None = None,
                      points: int | None = None, seed: int = 0,
                      k: int = 16, camera: CameraModel | None = None,
                      wall: Wall | None = None, output: str | os.PathLike[str] | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      strict: bool = False,
                      report: Callable[[DroppedPoints], object] | None = None,
                      read: Callable[[Any], tuple[np.ndarray, np.ndarray | None]] | None = None,
                      metadata: dict[str, Any] | None = None) -> Scene | Path:
    """A scene from a recorded sequence of point clouds (module docstring).

    Parameters
    ----------
    clouds : str, path-like or list
        A folder, a glob pattern or a list of cloud files (see :func:`sequence_files`).
    tool_track : path-like, optional
        Tool track CSV ``frame, x, y, z[, rot_x, rot_y]``; default: each frame's centroid.
    units : {"mm", "m", "auto", None}
        The clouds' unit (as in :func:`problems.formats.load_cloud`, see
        :func:`problems.formats.resolve_units`): ``"mm"`` or ``"m"`` as given,
        ``"auto"`` whichever fits the camera model (resolved on the first frame),
        None (the default): mm, every frame's extent checked against the camera model.
    tool_track_units : {None, "mm", "m"}
        The unit of the tool track's x, y, z. None (the default): the clouds' unit;
        then a track whose tip lands farther from a frame's cloud than the cloud's
        bounding-box diagonal is refused with an
        :class:`~coverage_opt.errors.InvalidParameterError` asking for
        ``tool_track_units``. ``"mm"`` or ``"m"``: the track's own unit; a tip then
        farther than ten times that diagonal is refused, the message naming both units.
        The scene's metadata records it (``tool_track_units``).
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
    strict : bool
        Refuse a point with a NaN or infinite value instead of dropping it (see
        :func:`problems.formats.load_cloud`); the scene's metadata ``dropped`` holds
        the number of points dropped over all frames.
    report : callable, optional
        Called with a :class:`~problems.formats.DroppedPoints` for each file that had
        points dropped.
    read : callable, optional
        A frame loader (see :func:`iter_frames`); then ``clouds`` is the list of its
        frames, in order, each named in errors and in the metadata by ``str()``.
    metadata : dict, optional
        Entries added to (or replacing) the scene's metadata; a loader's own per-frame
        count of what it dropped (``dropped_per_frame``) is added into ``dropped``.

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
    from problems.scenes import Scene

    files = sequence_files(clouds) if read is None else list(clouds)  # type: ignore[arg-type]
    if output is not None:  # a scene written into the folder of its clouds is no frame
        out = os.path.realpath(output)  # never raises on a symbolic-link loop
        files = [f for f in files if os.path.realpath(f) != out] or files
    check_int(seed, "seed", min=0)
    seed = int(seed)
    if points is not None:
        points = check_int(points, "points", min=MIN_POINTS)
    check_choice(units, "units", (None, "mm", "m", "auto"))
    check_choice(tool_track_units, "tool_track_units", (None, *UNITS))
    if tool_track_units is not None and tool_track is None:
        raise InvalidParameterError("tool_track_units goes with tool_track")
    wall = Wall() if wall is None else wall
    n_f = len(files)
    frames = iter_frames(files, n_points=points, units=units, seed=seed, k=k, camera=camera,
                         strict=strict, report=report, read=read)
    first = next(frames)
    n_p = first["points"].shape[0]
    factor = UNITS[first["unit"] if tool_track_units is None else tool_track_units]
    # tip, velocity and rotation of the track; None: each frame's centroid, at rest
    track = None if tool_track is None else read_tool_track(tool_track, n_f, factor)
    meta = {"source": "recorded sequence", "files": [str(f) for f in files],
            "units": first["unit"], "points": n_p, "seed": seed, "k": k,
            "tool_track": None if tool_track is None else str(tool_track),
            # the track's own unit: the clouds' unless tool_track_units names another
            "tool_track_units": None if tool_track is None else (
                first["unit"] if tool_track_units is None else tool_track_units),
            "resampling": "uniform subset without replacement above N, all points plus "
                          "repeats drawn with replacement below N; rng([seed, frame])",
            "point_identity": False, **(metadata or {})}
    counts = []
    dropped = []
    given = []
    centroids = []
    diags: list[float] = []

    def frames_all() -> Iterator[dict]:
        """Every frame: the first one (already read), then the others."""
        yield first
        yield from frames

    def note(fr: dict, done: int) -> None:
        """Record a frame's count, normals and centroid, and report progress.

        Parameters
        ----------
        fr : dict
            The frame, as :func:`iter_frames` yields it.
        done : int
            Frames processed so far, this one included.
        """
        diags.append(float(np.linalg.norm(fr["points"].max(axis=0)
                                          - fr["points"].min(axis=0))))
        if track is not None and tool_track is not None and done > 1:
            check_tool_motion(tool_track, done - 1, track[0], max(diags[-2:]))
        if track is not None:
            check_tip_near_cloud(track[0][done - 1], fr["points"], fr["unit"],
                                 what=f"{tool_track}: frame {done - 1} of the tool track",
                                 param="tool_track_units", camera=camera,
                                 tip_unit=tool_track_units)
        counts.append(fr["count"])
        dropped.append(fr["dropped"])
        given.append(fr["normals_given"])
        centroids.append(fr["points"].mean(axis=0))
        if progress is not None:
            progress(done, n_f)

    def finish_meta() -> None:
        """Add the per-frame point counts, the points dropped and where the normals came
        from to ``meta``."""
        meta["counts"] = counts
        own = meta.get("dropped_per_frame")  # a loader's own count (e.g. depth pixels)
        meta["dropped"] = int(sum(dropped) + (sum(own) if isinstance(own, list) else 0))
        meta["normals"] = ("given" if all(given) else "estimated" if not any(given)
                           else f"given in {sum(given)} frames, estimated in the others")

    if output is None:
        pts = np.empty((n_f, n_p, 3))
        nrm = np.empty((n_f, n_p, 3))
        for f, fr in enumerate(frames_all()):
            pts[f], nrm[f] = fr["points"], fr["normals"]
            note(fr, f + 1)
        finish_meta()
        tip, vel, rot = ((np.array(centroids), np.zeros((n_f, 3)), np.zeros((n_f, 2)))
                         if track is None else track)
        return Scene(pts, nrm, tip, vel, rot, np.zeros(n_f), wall, name=RECORDED_SCENE,
                     metadata=meta)

    def tail(d_m: float) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The tool and wall arrays and the header, written after the frames.

        Parameters
        ----------
        d_m : float
            Diagonal of the bounding box over all frames (mm), as streamed.

        Returns
        -------
        arrays : dict
            ``tool_tip``, ``tool_velocity``, ``tool_rotation`` and ``wall_offset``.
        header : dict
            The scene file's JSON header (schema, name, metadata, wall).
        """
        finish_meta()
        t_tip, t_vel, t_rot = ((np.array(centroids), np.zeros((n_f, 3)), np.zeros((n_f, 2)))
                               if track is None else track)
        meta["d_m"] = d_m
        header = {"schema": SCENE_SCHEMA, "name": RECORDED_SCENE, "metadata": meta,
                  "wall": {"radius": wall.radius, "center_z": wall.center_z,
                           "amplitude": wall.amplitude, "period": wall.period,
                           "bound": wall.bound}}
        return {"tool_tip": t_tip, "tool_velocity": t_vel, "tool_rotation": t_rot,
                "wall_offset": np.zeros(n_f)}, header

    def streamed() -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Each frame's points and normals, recording the frame once it is written."""
        for f, fr in enumerate(frames_all()):
            yield fr["points"], fr["normals"]
            note(fr, f + 1)

    return stream_scene_npz(output, (n_f, n_p), streamed(), tail)

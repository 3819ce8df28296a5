"""A scene from a depth recording: back-projected frames through the sequence pipeline.

:func:`scene_from_depth` reads a :class:`~problems.depth.layouts.DepthRecording`
(:func:`~problems.depth.layouts.open_recording`), turns each frame into points in the
planner's world frame, in the recording's unit, and hands them to
:func:`problems.sequences.scene_from_clouds` (``read=``), which converts to mm,
estimates the normals (PCA, oriented toward +Z), resamples every frame to N points
with its own seeded generator, takes the tool track or the centroids, and streams the
scene file. Per frame:

1. **Read** the depth (or pointmap) file; check its size against the intrinsics'
   (and the first frame's), and the colour frame's and mask's against it.
2. **Drop** the pixels without a measurement (zero, negative, NaN, infinite) and the
   masked ones; the counts are recorded in the metadata per frame
   (``dropped_per_frame``, ``masked_per_frame``), and ``dropped`` holds the total.
3. **Subsample pixels** with a step s (``pixel_step``; default the smallest s that
   leaves at most :data:`MAX_PIXELS` pixels, every s-th pixel of every s-th row):
   the normal estimate costs about 14 s on the 1.3 million points of one 1280 x 1024
   frame, 0.7 s on 52 000 (step 5). Resampling to N follows.
4. **Back-project** (pinhole, :func:`~problems.depth.images.back_project`; a pointmap
   is already X, Y, Z) into the camera's optical frame (x right, y down, z forward).
5. **Place** in the planner's world (Z up out of the patient, cameras above):
   ``p = T_f @ p_cam`` with, for frame f of camera-to-world pose ``P_f``,

   ``T_f = D @ inv(P_0) @ P_f``, where ``D`` is the default endoscope:
   ``world = (x, -y, h - z)``, an endoscope above the world origin looking straight
   down (its x along world X, its image rows along -Y), at the height h that puts the
   first frame's median depth at z = :data:`TISSUE_Z` (70 mm, the middle of the
   tissue's usual [0, 140] mm). Poses thus move every frame relative to the first;
   without poses ``P_f = I``. ``world`` (a 4 x 4 in mm) replaces ``D @ inv(P_0)``
   when the poses' world frame is already the planner's. The scene's metadata
   records ``T_0`` (frame 0's optical frame to the world, mm) as
   ``endoscope_to_world``, and ``D @ inv(P_0)`` (the recording's own coordinates, its
   poses' world or, without poses, frame 0's optical frame, to the planner's world,
   mm) as ``source_to_world``: goal and run files carry it, and pose exports write
   the poses in the recording's coordinates by default.

Units: the depth in metres is ``raw / depth_scale`` (see :mod:`problems.depth.images`);
the scene records the recording's unit (``metadata["units"]``: the layout's, or mm
when the depth scale is 1000 and m otherwise); the poses' translations are in
``pose_units`` (default the recording's unit). Colours are read only to check their
pairing and size: the model does not use them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, Wall
from coverage_opt.validation import check_choice, check_int, check_number
from problems.depth.images import (
    back_project,
    default_depth_scale,
    read_depth,
    read_image_size,
    read_mask,
    valid_depth,
)
from problems.depth.intrinsics import Intrinsics
from problems.depth.layouts import LAYOUTS, DepthFrame, open_recording
from problems.formats import UNITS
from problems.normals import MIN_POINTS
from problems.sequences import scene_from_clouds

if TYPE_CHECKING:
    from problems.scenes import Scene

__all__ = ["scene_from_depth", "default_transform", "TISSUE_Z", "MAX_PIXELS"]

#: Height (mm) at which the default endoscope puts the first frame's median depth.
TISSUE_Z = 70.0
#: Most pixels a frame keeps before back-projection (about 256 x 256).
MAX_PIXELS = 65536


def default_transform(height: float) -> np.ndarray:
    """The default endoscope: optical frame to planner world, ``(x, -y, height - z)``.

    Parameters
    ----------
    height : float
        The endoscope's height above the world origin (mm).

    Returns
    -------
    numpy.ndarray (4, 4)

    Examples
    --------
    >>> (default_transform(130.0) @ [10.0, 20.0, 60.0, 1.0]).tolist()
    [10.0, -20.0, 70.0, 1.0]
    """
    t = np.diag([1.0, -1.0, -1.0, 1.0])
    t[2, 3] = float(height)
    return t


def _auto_step(h: int, w: int) -> int:
    return max(1, math.ceil(math.sqrt(h * w / MAX_PIXELS)))


def scene_from_depth(depth: str | os.PathLike[str], *, layout: str | None = None,
                     intrinsics: str | os.PathLike[str] | Intrinsics | None = None,
                     depth_scale: float | None = None,
                     rgb: str | os.PathLike[str] | None = None,
                     poses: str | os.PathLike[str] | None = None,
                     pose_units: str | None = None,
                     masks: str | os.PathLike[str] | None = None,
                     world: Any = None, pixel_step: int | None = None,
                     tool_track: str | os.PathLike[str] | None = None,
                     tool_track_units: str | None = None, points: int | None = None,
                     seed: int = 0, k: int = 16, camera: CameraModel | None = None,
                     wall: Wall | None = None, output: str | os.PathLike[str] | None = None,
                     progress: Callable[[int, int], None] | None = None) -> Scene | Path:
    """A scene from depth or RGB-D frames with intrinsics (module docstring).

    Parameters
    ----------
    depth : path-like
        The folder of depth files (``.png``, ``.tif``/``.tiff``, ``.npy``; natural name
        order), or the dataset's folder with ``layout``.
    layout : {None, "hamlyn", "scared", "endonerf", "stereomis"}
        Read the folder as that dataset (:mod:`problems.depth.layouts`).
    intrinsics : path-like or Intrinsics, optional
        The camera (:func:`~problems.depth.intrinsics.read_intrinsics`); required for
        depth images without a layout that supplies it.
    depth_scale : float, optional
        Raw depth units per metre (Open3D's convention); default: the layout's, else
        1000 for integer images and 1 for floating-point ones.
    rgb : path-like, optional
        Folder of colour frames paired by order (checked for count and size, not used).
    poses : path-like, optional
        Camera-to-world poses, one per frame
        (:func:`~problems.depth.poses.read_pose_file`).
    pose_units : {None, "mm", "m"}
        Unit of the poses' translations; default the recording's.
    masks : path-like, optional
        Folder of tool masks paired by order; non-zero pixels are dropped.
    world : array_like (4, 4), optional
        Recording world (mm) to planner world; default: the default endoscope over
        the first pose (module docstring).
    pixel_step : int, optional
        Keep every s-th pixel of every s-th row; default: at most :data:`MAX_PIXELS`.
    tool_track : path-like, optional
        Tool track CSV, as in :func:`~problems.sequences.scene_from_clouds`, in the
        planner's world frame.
    tool_track_units : {None, "mm", "m"}
        The track's unit; default the recording's.
    points : int, optional
        Points per frame N; default: the first frame's count of kept pixels.
    seed : int
        Seed of the resampling.
    k : int
        Neighbourhood size of the normal estimate.
    camera : CameraModel, optional
        The planner's camera model: a median depth beyond ten times its far plane is
        refused as a wrong depth scale.
    wall : Wall, optional
        Default ``Wall()``.
    output : path-like, optional
        Stream the scene ``.npz`` there (memory of about one frame).
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Returns
    -------
    Scene, or the output Path when ``output`` is given.

    Raises
    ------
    InvalidFileError
        A missing, unreadable or inconsistent file (sizes, counts, a frame with fewer
        than 3 measured pixels, an implausible depth), naming it.
    InvalidParameterError
        An unknown layout, no intrinsics, a bad ``depth_scale``, ``pixel_step``, unit or
        ``world``.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> v, u = np.mgrid[0:48, 0:64]
    >>> for f in range(2):
    ...     np.save(os.path.join(d, f"depth{f}.npy"), 0.06 + 0.0002 * (u + f))   # metres
    >>> s = scene_from_depth(d, intrinsics=Intrinsics(60.0, 60.0, 31.5, 23.5, 64, 48),
    ...                      points=500)
    >>> s.points.shape, s.metadata["units"], round(float(np.median(s.points[0, :, 2])))
    ((2, 500, 3), 'm', 70)
    """
    check_choice(pose_units, "pose_units", (None, *UNITS))
    if layout is not None and layout not in LAYOUTS:
        raise InvalidParameterError(f"unknown layout {layout!r}; expected one of "
                                    f"{', '.join(LAYOUTS)}")
    if depth_scale is not None:
        depth_scale = check_number(depth_scale, "depth_scale", min=0, min_open=True)
    if pixel_step is not None:
        pixel_step = check_int(pixel_step, "pixel_step", min=1)
    cam = CameraModel() if camera is None else camera
    rec = open_recording(depth, layout=layout, intrinsics=intrinsics, rgb=rgb, poses=poses,
                         masks=masks)
    frames = rec.frames
    first_raw = read_depth(frames[0].depth)
    pointmap = first_raw.ndim == 3
    h, w = first_raw.shape[:2]
    k_in = rec.intrinsics
    if k_in is None and not pointmap:
        raise InvalidParameterError(f"{frames[0].depth}: depth images need intrinsics: "
                                    "pass intrinsics=... (or a layout that has them)")
    if k_in is not None:
        if k_in.width is None or k_in.height is None:
            k_in = k_in.with_size(w, h)
        elif (k_in.width, k_in.height) != (w, h):
            raise InvalidFileError(frames[0].depth, f"the depth image is {w} x {h} pixels, but "
                                                    f"the intrinsics "
                                                    f"({rec.sources.get('intrinsics')}) are "
                                                    f"for {k_in.width} x {k_in.height}")
    scale = (depth_scale if depth_scale is not None else rec.depth_scale
             if rec.depth_scale is not None else default_depth_scale(first_raw))
    unit = rec.units if rec.units is not None else ("mm" if scale == 1000.0 else "m")
    p_unit = UNITS[pose_units or rec.pose_units or unit]
    step = pixel_step if pixel_step is not None else _auto_step(h, w)
    has_poses = frames[0].pose is not None
    if world is not None:
        world = np.asarray(world, dtype=float)
        if world.shape != (4, 4) or not np.all(np.isfinite(world)):
            raise InvalidParameterError("world must be a finite 4 x 4 matrix")
    dropped: list[int] = []
    masked: list[int] = []
    state: dict[str, Any] = {}
    endoscope: list[list[float]] = []  # frame 0's optical frame to the world, filled then
    source: list[list[float]] = []  # the recording's world (its poses') to the planner's

    def camera_points(fr: DepthFrame, raw: np.ndarray) -> np.ndarray:
        """One frame's kept points in its camera's optical frame, in mm.

        Parameters
        ----------
        fr : DepthFrame
            The frame (its colour frame and mask are checked here).
        raw : numpy.ndarray
            Its depth or pointmap, as read.

        Returns
        -------
        numpy.ndarray (M, 3)
        """
        if raw.shape[:2] != (h, w) or (raw.ndim == 3) != pointmap:
            raise InvalidFileError(fr.depth, f"shape {raw.shape}, but frame 0 "
                                             f"({frames[0].depth}) is {first_raw.shape}")
        valid = valid_depth(raw)
        n_meas = int(valid.sum())
        dropped.append(h * w - n_meas)
        if fr.mask is not None:
            m = read_mask(fr.mask)
            if m.shape != (h, w):
                raise InvalidFileError(fr.mask, f"the mask is {m.shape[1]} x {m.shape[0]} "
                                                f"pixels, the depth image {w} x {h}")
            valid &= ~m
        masked.append(n_meas - int(valid.sum()))
        if fr.rgb is not None:
            rh, rw = read_image_size(fr.rgb)
            if (rh, rw) != (h, w):
                raise InvalidFileError(fr.rgb, f"the colour image is {rw} x {rh} pixels, but "
                                               f"its depth frame ({fr.depth}) is {w} x {h}")
        if int(valid[::step, ::step].sum()) < MIN_POINTS:
            raise InvalidFileError(fr.depth, f"fewer than {MIN_POINTS} pixels with a "
                                             f"measurement (of {h * w}; zero, NaN and "
                                             "infinite depth are none)")
        if pointmap:
            pts = raw[::step, ::step][valid[::step, ::step]].astype(np.float64) / scale
        else:
            assert k_in is not None
            pts = back_project(raw.astype(np.float64) / scale, k_in, valid, step)
        pts = pts * 1000.0  # metres to mm
        med = float(np.median(pts[:, 2]))
        if med > 10.0 * cam.far:
            raise InvalidFileError(fr.depth, f"median depth {med / 1000.0:.4g} m, more than "
                                             f"ten times the camera's far plane "
                                             f"({cam.far:g} mm): the depth scale "
                                             f"{scale:g} (raw units per metre) is likely "
                                             "wrong; pass depth_scale=...")
        return pts

    def to_world(fr: DepthFrame, pts: np.ndarray) -> np.ndarray:
        """Camera-frame points (mm) to the planner's world (mm).

        Parameters
        ----------
        fr : DepthFrame
            The frame, for its pose.
        pts : numpy.ndarray (M, 3)
            Its points in its optical frame (mm).

        Returns
        -------
        numpy.ndarray (M, 3)
        """
        pose = np.eye(4)
        if fr.pose is not None:
            pose = fr.pose.copy()
            pose[:3, 3] *= p_unit
        if "base" not in state:  # frame 0
            if world is not None:
                state["base"] = world
            else:
                state["base"] = default_transform(TISSUE_Z + float(np.median(pts[:, 2]))) \
                    @ np.linalg.inv(pose)
            endoscope.extend((state["base"] @ pose).tolist())
            source.extend(state["base"].tolist())
        t = state["base"] @ pose
        return pts @ t[:3, :3].T + t[:3, 3]

    def read(fr: DepthFrame) -> tuple[np.ndarray, None]:
        """One frame as points in the recording's unit, without normals.

        Parameters
        ----------
        fr : DepthFrame
            The frame.

        Returns
        -------
        tuple
            The points (M, 3) and None (no normals: they are estimated).
        """
        raw = first_raw if fr is frames[0] and "base" not in state else read_depth(fr.depth)
        pts = to_world(fr, camera_points(fr, raw))
        return pts / UNITS[unit], None

    meta = {"source": "depth frames", "layout": rec.layout, "kind": "pointmap" if pointmap
            else "depth", "depth_scale": scale, "pixel_step": step, "image_size": [w, h],
            "intrinsics": None if k_in is None else k_in.to_dict(),
            "sources": {k: v for k, v in rec.sources.items() if v},
            "rgb": [str(f.rgb) for f in frames] if frames[0].rgb is not None else None,
            "poses": "given" if has_poses else None, "pose_units": pose_units or rec.pose_units
            or unit, "dropped_per_frame": dropped, "masked_per_frame": masked,
            "endoscope_to_world": endoscope, "source_to_world": source,
            "colours": "read to check pairing and size; not used by the model"}
    out = scene_from_clouds(frames, read=read, units=unit, tool_track=tool_track,
                            tool_track_units=tool_track_units, points=points, seed=seed,
                            k=k, camera=camera, wall=wall, output=output, progress=progress,
                            metadata=meta)
    return out

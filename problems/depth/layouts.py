"""Depth recordings as datasets ship them: the generic form and four dataset layouts.

A :class:`DepthRecording` lists the frames (depth file, colour file, tool mask,
camera-to-world pose) with the intrinsics, the kind of depth (depth or pointmap), the
depth scale and the units. :func:`open_recording` builds it from a depth folder with
explicit files, or from a dataset's folder with ``layout``; explicit files given with a
layout replace what the layout would read. What each layout reads, its units and its
axes: ``docs/formats/layouts/`` (one page per layout). Frames are paired by order: the i-th
depth file (natural name order, ``f2`` before ``f10``) with the i-th colour file, mask
and pose.

- ``hamlyn``: ``depth01/`` (or ``depth/``) 16-bit PNG depth in mm, ``image01/`` (or
  ``image/``) colour, ``intrinsics.txt`` (3 x 3 K or 3 x 4 P). No poses. Unit mm.
- ``scared``: a keyframe folder: per-frame pointmaps ``data/scene_points/*.tiff`` or
  ``data/depthmap/*.tiff`` (else the keyframe's ``left_depth_map.tiff``), float32
  (H, W, 3) X, Y, Z in mm in the left camera's frame, zeros where unknown;
  ``endoscope_calibration.yaml`` (OpenCV FileStorage; ``M1`` gives the intrinsics,
  recorded, not needed to read pointmaps); ``data/frame_data/*.json`` ``camera-pose``
  (mm) when present; colour ``data/left/`` or ``Left_Image.png``. Unit mm.
- ``endonerf``: ``depth/`` PNG depth (8- or 16-bit; scale unknown, default 1000 raw
  units per metre, i.e. raw = mm; ``depth_scale`` sets it), ``images/`` colour,
  ``masks/`` tool masks (non-zero = tool: dropped), ``poses_bounds.npy`` (LLFF poses
  and hwf intrinsics; translations taken in the depth's unit). Unit mm.
- ``stereomis``: ``depth/`` PNG or NPY depth (StereoMIS ships none: computed by the
  user, e.g. from its rectified stereo pairs; default scale by type), intrinsics from
  ``StereoCalibration.ini`` (its left camera) unless given, ``groundtruth.txt`` TUM
  poses in metres, colour ``left/`` or the ``*l.png`` of ``video_frames/`` when
  present. Unit m.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from problems.depth.images import DEPTH_EXTENSIONS, IMAGE_EXTENSIONS
from problems.depth.intrinsics import Intrinsics, read_intrinsics
from problems.depth.poses import llff_poses, read_pose_file, scared_pose
from problems.formats import natural_key

__all__ = ["DepthFrame", "DepthRecording", "open_recording", "LAYOUTS", "folder_files"]


@dataclass(frozen=True)
class DepthFrame:
    """One frame of a depth recording; ``str()`` and ``os.fspath()`` give its depth file.

    Parameters
    ----------
    depth : Path
        The depth (or pointmap) file.
    rgb : Path, optional
        The colour frame paired with it.
    mask : Path, optional
        A tool mask: its non-zero pixels are dropped.
    pose : numpy.ndarray (4, 4), optional
        Camera-to-world pose, translation in the recording's pose unit.
    """

    depth: Path
    rgb: Path | None = None
    mask: Path | None = None
    pose: np.ndarray | None = field(default=None, compare=False)

    def __fspath__(self) -> str:
        return os.fspath(self.depth)

    def __str__(self) -> str:
        return str(self.depth)


@dataclass
class DepthRecording:
    """A depth recording: its frames and how to read them.

    Parameters
    ----------
    frames : list of DepthFrame
        In frame order.
    intrinsics : Intrinsics or None
        The camera (None only for pointmaps).
    kind : {"depth", "pointmap"}
        One value per pixel, or X, Y, Z per pixel.
    depth_scale : float or None
        Raw units per metre; None: by the files' type (1000 integers, 1 floats).
    units : {"mm", "m"} or None
        The recording's unit, recorded in the scene; None: mm when the depth scale is
        1000, else m.
    pose_units : {"mm", "m"} or None
        The unit of the poses' translations; None: the recording's unit.
    layout : str or None
        The layout's name.
    sources : dict
        What was read from where (recorded in the scene's metadata).
    """

    frames: list[DepthFrame]
    intrinsics: Intrinsics | None
    kind: str = "depth"
    depth_scale: float | None = None
    units: str | None = None
    pose_units: str | None = None
    layout: str | None = None
    sources: dict = field(default_factory=dict)


def folder_files(folder: str | os.PathLike[str], exts: tuple[str, ...], what: str,
                 suffix: str = "") -> list[Path]:
    """The files of ``folder`` with one of ``exts``, in natural name order.

    Parameters
    ----------
    folder : path-like
        The folder.
    exts : tuple of str
        Lower-case extensions, with the dot.
    what : str
        What the files are, for the error.
    suffix : str
        Keep only the names whose stem ends with it (StereoMIS's ``l`` of the left view).

    Returns
    -------
    list of Path

    Raises
    ------
    InvalidFileError
        No such folder, or no such files in it.
    """
    p = Path(folder)
    if not p.is_dir():
        raise InvalidFileError(folder, f"no such folder (expected {what})")
    files = sorted((f for f in p.iterdir() if f.is_file() and f.suffix.lower() in exts
                    and not f.name.startswith(".") and f.stem.endswith(suffix)),
                   key=lambda f: natural_key(f.name))
    if not files:
        raise InvalidFileError(folder, f"no {what} (extensions {', '.join(exts)})")
    return files


def _paired(folder, depth: list[Path], what: str, suffix: str = "") -> list[Path]:
    files = folder_files(folder, IMAGE_EXTENSIONS, what, suffix)
    if len(files) != len(depth):
        raise InvalidFileError(folder, f"holds {len(files)} {what}, but the recording has "
                                       f"{len(depth)} depth frames (frames are paired by "
                                       "order: give one per depth frame)")
    return files


def _first(root: Path, *names: str) -> Path | None:
    for n in names:
        if (root / n).exists():
            return root / n
    return None


def _need(root: Path, what: str, *names: str) -> Path:
    p = _first(root, *names)
    if p is None:
        raise InvalidFileError(root, f"no {what} ({' or '.join(names)}) in this folder")
    return p


def _frames(depth, rgb=None, masks=None, poses=None) -> list[DepthFrame]:
    n = len(depth)
    return [DepthFrame(depth[i], None if rgb is None else rgb[i],
                       None if masks is None else masks[i],
                       None if poses is None else poses[i]) for i in range(n)]


def _hamlyn(root: Path) -> DepthRecording:
    ddir = _need(root, "depth folder", "depth01", "depth")
    depth = folder_files(ddir, (".png",), "16-bit PNG depth frames")
    idir = _first(root, "image01", "image")
    rgb = None if idir is None else _paired(idir, depth, "colour images")
    kfile = _need(root, "intrinsics", "intrinsics.txt")
    return DepthRecording(_frames(depth, rgb), read_intrinsics(kfile), "depth", 1000.0, "mm",
                          "mm", "hamlyn", {"depth": str(ddir), "rgb": idir and str(idir),
                                           "intrinsics": str(kfile)})


def _scared(root: Path) -> DepthRecording:
    ddir = _first(root, "data/scene_points", "data/depthmap")
    if ddir is not None:
        depth = folder_files(ddir, (".tif", ".tiff"), "TIFF pointmaps")
    else:
        depth = [_need(root, "pointmaps", "data/scene_points", "data/depthmap",
                       "left_depth_map.tiff")]
    cal = _first(root, "endoscope_calibration.yaml")
    k = None if cal is None else read_intrinsics(cal)
    fdir = _first(root, "data/frame_data")
    poses = None
    if fdir is not None and ddir is not None:
        jfiles = folder_files(fdir, (".json",), "frame_data JSON files")
        if len(jfiles) != len(depth):
            raise InvalidFileError(fdir, f"holds {len(jfiles)} frame_data files, but the "
                                         f"recording has {len(depth)} pointmaps")
        poses = [scared_pose(f) for f in jfiles]
    if ddir is not None:
        idir = _first(root, "data/left")
        rgb = None if idir is None else _paired(idir, depth, "colour images")
    else:
        one = _first(root, "Left_Image.png")
        rgb = None if one is None else [one]
    return DepthRecording(_frames(depth, rgb, None, poses), k, "pointmap", 1000.0, "mm", "mm",
                          "scared", {"depth": str(ddir or depth[0]),
                                     "intrinsics": cal and str(cal),
                                     "poses": fdir and poses is not None and str(fdir)})


def _endonerf(root: Path) -> DepthRecording:
    ddir = _need(root, "depth folder", "depth")
    depth = folder_files(ddir, (".png",), "PNG depth frames")
    idir = _first(root, "images")
    rgb = None if idir is None else _paired(idir, depth, "colour images")
    mdir = _first(root, "masks")
    masks = None if mdir is None else _paired(mdir, depth, "masks")
    pfile = _need(root, "LLFF poses", "poses_bounds.npy")
    poses, k, _ = llff_poses(pfile)
    if len(poses) != len(depth):
        raise InvalidFileError(pfile, f"holds {len(poses)} poses, but the recording has "
                                      f"{len(depth)} depth frames")
    return DepthRecording(_frames(depth, rgb, masks, list(poses)), k, "depth", None, "mm",
                          None, "endonerf", {"depth": str(ddir), "rgb": idir and str(idir),
                                             "masks": mdir and str(mdir),
                                             "poses": str(pfile), "intrinsics": str(pfile)})


def _stereomis(root: Path) -> DepthRecording:
    ddir = _need(root, "depth folder (StereoMIS ships none: compute it, one PNG or NPY "
                       "per frame)", "depth")
    depth = folder_files(ddir, DEPTH_EXTENSIONS, "depth frames")
    cal = _first(root, "StereoCalibration.ini")
    k = None if cal is None else read_intrinsics(cal)
    gt = _first(root, "groundtruth.txt")
    poses = None if gt is None else list(read_pose_file(gt, len(depth)))
    idir = _first(root, "left")
    rgb = None
    if idir is not None:
        rgb = _paired(idir, depth, "colour images")
    elif (root / "video_frames").is_dir():
        rgb = _paired(root / "video_frames", depth, "left colour images (*l.png)", "l")
    return DepthRecording(_frames(depth, rgb, None, poses), k, "depth", None, "m", "m",
                          "stereomis", {"depth": str(ddir), "intrinsics": cal and str(cal),
                                        "poses": gt and str(gt)})


#: The layouts and their readers (a dataset's folder to a recording).
LAYOUTS: dict[str, Callable[[Path], DepthRecording]] = {
    "hamlyn": _hamlyn, "scared": _scared, "endonerf": _endonerf, "stereomis": _stereomis}


def open_recording(depth: str | os.PathLike[str], *, layout: str | None = None,
                   intrinsics: str | os.PathLike[str] | Intrinsics | None = None,
                   rgb: str | os.PathLike[str] | None = None,
                   poses: str | os.PathLike[str] | None = None,
                   masks: str | os.PathLike[str] | None = None) -> DepthRecording:
    """The frames of a depth recording, from a folder of depth files or a dataset layout.

    Parameters
    ----------
    depth : path-like
        Without ``layout``: the folder of depth files (:data:`DEPTH_EXTENSIONS`); with
        it, the dataset's folder.
    layout : {None, "hamlyn", "scared", "endonerf", "stereomis"}
        A dataset layout (module docstring).
    intrinsics : path-like or Intrinsics, optional
        The camera (:func:`read_intrinsics`); needed without a layout, except for
        pointmaps; with a layout it replaces the layout's.
    rgb : path-like, optional
        A folder of colour frames, one per depth frame.
    poses : path-like, optional
        A pose file (:func:`read_pose_file`), one camera-to-world pose per frame.
    masks : path-like, optional
        A folder of tool masks, one per depth frame (non-zero pixels dropped).

    Returns
    -------
    DepthRecording

    Raises
    ------
    InvalidFileError
        Missing folders or files, an empty folder, counts that do not pair.
    InvalidParameterError
        An unknown layout, or no intrinsics for a recording of depth images.
    """
    root = Path(depth)
    if layout is not None:
        if layout not in LAYOUTS:
            raise InvalidParameterError(f"unknown layout {layout!r}; expected one of "
                                        f"{', '.join(LAYOUTS)}")
        if not root.is_dir():
            raise InvalidFileError(depth, f"no such folder (the {layout} dataset's folder)")
        rec = LAYOUTS[layout](root)
    else:
        files = folder_files(root, DEPTH_EXTENSIONS, "depth files")
        rec = DepthRecording(_frames(files), None, sources={"depth": str(root)})
    n = len(rec.frames)
    if intrinsics is not None:
        rec.intrinsics = (intrinsics if isinstance(intrinsics, Intrinsics)
                          else read_intrinsics(intrinsics))
        rec.sources["intrinsics"] = str(intrinsics)
    if rgb is not None:
        files = _paired(rgb, [f.depth for f in rec.frames], "colour images")
        rec.frames = [DepthFrame(f.depth, files[i], f.mask, f.pose)
                      for i, f in enumerate(rec.frames)]
        rec.sources["rgb"] = str(rgb)
    if masks is not None:
        files = _paired(masks, [f.depth for f in rec.frames], "masks")
        rec.frames = [DepthFrame(f.depth, f.rgb, files[i], f.pose)
                      for i, f in enumerate(rec.frames)]
        rec.sources["masks"] = str(masks)
    if poses is not None:
        arr = read_pose_file(poses, n)
        rec.frames = [DepthFrame(f.depth, f.rgb, f.mask, arr[i])
                      for i, f in enumerate(rec.frames)]
        rec.sources["poses"] = str(poses)
    return rec

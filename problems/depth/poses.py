"""Per-frame endoscope poses: camera-to-world 4 x 4 matrices, from the files that hold them.

A pose ``P`` maps a point of the camera's optical frame (OpenCV's: x right, y down,
z forward) to the recording's world frame: ``p_world = P @ [p_cam, 1]``. Formats:

- a text or CSV file (:func:`read_pose_file`), one pose per line: 16 numbers (a 4 x 4
  matrix, row-major), 12 (the top 3 x 4 rows, row-major) or 8 (TUM:
  ``timestamp tx ty tz qx qy qz qw``, StereoMIS's ``groundtruth.txt``); ``#`` comments
  and blank lines ignored; separators: spaces, commas or semicolons. A ``.npy`` of
  shape (F, 4, 4) or (F, 3, 4) is read too;
- LLFF's ``poses_bounds.npy`` (:func:`llff_poses`, EndoNeRF);
- SCARED's ``frame_data/*.json`` (:func:`scared_pose`, key ``camera-pose``).

The translations are in the file's unit; the caller converts them.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes
from problems.depth.intrinsics import Intrinsics

__all__ = ["read_pose_file", "quaternion_matrix", "llff_poses", "scared_pose", "check_pose"]

#: Largest deviation of a pose's rotation block from orthonormal (``R^T R - I``).
ROTATION_TOL = 1e-3  # not a tolerance of the planner's decisions: of a file's rounding


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion ``(qx, qy, qz, qw)`` (TUM's order).

    Parameters
    ----------
    q : array_like (4,)
        The quaternion, scalar last; normalised here.

    Returns
    -------
    numpy.ndarray (3, 3)

    Examples
    --------
    >>> quaternion_matrix([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]).round(6).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def check_pose(path: str | os.PathLike[str], where: str, pose: np.ndarray) -> np.ndarray:
    """A 4 x 4 camera-to-world pose, checked: finite, rotation block orthonormal.

    Parameters
    ----------
    path : path-like
        The file, named in the error.
    where : str
        Where in the file (``"line 3"``, ``"pose 2"``).
    pose : numpy.ndarray
        (4, 4) or (3, 4).

    Returns
    -------
    numpy.ndarray (4, 4)

    Raises
    ------
    InvalidFileError
        A non-finite value, a rotation block that is no rotation, a wrong last row.
    """
    pose = np.asarray(pose, dtype=float)
    if pose.shape == (3, 4):
        pose = np.vstack([pose, [0.0, 0.0, 0.0, 1.0]])
    if pose.shape != (4, 4):
        raise InvalidFileError(path, f"{where}: expected a 4 x 4 or 3 x 4 pose, got shape "
                                     f"{pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise InvalidFileError(path, f"{where}: NaN or infinite value in the pose")
    if not np.array_equal(pose[3], [0.0, 0.0, 0.0, 1.0]):
        raise InvalidFileError(path, f"{where}: the pose's last row must be 0 0 0 1")
    r = pose[:3, :3]
    if np.max(np.abs(r.T @ r - np.eye(3))) > ROTATION_TOL or np.linalg.det(r) < 0:
        raise InvalidFileError(path, f"{where}: the pose's 3 x 3 block is not a rotation "
                                     "(not orthonormal, or a reflection)")
    return pose


def read_pose_file(path: str | os.PathLike[str], n_frames: int | None = None) -> np.ndarray:
    """Camera-to-world poses (F, 4, 4) from a text, CSV or ``.npy`` file.

    Parameters
    ----------
    path : path-like
        The file (module docstring).
    n_frames : int, optional
        The recording's frame count: the file must hold exactly that many poses.

    Returns
    -------
    numpy.ndarray (F, 4, 4)
        Translations in the file's unit.

    Raises
    ------
    InvalidFileError
        Malformed lines, a mixed or unknown column count, a pose that is no rigid
        motion, or a pose count other than ``n_frames``.

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "poses.txt")
    >>> _ = open(f, "w").write("1 0 0 5 0 1 0 0 0 0 1 0\\n")
    >>> read_pose_file(f)[0, :3, 3].tolist()
    [5.0, 0.0, 0.0]
    """
    p = Path(path)
    if not p.is_file():
        raise InvalidFileError(path, "no such pose file")
    if p.suffix.lower() == ".npy":
        try:
            a = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InvalidFileError(path, f"is not a readable .npy ({exc})") from None
        if a.ndim != 3 or a.shape[1:] not in ((4, 4), (3, 4)):
            raise InvalidFileError(path, f"expected poses of shape (F, 4, 4) or (F, 3, 4), "
                                         f"got {a.shape}")
        poses = np.array([check_pose(path, f"pose {i}", m) for i, m in enumerate(a)])
    else:
        try:
            text = read_bytes(path).decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise InvalidFileError(path, f"cannot be read as text ({exc})") from None
        rows = []
        width = None
        first = True
        for i, line in enumerate(text.splitlines()):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            fields = [f for f in re.split(r"[\s,;]+", line) if f]
            try:
                nums = [float(f) for f in fields]
            except ValueError:
                if first:  # a header line
                    first = False
                    continue
                raise InvalidFileError(path, f"line {i + 1}: expected numbers, got "
                                             f"{line[:60]!r}") from None
            if len(nums) not in (8, 12, 16):
                raise InvalidFileError(path, f"line {i + 1}: {len(nums)} numbers; a pose line "
                                             "holds 16 (4 x 4), 12 (3 x 4) or 8 (TUM: "
                                             "timestamp tx ty tz qx qy qz qw)")
            if width is not None and len(nums) != width:
                raise InvalidFileError(path, f"line {i + 1}: {len(nums)} numbers, but the "
                                             f"lines before hold {width}")
            width = len(nums)
            first = False
            if width == 8:
                m = np.eye(4)
                m[:3, :3] = quaternion_matrix(np.array(nums[4:8]))
                m[:3, 3] = nums[1:4]
                if not np.all(np.isfinite(nums)) or abs(np.linalg.norm(nums[4:8]) - 1) > 0.01:
                    raise InvalidFileError(path, f"line {i + 1}: the quaternion is not of "
                                                 "unit length")
            else:
                m = np.array(nums).reshape(-1, 4)
            rows.append(check_pose(path, f"line {i + 1}", m))
        if not rows:
            raise InvalidFileError(path, "no poses in the file")
        poses = np.array(rows)
    if n_frames is not None and len(poses) != n_frames:
        raise InvalidFileError(path, f"holds {len(poses)} poses, but the recording has "
                                     f"{n_frames} frames (one pose per frame, in frame order)")
    return poses


#: LLFF's camera axes (columns of its rotation: down, right, backwards) to OpenCV's
#: (right, down, forward): x_cv = llff col 1, y_cv = col 0, z_cv = -col 2.
LLFF_TO_OPENCV = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def llff_poses(path: str | os.PathLike[str]) -> tuple[np.ndarray, Intrinsics, np.ndarray]:
    """Poses, intrinsics and depth bounds of an LLFF ``poses_bounds.npy`` (EndoNeRF).

    Each row holds 17 numbers: a 3 x 5 matrix ``[R | t | hwf]`` flattened row-major
    (R's columns are the camera's down, right and backwards axes in the world, t its
    centre, hwf the image height, width and focal length in pixels), then the near and
    far depth bounds. The rotation is converted to OpenCV's camera axes
    (:data:`LLFF_TO_OPENCV`: right = column 1, down = column 0, forward = -column 2);
    the intrinsics are ``fx = fy = focal``, ``cx = w / 2``, ``cy = h / 2`` (NeRF's
    ray generation).

    Parameters
    ----------
    path : path-like
        The ``.npy`` file.

    Returns
    -------
    poses : numpy.ndarray (F, 4, 4)
        Camera-to-world, OpenCV camera axes.
    intrinsics : Intrinsics
        From the first row's hwf (every row must give the same).
    bounds : numpy.ndarray (F, 2)
        Near and far depth.

    Raises
    ------
    InvalidFileError
        A file that is not (F, 17), or whose rows disagree on hwf.
    """
    if not Path(path).is_file():
        raise InvalidFileError(path, "no such file (LLFF poses_bounds.npy)")
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InvalidFileError(path, f"is not a readable .npy ({exc})") from None
    if a.ndim != 2 or a.shape[1] != 17 or len(a) == 0:
        raise InvalidFileError(path, f"expected LLFF poses_bounds of shape (F, 17), got "
                                     f"{a.shape}")
    m = a[:, :15].reshape(-1, 3, 5).astype(float)
    hwf = m[:, :, 4]
    if not np.all(hwf == hwf[0]):
        raise InvalidFileError(path, "the rows give different image sizes or focal lengths")
    h, w, focal = hwf[0]
    poses = np.array([check_pose(path, f"row {i}",
                                 np.hstack([r[:, :3] @ LLFF_TO_OPENCV, r[:, 3:4]]))
                      for i, r in enumerate(m)])
    k = Intrinsics(float(focal), float(focal), float(w) / 2, float(h) / 2, int(w), int(h))
    return poses, k, a[:, 15:17].astype(float)


def scared_pose(path: str | os.PathLike[str]) -> np.ndarray:
    """The ``camera-pose`` (4 x 4, camera-to-world, mm) of a SCARED ``frame_data`` JSON.

    Parameters
    ----------
    path : path-like
        One frame's JSON file.

    Returns
    -------
    numpy.ndarray (4, 4)

    Raises
    ------
    InvalidFileError
        Not JSON, no ``camera-pose``, or not a rigid motion.
    """
    try:
        doc = json.loads(read_bytes(path).decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidFileError(path, f"is not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or "camera-pose" not in doc:
        raise InvalidFileError(path, "no camera-pose (SCARED frame_data JSON)")
    try:
        pose = np.asarray(doc["camera-pose"], dtype=float)
    except (TypeError, ValueError):
        raise InvalidFileError(path, "camera-pose holds something that is not a number") from None
    return check_pose(path, "camera-pose", pose)

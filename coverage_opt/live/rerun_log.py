"""Optional Rerun logging of a live run (the extra ``rerun``: ``rerun-sdk``).

:class:`RerunLogger` writes a Rerun recording (``.rrd``, opened with ``rerun
FILE.rrd``) with, per frame on the timelines ``frame`` and ``stamp``: the points
coloured by how many cameras see them (0: grey, 1: amber, 2 or more, i.e.
reconstructable: green), each camera as a pinhole frustum at its pose, the tool tip,
and the VR score. ``coverage-opt live --rerun FILE.rrd`` logs through it after each
frame's command (outside the deadline).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from coverage_opt.errors import SolverUnavailableError
from coverage_opt.geometry import CameraModel

__all__ = ["RerunLogger", "SEEN_COLOURS"]

#: Colours (RGB) of points seen by 0, 1 and 2 or more cameras.
SEEN_COLOURS = np.array([[150, 150, 150], [240, 170, 40], [40, 190, 90]], dtype=np.uint8)
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


class RerunLogger:
    """Log a live run's frames and commands to a Rerun recording file.

    Parameters
    ----------
    path : str or path-like
        The ``.rrd`` file to write.
    camera : CameraModel
        The camera model (the frusta's field of view; what "sees" means).
    d_m : float, optional
        D_M of the VR score (default: each frame's bounding-box diagonal).
    eps : float
        Weight cap distance of W (mm).

    Raises
    ------
    SolverUnavailableError
        When ``rerun-sdk`` is not installed.
    """

    def __init__(self, path: str | os.PathLike[str], camera: CameraModel = _DEFAULT_CAMERA,
                 d_m: float | None = None, eps: float = 10.0):
        try:
            import rerun as rr
        except ImportError:
            raise SolverUnavailableError("--rerun needs the rerun-sdk library: pip install "
                                         "'coverage-opt[rerun]'") from None
        self.rr: Any = rr
        self.path = str(path)
        self.camera, self.d_m, self.eps = camera, d_m, eps
        self.rec: Any = rr.RecordingStream("coverage-opt-live")
        self.rec.save(self.path)
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _time(self, frame: int, stamp: float) -> None:
        rec: Any = self.rec  # the API moved between rerun-sdk versions
        if hasattr(rec, "set_time"):
            rec.set_time("frame", sequence=int(frame))
            rec.set_time("stamp", duration=float(stamp))
        else:  # older rerun-sdk
            rec.set_time_sequence("frame", int(frame))
            rec.set_time_seconds("stamp", float(stamp))

    def log(self, frame: Any, command: Any) -> None:
        """Log one frame and the poses after its command.

        Parameters
        ----------
        frame : LiveFrame
            The frame (points, normals, tool tip, stamp).
        command : Command
            The planner's command (its poses).
        """
        from coverage_opt.geometry import optical_axis, rotation_matrix
        from coverage_opt.scoring import coverage_matrix, frame_metrics

        rr, rec = self.rr, self.rec
        self._time(command.frame, command.stamp)
        poses = np.asarray(command.poses, dtype=float)
        a = coverage_matrix(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]),
                            frame.points, frame.normals, self.camera)
        seen = np.minimum((a > 0).sum(axis=0), 2)
        rec.log("world/points", rr.Points3D(frame.points, colors=SEEN_COLOURS[seen],
                                            radii=0.6))
        rec.log("world/tool", rr.Points3D([frame.tool_tip], colors=[[220, 40, 40]], radii=3.0))
        fov = 2.0 * float(self.camera.fov_half)
        for i, p in enumerate(poses):
            R = rotation_matrix(p[3], p[4])
            rec.log(f"world/camera_{i}", rr.Transform3D(translation=p[:3], mat3x3=R))
            rec.log(f"world/camera_{i}/frustum",
                    rr.Pinhole(fov_y=fov, aspect_ratio=1.0, camera_xyz=rr.ViewCoordinates.RUB,
                               image_plane_distance=40.0))
        p = frame.points
        d_m = self.d_m or float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) or 1.0
        vr = frame_metrics(poses, frame.points, frame.normals, frame.tool_tip, d_m,
                           self.camera, self.eps)["vr"]
        scalar = getattr(rr, "Scalars", None) or rr.Scalar
        rec.log("metrics/vr", scalar(float(vr)))

    def close(self) -> None:
        """Flush and close the recording."""
        try:
            self.rec.flush()
        finally:
            disconnect = getattr(self.rec, "disconnect", None)
            if disconnect is not None:
                disconnect()

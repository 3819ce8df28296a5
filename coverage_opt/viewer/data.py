"""What the viewer page draws, computed in numpy: frames, clouds, cones, curves.

:func:`view_data` turns runs, a scene and goal poses into the plain data (lists and
base64 arrays) that :func:`~coverage_opt.viewer.page.render_html` embeds in the page.
"""

from __future__ import annotations

import base64
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, optical_axis, rotation_matrix
from coverage_opt.progress import show_progress as _want_bar
from coverage_opt.tolerance import covered
from coverage_opt.validation import check_int

__all__ = ["RunView", "GoalView", "sample_frames", "point_terms", "cone_vertices",
           "check_run_scene", "run_camera",
           "view_data", "MAX_FRAMES", "MAX_POINTS"]

#: Default cap on the frames the slider visits.
MAX_FRAMES = 150
#: Default cap on the cloud points drawn per frame.
MAX_POINTS = 4000
_RIM = 16  # cone rim vertices
#: Colours of the runs, in order.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


@dataclass
class RunView:
    """A run to show: a label, its ``coverage-opt/run@1`` object and where it came
    from (named in errors).

    Examples
    --------
    >>> RunView("st", {"method": "st"}, source="st.json").label
    'st'
    """

    label: str
    run: dict
    source: str | None = None


@dataclass
class GoalView:
    """Goal poses to show beside the runs: a label and poses (N_C, 5).

    Examples
    --------
    >>> from problems.table1 import goal_poses
    >>> GoalView("table 1", goal_poses()).poses.shape
    (6, 5)
    """

    label: str
    poses: np.ndarray = field(repr=False)


def sample_frames(n_frames: int, max_frames: int = MAX_FRAMES) -> tuple[list[int], int]:
    """Every k-th frame, at most ``max_frames`` of them and the last one always.

    Returns the frames and k.

    Parameters
    ----------
    n_frames : int
        Frames of the run (>= 1).
    max_frames : int
        Most frames to keep (>= 2: the first and the last).

    Returns
    -------
    frames : list of int
        The frames kept, ascending, the last frame included.
    k : int
        The step between them.

    Examples
    --------
    >>> frames, k = sample_frames(562, 150)
    >>> k, len(frames), frames[:3], frames[-2:]
    (4, 142, [0, 4, 8], [560, 561])
    >>> sample_frames(5, 150)
    ([0, 1, 2, 3, 4], 1)
    """
    check_int(n_frames, "n_frames", min=1)
    check_int(max_frames, "max_frames", min=2)
    # k such that range(0, n, k) plus the last frame holds at most max_frames frames
    k = max(1, math.ceil((n_frames - 1) / (max_frames - 1)))
    frames = list(range(0, n_frames, k))
    if frames[-1] != n_frames - 1:
        frames.append(n_frames - 1)
    return frames, k


def run_camera(run: dict, source: str = "<run>") -> CameraModel:
    """The camera a run was made with: its ``camera`` block, else the default cone.

    Parameters
    ----------
    run : dict
        The run object.
    source : str
        The run's file, named in errors.

    Returns
    -------
    CameraModel
        The run's camera.
    """
    from coverage_opt.io import camera_from_dict

    block = run.get("camera")
    return CameraModel() if block is None else camera_from_dict(block, source)


def check_run_scene(run: dict, scene, source: str, camera: CameraModel | None = None,
                    frames=None) -> None:
    """Refuse a scene that is not the one a run was made on (``plot``, ``view``).

    The reconstructed-point count the run file holds for a frame is recomputed from
    its poses on ``scene``; another scene (another seed, other points) gives other
    counts.

    Parameters
    ----------
    run : dict
        The run object (``poses``, ``reconstructed``).
    scene : problems.scenes.Scene
        The scene given with the run.
    source : str
        The run's file, named in the error.
    camera : CameraModel, optional
        The camera model of the run (default: the run's own, :func:`run_camera`).
    frames : iterable of int, optional
        The frames compared (default: the first, middle and last of the run).

    Raises
    ------
    InvalidParameterError
        When a count differs, naming the run file and the frame.
    """
    poses_all = np.asarray(run["poses"], dtype=float)
    n_run = min(poses_all.shape[0], len(run["reconstructed"]), scene.n_frames)
    if n_run == 0:
        return
    camera = run_camera(run, source) if camera is None else camera
    todo = sorted({0, n_run // 2, n_run - 1}) if frames is None else frames
    for f in todo:
        _, recon = point_terms(poses_all[f], scene.points[f], scene.normals[f], camera)
        want, got = int(run["reconstructed"][f]), int(np.count_nonzero(recon))
        if got != want:
            raise InvalidParameterError(
                f"{source}: the scene does not match the run: frame {f} has {want} "
                f"reconstructed points in the run file but {got} on this scene; pass the "
                "run's scene with --scene")


def point_terms(poses, points, normals, camera: CameraModel = CameraModel()):
    """Per point: how many cameras see it (V) and whether it is reconstructable.

    Reconstructable means ``sum_i R[i, j] V[i, j] >= 2``, the rule of the run files'
    ``reconstructed`` series.

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The cameras' poses.
    points, normals : array_like, shape (N_P, 3)
        The cloud of the frame.
    camera : CameraModel
        View cone and depth range.

    Returns
    -------
    count : ndarray of int64, shape (N_P,)
        Cameras that see each point.
    recon : ndarray of bool, shape (N_P,)
        Whether each point is reconstructable.

    Examples
    --------
    >>> import numpy as np
    >>> poses = np.array([[-60.0, 0, 280, 0, 0], [60.0, 0, 280, 0, 0]])
    >>> count, recon = point_terms(poses, [[0.0, 0, 0]], [[0.0, 0, 1]])
    >>> count.tolist(), recon.tolist()
    ([2], [True])
    """
    from coverage_opt.scoring import visibility_terms

    poses = np.asarray(poses, dtype=float)
    V, R = visibility_terms(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]),
                            points, normals, camera)
    return V.sum(axis=0).astype(np.int64), covered((R * V).sum(axis=0))


def cone_vertices(poses, fov_half: float, length: float = 60.0, rim: int = _RIM):
    """Apex and rim of each camera's view cone, shape (N_C, 1 + rim, 3).

    The rim is the circle at ``length`` mm along the optical axis, of radius
    ``length * tan(fov_half)``, in the camera frame's x-y plane.

    Parameters
    ----------
    poses : array_like, shape (N_C, 5)
        The cameras' poses.
    fov_half : float
        Half field of view (rad).
    length : float
        Drawn length of the cones (mm).
    rim : int
        Vertices of each rim.

    Returns
    -------
    ndarray, shape (N_C, 1 + rim, 3)
        Per camera the apex, then the rim vertices.

    Examples
    --------
    >>> import numpy as np
    >>> v = cone_vertices(np.array([[0.0, 0, 280, 0, 0]]), np.pi / 4, length=10.0, rim=4)
    >>> v.shape, v[0, 0].tolist(), np.round(v[0, 1], 6).tolist()
    ((1, 5, 3), [0.0, 0.0, 280.0], [10.0, 0.0, 270.0])
    """
    p = np.asarray(poses, dtype=float)
    rot = rotation_matrix(p[:, 3], p[:, 4])  # camera to world; the camera looks along -z
    t = np.linspace(0.0, 2.0 * np.pi, rim, endpoint=False)
    r = length * np.tan(fov_half)
    local = np.stack([r * np.cos(t), r * np.sin(t), np.full(rim, -length)], axis=1)
    ring = p[:, None, :3] + np.einsum("cij,kj->cki", rot, local)
    return np.concatenate([p[:, None, :3], ring], axis=1)


def _b64(arr) -> str:
    return base64.b64encode(np.ascontiguousarray(arr).tobytes()).decode("ascii")


def _round(arr, digits: int = 2):
    return np.round(np.asarray(arr, dtype=float), digits).tolist()


def _goal_lines(poses, fov_half, length):
    """Cone outlines of goal poses as one polyline with None breaks: x, y, z lists."""
    v = cone_vertices(poses, fov_half, length)
    xs, ys, zs = [], [], []
    for cone in v:
        apex, ring = cone[0], cone[1:]
        segs = [np.vstack([ring, ring[:1]])]
        segs += [np.stack([apex, ring[k]]) for k in range(0, len(ring), len(ring) // 4)]
        for seg in segs:
            for a, lst in zip(seg.T, (xs, ys, zs)):
                lst.extend(np.round(a, 2).tolist())
                lst.append(None)
    return xs, ys, zs


def view_data(runs, scene, goals=(), *, max_frames: int = MAX_FRAMES,
              max_points: int = MAX_POINTS, camera: CameraModel | None = None,
              cone_length: float = 60.0, progress: bool | None = None,
              check: bool = True) -> dict:
    """Everything the page draws, as a JSON-ready dict.

    Parameters
    ----------
    runs : list of RunView
        The runs to show (at least one).
    scene : problems.scenes.Scene
        The scene the runs were made on.
    goals : list of GoalView
        Goal poses drawn beside the runs.
    max_frames, max_points : int
        Caps on the frames the slider visits and on the cloud points drawn.
    camera : CameraModel, optional
        View cone half-angle and depth range (default: the first run's camera,
        :func:`run_camera`; a pinhole is drawn as the narrowest cone holding its image).
    cone_length : float
        Drawn length of the view cones (mm).
    progress : bool or None
        A progress bar on stderr: None (the default) draws one only when stderr is a
        terminal, True or False force it on or off.
    check : bool
        Refuse a scene that does not reproduce a run's ``reconstructed`` series on the
        frames shown (the wrong scene would draw a wrong picture).

    Returns
    -------
    dict
        ``scene``, ``frames``, ``every``, the cloud (base64 int16 positions, ``quant``
        mm per unit), the tool tip, the wall, the ``runs`` and ``goals`` and the
        ``palette``.

    Examples
    --------
    >>> from problems.scenes import make_scene
    >>> from problems.table1 import goal_poses, initial_poses
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> scene = make_scene(frames=6, points=50)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> data = view_data([RunView("st", run)], scene)
    >>> data["frames"], data["n_points_shown"]
    ([0, 1, 2, 3, 4, 5], 50)
    """
    if not runs:
        raise InvalidParameterError("nothing to view: give at least one run")
    check_int(max_points, "max_points", min=1)
    if camera is None:
        camera = run_camera(runs[0].run, runs[0].source or runs[0].label)
    n_f = max(int(r.run["n_frames"]) for r in runs)
    if scene.n_frames < n_f:
        raise InvalidParameterError(f"the scene has {scene.n_frames} frames but run "
                                    f"{runs[0].label!r} has {n_f}")
    frames, k = sample_frames(n_f, max_frames)
    n_p = scene.n_points
    idx = (np.arange(n_p) if n_p <= max_points
           else np.unique(np.linspace(0, n_p - 1, max_points).round().astype(np.int64)))
    pts = scene.points[frames][:, idx, :]
    # positions travel as int16 in units of `quant` mm (0.1 mm on the default scene)
    extent = float(np.max(np.abs(pts))) if pts.size else 1.0
    quant = max(0.1, extent / 32000.0)
    cloud = [_b64(np.rint(pts[i] / quant).astype("<i2").reshape(-1))
             for i in range(len(frames))]

    bound = scene.wall.bound
    g = np.linspace(-bound, bound, 25)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= scene.wall.radius**2
    base = np.full(gx.shape, np.nan)
    base[inside] = scene.wall.height(gx[inside], gy[inside], 0.0)

    steps = [(ri, fi) for ri in range(len(runs)) for fi in range(len(frames))]
    bar = None
    if _want_bar(progress):
        from tqdm import tqdm

        bar = tqdm(total=len(steps), desc="view", unit="frame", file=sys.stderr)
    run_out = []
    try:
        for r in runs:
            poses_all = np.asarray(r.run["poses"], dtype=float)
            n_run = poses_all.shape[0]
            n_c = poses_all.shape[1]
            counts, cams, cones = [], [], []
            recon_full = []
            for f in frames:
                fr = min(f, n_run - 1)  # a shorter run keeps its last poses
                poses = poses_all[fr]
                count, recon = point_terms(poses, scene.points[f], scene.normals[f], camera)
                if check and fr == f:
                    want = int(r.run["reconstructed"][f])
                    got = int(np.count_nonzero(recon))
                    if got != want:
                        msg = (f"the scene does not match the run: frame {f} has {want} "
                               f"reconstructed points in the run file but {got} on this "
                               "scene; pass the run's scene with --scene")
                        raise InvalidParameterError(f"{r.source or r.label}: {msg}")
                recon_full.append(int(np.count_nonzero(recon)))
                # low 7 bits: cameras seeing the point; bit 7: reconstructable
                code = np.minimum(count[idx], 127).astype(np.uint8) | (recon[idx] * 128).astype(
                    np.uint8)
                counts.append(_b64(code))
                cams.append(_round(poses[:, :3]))
                cones.append(_round(cone_vertices(poses, camera.fov_half, cone_length)))
                if bar is not None:
                    bar.update(1)
            goal = scene.wall.place(np.asarray(r.run["goal"], dtype=float),
                                    float(scene.wall_offset[n_run - 1]))
            s = r.run["summary"]
            run_out.append({
                "label": r.label,
                "method": r.run.get("method", "?"),
                "n_frames": n_run,
                "n_cameras": n_c,
                "codes": counts,
                "cams": cams,
                "cones": cones,
                "goal": _goal_lines(goal, camera.fov_half, cone_length),
                "goal_cams": _round(goal[:, :3]),
                "reconstructed_shown": recon_full,
                "vr": _round(r.run["vr"], 5),
                "reconstructed": [int(v) for v in r.run["reconstructed"]],
                "summary": {key: s.get(key) for key in (
                    "mean_vr", "aggregate_reconstructed", "goal_reached", "goal_frame",
                    "final_pose_error")},
            })
    finally:
        if bar is not None:
            bar.close()
    goal_out = []
    for gv in goals:
        p = np.asarray(gv.poses, dtype=float)
        goal_out.append({"label": gv.label, "lines": _goal_lines(p, camera.fov_half,
                                                                 cone_length),
                         "cams": _round(p[:, :3])})
    return {
        "scene": {"name": scene.name, "n_frames": scene.n_frames, "n_points": n_p,
                  "d_m": round(float(scene.d_m), 3)},
        "frames": frames,
        "every": k,
        "n_points_shown": int(len(idx)),
        "quant": quant,
        "cloud": cloud,
        "tool_tip": _round(scene.tool_tip[frames]),
        "wall": {"x": _round(g), "y": _round(g),
                 "base": [[None if np.isnan(v) else round(float(v), 2) for v in row]
                          for row in base],
                 "offset": _round(scene.wall_offset[frames], 3)},
        "max_cameras": max(rr["n_cameras"] for rr in run_out),
        "runs": run_out,
        "goals": goal_out,
        "palette": list(PALETTE),
    }

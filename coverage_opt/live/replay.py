"""Replays: a recorded stream fed to a :class:`~coverage_opt.live.LivePlanner` at
wall-clock rate, and the run file it leaves (:class:`LiveRun`).

:func:`replay` is what ``coverage-opt live`` does. The source is any iterable of
:class:`~coverage_opt.live.frames.LiveFrame`: :func:`scene_frames` (a scene's frames
at a frame rate), :func:`cloud_frames` (a folder of cloud files) or
:func:`coverage_opt.live.bags.bag_frames` (a ROS bag). Each frame is handed to the
planner when the wall clock reaches its stamp (``speed`` times faster; ``speed=None``
does not wait, for tests); a planner that falls behind is not waited for either,
and the lag is recorded.

The run is measured after the replay, on the frames as they came (so the metrics
take no time from the loop): the ``coverage-opt/run@1`` object of
``coverage-opt interpolate`` (``plot``, ``view`` and ``export-poses`` read it), its
``step_time_s`` being each frame's decision latency, plus a ``live`` block: the
stamps, latency, deadline misses, goal updates and goal ages of every frame.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel, Wall
from coverage_opt.interpolation.run import Run
from coverage_opt.live.frames import LiveFrame
from coverage_opt.live.planner import DEFAULT_DEADLINE_S, DEFAULT_RATE, GoalPolicy, LivePlanner
from coverage_opt.validation import check_int, check_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from problems.formats import DroppedPoints
    from problems.scenes import Scene

__all__ = ["scene_frames", "cloud_frames", "replay", "LiveRun", "load_live_run",
           "parse_frames", "LIVE_FIELDS"]

#: The per-frame series of a run's ``live`` block.
LIVE_FIELDS = ("stamps", "latency_s", "late", "goal_age_s", "lag_s")
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


def parse_frames(text: str | None, n_frames: int | None = None) -> tuple[int, int | None]:
    """``"A:B"`` as ``(A, B)`` (B None: to the end), checked against ``n_frames``.

    Parameters
    ----------
    text : str or None
        ``A:B``, ``A:`` or ``:B`` (None: every frame).
    n_frames : int, optional
        Frames of the source, when known.

    Returns
    -------
    tuple
        ``(first, stop)``, ``stop`` exclusive or None.

    Raises
    ------
    InvalidParameterError
        For text that is not ``A:B`` with ``0 <= A < B``.

    Examples
    --------
    >>> parse_frames("10:40"), parse_frames(None), parse_frames("5:")
    ((10, 40), (0, None), (5, None))
    """
    if text is None:
        return 0, n_frames
    parts = str(text).split(":")
    if len(parts) != 2:
        raise InvalidParameterError(f"frames must be A:B, got {text!r}")
    try:
        a = int(parts[0]) if parts[0].strip() else 0
        b = int(parts[1]) if parts[1].strip() else None
    except ValueError:
        raise InvalidParameterError(f"frames must be A:B with integers, got {text!r}") from None
    if a < 0 or (b is not None and b <= a):
        raise InvalidParameterError(f"frames must be A:B with 0 <= A < B, got {text!r}")
    if n_frames is not None:
        if a >= n_frames:
            raise InvalidParameterError(f"frames {text!r} start past the source's {n_frames} "
                                        "frames")
        b = n_frames if b is None else min(b, n_frames)
    return a, b


def scene_frames(scene: Scene, *, rate: float = DEFAULT_RATE, first: int = 0,
                 stop: int | None = None) -> Iterator[LiveFrame]:
    """A scene's frames as a stream, stamped ``(f - first) / rate`` seconds.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The frames (points, normals, tool tip, wall offset).
    rate : float
        Frames per second.
    first, stop : int
        The frames ``first .. stop - 1`` (stop None: to the end).

    Yields
    ------
    LiveFrame
        One frame, normals included.

    Examples
    --------
    >>> from problems import make_scene
    >>> [round(f.stamp, 3) for f in scene_frames(make_scene(frames=3, points=50), rate=10)]
    [0.0, 0.1, 0.2]
    """
    rate = check_number(rate, "rate", min=0, min_open=True)
    stop = scene.n_frames if stop is None else min(int(stop), scene.n_frames)
    for f in range(int(first), stop):
        yield LiveFrame(scene.points[f], scene.tool_tip[f], (f - first) / rate,
                        normals=scene.normals[f], wall_offset=float(scene.wall_offset[f]),
                        stamp_ns=int(round((f - first) * 1e9 / rate)))


def cloud_frames(clouds: str | os.PathLike[str], *, rate: float = DEFAULT_RATE,
                 units: str | None = None, first: int = 0, stop: int | None = None,
                 tool_track: str | os.PathLike[str] | None = None, strict: bool = False,
                 report: Callable[[DroppedPoints], object] | None = None,
                 ) -> Iterator[LiveFrame]:
    """A folder (or glob) of cloud files as a stream, one file a frame, read lazily.

    Frames are the files in natural name order (as ``coverage-opt scene --clouds``
    orders them), stamped ``(f - first) / rate`` seconds; the unit is resolved on the
    first frame (:func:`problems.formats.resolve_units`); a file without normals
    leaves them to the planner's estimate. The tool tip is the tool track's row of
    the frame, or the frame's centroid.

    Parameters
    ----------
    clouds : str or path-like
        A folder or a glob pattern of cloud files.
    rate : float
        Frames per second.
    units : {None, "mm", "m", "auto"}
        The clouds' unit.
    first, stop : int
        The frames ``first .. stop - 1``.
    tool_track : path-like, optional
        A tool track CSV (``frame, x, y, z``; in the clouds' unit).
    strict : bool
        Refuse a point with a NaN or infinite value instead of dropping it (see
        :func:`problems.formats.load_cloud`).
    report : callable, optional
        Called with a :class:`~problems.formats.DroppedPoints` for each file that had
        points dropped.

    Yields
    ------
    LiveFrame
        One frame (normals None when the file has none).
    """
    from problems.formats import read_cloud, read_tool_track, resolve_units, sequence_files

    rate = check_number(rate, "rate", min=0, min_open=True)
    files = sequence_files(clouds)
    stop = len(files) if stop is None else min(int(stop), len(files))
    factor = None
    tips = None
    for f in range(int(first), stop):
        points, normals = read_cloud(files[f], strict=strict, report=report)
        if factor is None:
            _, factor = resolve_units(files[f], points, units)
            if tool_track is not None:
                tips = read_tool_track(tool_track, len(files), factor)[0]
        points = points * factor
        tip = points.mean(axis=0) if tips is None else tips[f]
        yield LiveFrame(points, tip, (f - first) / rate, normals=normals,
                        stamp_ns=int(round((f - first) * 1e9 / rate)),
                        meta={"file": str(files[f])})


class LiveRun(Run):
    """A live run: the ``coverage-opt/run@1`` object with its ``live`` block.

    Everything of :class:`~coverage_opt.interpolation.run.Run`, plus the record of the
    live loop.

    Parameters
    ----------
    data : dict
        A run object with a ``live`` block (what :func:`replay` builds).
    path : str or Path
        How errors name the source.

    Raises
    ------
    InvalidFileError
        When ``data`` is not a valid run or lacks its ``live`` block.
    """

    def __init__(self, data: dict[str, Any], path: str | os.PathLike[str] = "<run>"):
        super().__init__(data, path)
        live = self._data.get("live")
        if not isinstance(live, dict):
            raise InvalidFileError(path, "a live run needs its field 'live'")
        for key in LIVE_FIELDS:
            v = live.get(key)
            if not isinstance(v, list) or len(v) != self.n_frames:
                raise InvalidFileError(path, f"field 'live.{key}' must be a list of "
                                             f"{self.n_frames} values")

    @property
    def live(self) -> dict[str, Any]:
        """The ``live`` block (a copy)."""
        return dict(self._data["live"])

    @property
    def latency_s(self) -> np.ndarray:
        """Seconds from a frame's arrival to its command, per frame."""
        return np.asarray(self._data["live"]["latency_s"], dtype=float)

    @property
    def late(self) -> np.ndarray:
        """Whether each frame's decision missed the deadline (bool)."""
        return np.asarray(self._data["live"]["late"], dtype=bool)

    @property
    def deadline_misses(self) -> int:
        """Frames whose decision missed the deadline (stay was commanded)."""
        return int(self._data["live"]["deadline_misses"])

    @property
    def goal_updates(self) -> list[dict[str, Any]]:
        """One entry per goal handed over: the frame it was handed over on, the frame
        it was solved for, its age then, the solve's seconds and objective."""
        return [dict(u) for u in self._data["live"]["goal_updates"]]

    @property
    def goal_age_s(self) -> np.ndarray:
        """Per frame, its stamp less that of the frame its goal was solved for (NaN
        while there was none)."""
        return np.array([np.nan if a is None else a for a in self._data["live"]["goal_age_s"]],
                        dtype=float)

    @property
    def stamps(self) -> np.ndarray:
        """The frames' stamps (s)."""
        return np.asarray(self._data["live"]["stamps"], dtype=float)


def load_live_run(path: str | os.PathLike[str]) -> LiveRun:
    """Read the run file of ``coverage-opt live`` (:meth:`LiveRun.save`).

    Parameters
    ----------
    path : str or Path
        The run file.

    Returns
    -------
    LiveRun
        The run with its live record.

    Raises
    ------
    InvalidFileError
        When the file is not a run file or has no ``live`` block.
    """
    from coverage_opt.io import RUN_SCHEMA, read_json

    return LiveRun(read_json(path, RUN_SCHEMA), path)


def _source_units(scene_info: Any) -> str:
    """The recording's unit of a run's ``scene`` block (its metadata's ``units``)."""
    meta = scene_info.get("metadata") if isinstance(scene_info, dict) else None
    unit = meta.get("units") if isinstance(meta, dict) else None
    return unit if unit in ("mm", "m") else "mm"


def _run_object(planner: LivePlanner, frames: list[LiveFrame], lags: list[float],
                info: dict[str, Any]) -> dict[str, Any]:
    """The run@1 object of a replay, with the ``live`` block."""
    from coverage_opt.interpolation.moves import at_goal, pose_error
    from coverage_opt.io import RUN_SCHEMA, camera_to_dict
    from coverage_opt.scoring import frame_metrics

    cmds = planner.record.commands
    n_f = len(cmds)
    d_m = float(planner.d_m) if planner.d_m is not None else 1.0
    series: dict[str, list[float]] = {k: [] for k in ("vr", "v", "r", "w", "reconstructed")}
    for c, fr in zip(cmds, frames, strict=True):
        met = frame_metrics(c.poses, fr.points, fr.normals, fr.tool_tip, d_m, planner.camera,
                            planner.eps)
        for k in series:
            series[k].append(met[k])
    goal = planner.goal
    steps = planner._steps
    poses = np.array([c.poses for c in cmds])
    reached_at = [bool(np.all(at_goal(p, goal, steps))) for p in poses]
    reached = reached_at[-1]
    goal_frame = None
    if reached:
        goal_frame = n_f - 1
        while goal_frame > 0 and reached_at[goal_frame - 1]:
            goal_frame -= 1
    latency = [float(c.latency_s) for c in cmds]
    last = frames[-1]
    rec = planner.record
    pol = planner.goal_policy
    ages = [c.goal_age_s for c in cmds]
    known = [a for a in ages if a is not None]
    return {
        "schema": RUN_SCHEMA,
        "method": planner.method,
        "n_frames": n_f,
        "n_cameras": int(poses.shape[1]),
        "poses": poses.tolist(),
        "actions": [int(c.action) for c in cmds],
        **series,
        "step_time_s": latency,
        "summary": {
            "mean_vr": float(np.mean(series["vr"])),
            "aggregate_reconstructed": int(np.sum(series["reconstructed"])),
            "goal_reached": reached,
            "goal_frame": goal_frame,
            "final_pose_error": float(np.max(pose_error(
                poses[-1], planner.wall.place(goal, last.wall_offset), d_m))),
            "median_step_time_s": float(np.median(latency)),
            "illegal_actions": int(sum(c.refused for c in cmds)),
            "reset_time_s": float(rec.startup_s),
            "causal": True,
            "deadline_misses": int(planner.deadline_misses),
            "goal_updates": len(rec.goal_updates),
        },
        "start": planner.start.tolist(),
        "goal": goal.tolist(),
        "d_m": d_m,
        "camera": camera_to_dict(planner.camera),
        "source_units": _source_units(info["scene"]),
        "scene": info.pop("scene"),
        "live": {
            "deadline_s": planner.deadline_s,
            "rate_hz": planner.rate,
            "goal_policy": {"method": pol.method, "solver": pol.solver, "every_s": pol.every_s,
                            "max_iter": pol.max_iter, "initial": pol.initial,
                            "warm_start": pol.warm_start, "process": pol.process,
                            "niceness": pol.niceness},
            "stamps": [float(c.stamp) for c in cmds],
            "stamps_ns": [fr.stamp_ns for fr in frames],
            "latency_s": latency,
            "late": [bool(c.late) for c in cmds],
            "refused": [bool(c.refused) for c in cmds],
            "goal_age_s": ages,
            "prep_s": [float(c.prep_s) for c in cmds],
            "lag_s": [float(v) for v in lags],
            "deadline_misses": int(planner.deadline_misses),
            "busy_frames": int(rec.busy_frames),
            "goal_updates": rec.goal_updates,
            "max_goal_age_s": float(max(known)) if known else None,
            "normals_estimated": int(rec.normals_estimated),
            "dropped_points": int(rec.dropped_points),
            "startup_s": float(rec.startup_s),
            "worker_start_s": float(rec.worker_start_s),
            **info,
        },
    }


def replay(source: Iterable[LiveFrame] | Scene, *, method: Any = "rh",
           start: ArrayLike | None = None, goal: GoalPolicy | None = None,
           deadline_s: float = DEFAULT_DEADLINE_S, rate: float = DEFAULT_RATE,
           speed: float | None = 1.0, camera: CameraModel = _DEFAULT_CAMERA,
           wall: Wall | None = None, d_m: float | None = None, causal_mode: bool = False,
           seed: int | None = None, frames: str | None = None, max_frames: int | None = None,
           scene_info: dict[str, Any] | None = None,
           progress: bool | None = None, on_command: Any = None,
           scene_out: str | os.PathLike[str] | None = None, **options: Any) -> LiveRun:
    """Replay a stream through a :class:`~coverage_opt.live.LivePlanner`: what
    ``coverage-opt live`` does.

    Parameters
    ----------
    source : iterable of LiveFrame, or Scene
        The frames in order (:func:`scene_frames`, :func:`cloud_frames`,
        :func:`coverage_opt.live.bags.bag_frames`), or a scene (its frames at
        ``rate``, the wall and the scene's record taken from it).
    method : str or Interpolator
        The fast loop's interpolator (causal; see ``causal_mode``).
    start : array_like (N_C, 5), optional
        Start poses (default: Table 1 initial).
    goal : GoalPolicy, optional
        The slow loop (default: local goal with hybrid every second).
    deadline_s : float
        The per-frame decision deadline (s).
    rate : float
        Frame rate (Hz) of a scene source, and the planner's nominal rate.
    speed : float or None
        Replay ``speed`` times faster than the stamps say; None: do not wait for the
        stamps at all (the goal worker then lags behind in frames; for tests).
    camera : CameraModel
        The camera model.
    wall : Wall, optional
        The wall (default: the scene's, else ``Wall()``).
    d_m : float, optional
        The scene size D_M (default: the first frame's).
    causal_mode : bool
        Build a method that reads future frames in its causal mode.
    seed : int, optional
        Passed to the interpolator and the goal solves.
    frames : str, optional
        ``"A:B"``: replay the frames A to B - 1 of a scene source (others: slice the
        iterable).
    max_frames : int, optional
        Stop after this many frames.
    scene_info : dict, optional
        The run's ``scene`` field (default: the scene's name and metadata, or
        ``{"name": "live"}``).
    progress : bool, optional
        A progress bar on stderr; None: only when stderr is a terminal.
    on_command : callable, optional
        Called as ``on_command(frame, command)`` after each frame (outside the
        deadline; the bag writer and the Rerun logger use it).
    scene_out : str or Path, optional
        Also write the frames replayed as a scene file (every frame resampled to the
        first frame's point count, as :func:`problems.sequences.scene_from_clouds`
        does) and name it in the run, so that ``coverage-opt plot`` and ``view`` find
        the frames of a replayed bag or folder.
    **options
        Keyword arguments of the interpolator's constructor.

    Returns
    -------
    LiveRun
        The run; :meth:`~coverage_opt.interpolation.run.Run.save` writes the file
        ``coverage-opt live -o`` writes.

    Raises
    ------
    InvalidParameterError
        For an empty source, a non-causal method or bad parameters.

    Examples
    --------
    >>> from problems import make_scene
    >>> run = replay(make_scene(frames=6, points=120), method="st", speed=None,
    ...              goal=GoalPolicy(every_s=None, initial="start"), deadline_s=1.0)
    >>> run.n_frames, run.deadline_misses, len(run.latency_s)
    (6, 0, 6)
    """
    from coverage_opt.progress import show_progress
    from problems.scenes import Scene

    if speed is not None:
        speed = check_number(speed, "speed", min=0, min_open=True)
    if max_frames is not None:
        check_int(max_frames, "max_frames", min=1)
    first = 0
    if isinstance(source, Scene):
        scene = source
        first, stop = parse_frames(frames, scene.n_frames)
        wall = scene.wall if wall is None else wall
        if scene_info is None:
            scene_info = {"name": scene.name, "metadata": dict(scene.metadata or {})}
        it: Iterable[LiveFrame] = scene_frames(scene, rate=rate, first=first, stop=stop)
    else:
        it = source
        if frames is not None:
            import itertools

            first, stop = parse_frames(frames)
            it = itertools.islice(it, first, stop)
    if max_frames is not None:
        import itertools

        it = itertools.islice(it, int(max_frames))
    info: dict[str, Any] = {"scene": scene_info or {"name": "live", "metadata": {}},
                            "first_frame": int(first), "speed": speed,
                            "realtime": speed is not None}
    kept: list[LiveFrame] = []
    lags: list[float] = []
    bar = None
    if show_progress(progress):
        from tqdm import tqdm

        bar = tqdm(desc=f"live {method if isinstance(method, str) else method.name}",
                   unit="frame")
    with LivePlanner(camera=camera, wall=wall, start=start, method=method, goal=goal,
                     deadline_s=deadline_s, rate=rate, d_m=d_m, causal_mode=causal_mode,
                     seed=seed, **options) as planner:
        t0: float | None = None
        s0 = 0.0
        for fr in it:
            if speed is not None and t0 is not None:
                now = time.perf_counter()
                due = t0 + (fr.stamp - s0) / speed
                if due > now:
                    time.sleep(due - now)
                    now = time.perf_counter()
                lags.append(max(now - due, 0.0))
            else:
                lags.append(0.0)
            cmd = planner.step(fr)
            if t0 is None:  # the clock starts once the planner has started up
                t0, s0 = time.perf_counter(), fr.stamp
            kept.append(fr)
            if on_command is not None:
                on_command(fr, cmd)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if not kept:
            raise InvalidParameterError("the source has no frames")
        if scene_out is not None:
            info["scene"] = _save_frames(kept, planner.wall, scene_out, seed or 0)
        data = _run_object(planner, kept, lags, info)
    return LiveRun(data)


def _save_frames(frames: list[LiveFrame], wall: Wall, path: str | os.PathLike[str],
                 seed: int) -> dict[str, Any]:
    """Write the frames as a scene file; the run's ``scene`` field naming it."""
    from pathlib import Path

    from problems.scenes import Scene, save_scene
    from problems.sequences import resample

    n = frames[0].n_points
    idx = [resample(f.n_points, n, seed, t) for t, f in enumerate(frames)]
    tips = np.array([f.tool_tip for f in frames])
    vel = np.vstack([np.diff(tips, axis=0), np.zeros((1, 3))]) if len(frames) > 1 else \
        np.zeros((1, 3))
    meta = {"source": "live replay", "points": n, "seed": int(seed), "point_identity": False}
    scene = Scene(np.array([f.points[i] for f, i in zip(frames, idx)]),
                  np.array([f.normals[i] for f, i in zip(frames, idx)]), tips, vel,
                  np.zeros((len(frames), 2)), np.array([f.wall_offset for f in frames]),
                  wall=wall, name="recorded", metadata=meta)
    save_scene(scene, path)
    return {"name": "recorded", "path": str(Path(path).resolve()), "metadata": meta}



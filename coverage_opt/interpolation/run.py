"""Interpolation from Python: :func:`interpolate` returns a :class:`Run`; run files.

:func:`interpolate` is what ``coverage-opt interpolate`` does, as a function: the same
default start poses (Table 1 initial, on the scene's wall), the same default goal
(:func:`default_goal`: goal poses solved for the run's last frame from the start
poses with hybrid), the same run. :meth:`Run.save` writes the file the command's
``-o`` writes (the command calls it) and :func:`load_run` reads it back.
:func:`~coverage_opt.interpolation.base.run_interpolation` stays the low-level loop
that returns the ``coverage-opt/run@1`` object as a dict.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import CameraModel
from coverage_opt.interpolation.base import Interpolator, run_interpolation
from coverage_opt.progress import show_progress as _want_progress
from coverage_opt.validation import check_int

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from coverage_opt.goal.local import GoalResult
    from problems.scenes import Scene

__all__ = ["Run", "interpolate", "default_goal", "load_run", "check_run",
           "RUN_SERIES", "RUN_SUMMARY"]

#: The per-frame series of a run file (one number per frame each).
RUN_SERIES = ("vr", "v", "r", "w", "reconstructed", "step_time_s")
#: The fields every run file's ``summary`` holds.
RUN_SUMMARY = ("mean_vr", "aggregate_reconstructed", "goal_reached", "goal_frame",
               "final_pose_error", "median_step_time_s")


def check_run(data: Any, path: str | os.PathLike[str] = "<run>") -> dict[str, Any]:
    """Check a ``coverage-opt/run@1`` object: the fields the figures and :class:`Run` use.

    Parameters
    ----------
    data : object
        A parsed run object.
    path : str or Path
        How errors name the source.

    Returns
    -------
    dict
        ``data`` itself.

    Raises
    ------
    InvalidFileError
        When a field lacks or has the wrong type or shape.
    """
    from coverage_opt.io import RUN_SCHEMA, number_array

    if not isinstance(data, dict):
        raise InvalidFileError(path, "a run must be a JSON object")
    if data.get("schema", RUN_SCHEMA) != RUN_SCHEMA:
        raise InvalidFileError(path, f"schema is {data['schema']!r}, expected {RUN_SCHEMA!r}")
    for key in ("method", "n_frames", "poses", "actions", "summary", "start", "goal",
                *RUN_SERIES):
        if key not in data:
            raise InvalidFileError(path, f"missing field {key!r}")
    if not isinstance(data["method"], str):
        raise InvalidFileError(path, "field 'method' must be a string")
    n_f = check_int(data["n_frames"], "field 'n_frames'", min=1,
                    error=lambda msg: InvalidFileError(path, msg))
    poses = number_array(data["poses"], "poses", path)
    start = number_array(data["start"], "start", path)
    goal = number_array(data["goal"], "goal", path)
    if poses.ndim != 3 or poses.shape[0] != n_f or poses.shape[2] != 5:
        raise InvalidFileError(path, f"field 'poses' must have shape [{n_f}][N_C][5], got "
                                     f"{list(poses.shape)}")
    if start.shape != poses.shape[1:] or goal.shape != poses.shape[1:]:
        raise InvalidFileError(path, "fields 'start' and 'goal' must have shape [N_C][5]")
    for key in ("actions", *RUN_SERIES):
        v = data[key]
        if not isinstance(v, list) or len(v) != n_f:
            raise InvalidFileError(path, f"field {key!r} must be a list of {n_f} numbers")
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise InvalidFileError(path, f"field {key!r} must be a list of numbers") from None
        if arr.ndim != 1 or not np.all(np.isfinite(arr)):
            raise InvalidFileError(path, f"field {key!r} must be a list of finite numbers")
    if not isinstance(data["summary"], dict):
        raise InvalidFileError(path, "field 'summary' must be an object")
    for key in RUN_SUMMARY:
        if key not in data["summary"]:
            raise InvalidFileError(path, f"summary lacks {key!r}")
    _check_run_scene(data.get("scene"), path)
    return data


def _check_run_scene(info: Any, path: str | os.PathLike[str]) -> None:
    """The ``scene`` field of a run: an object naming a file or a built-in scene."""
    if info is None:
        return
    if not isinstance(info, dict):
        raise InvalidFileError(path, "field 'scene' must be an object")
    for key in ("path", "name"):
        if info.get(key) is not None and not isinstance(info[key], str):
            raise InvalidFileError(path, f"field 'scene.{key}' must be a string")
    meta = info.get("metadata")
    if meta is None:
        return
    if not isinstance(meta, dict):
        raise InvalidFileError(path, "field 'scene.metadata' must be an object")
    for key in ("seed", "frames", "points"):
        v = meta.get(key)
        if v is not None:
            check_int(v, f"field 'scene.metadata.{key}'", min=0,
                      error=lambda msg: InvalidFileError(path, msg[:200]))


class Run:
    """One interpolation run: the ``coverage-opt/run@1`` object with its metrics as
    attributes.

    :func:`interpolate` makes one, :func:`load_run` reads one; the attributes are read
    from the run object, which :meth:`to_dict` returns and :meth:`save` writes.

    Parameters
    ----------
    data : dict
        A ``coverage-opt/run@1`` object (what
        :func:`~coverage_opt.interpolation.base.run_interpolation` returns); checked
        (:func:`check_run`) and copied.
    path : str or Path
        How errors name the source.

    Raises
    ------
    InvalidFileError
        When ``data`` is not a valid run object.

    Examples
    --------
    >>> from problems import make_scene
    >>> run = interpolate(make_scene(frames=6, points=150), "st", goal="table1")
    >>> run.method, run.n_frames, run.vr.shape, run.goal_reached
    ('st', 6, (6,), False)
    """

    def __init__(self, data: dict[str, Any], path: str | os.PathLike[str] = "<run>"):
        self._data: dict[str, Any] = copy.deepcopy(check_run(data, path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], path: str | os.PathLike[str] = "<run>") -> Run:
        """The run of a ``coverage-opt/run@1`` object (checked, copied).

        Parameters
        ----------
        data : dict
            The run object (:meth:`to_dict`, or a parsed run file).
        path : str or Path
            How errors name the source.

        Returns
        -------
        Run
            The run.
        """
        return cls(data, path)

    def to_dict(self) -> dict[str, Any]:
        """The ``coverage-opt/run@1`` object (a copy): what :meth:`save` writes.

        Returns
        -------
        dict
            The run object: per-frame poses, actions and metrics, the summary, the
            start and goal poses and the scene.
        """
        return copy.deepcopy(self._data)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the run file, atomically: exactly what ``coverage-opt interpolate -o``
        writes (:func:`load_run` reads it back).

        Parameters
        ----------
        path : str or Path
            The file to write.
        """
        from coverage_opt.io import write_json

        write_json(path, self._data)

    @property
    def method(self) -> str:
        """The interpolator's name."""
        return str(self._data["method"])

    @property
    def n_frames(self) -> int:
        """Number of frames run."""
        return int(self._data["n_frames"])

    @property
    def vr(self) -> np.ndarray:
        """Normalised VR score per frame, shape ``(n_frames,)``."""
        return np.asarray(self._data["vr"], dtype=float)

    @property
    def reconstructed(self) -> np.ndarray:
        """Points seen well by at least two cameras, per frame (int)."""
        return np.asarray(self._data["reconstructed"], dtype=np.int64)

    @property
    def decision_time_s(self) -> np.ndarray:
        """Seconds the interpolator took to choose each frame's action (the file's
        ``step_time_s``)."""
        return np.asarray(self._data["step_time_s"], dtype=float)

    @property
    def goal_reached(self) -> bool:
        """Every camera is at its goal after the last frame."""
        return bool(self._data["summary"]["goal_reached"])

    @property
    def goal_frame(self) -> int | None:
        """The first frame after which every camera was at its goal (None: not reached)."""
        g = self._data["summary"]["goal_frame"]
        return None if g is None else int(g)

    @property
    def poses(self) -> np.ndarray:
        """The poses after each frame's action, shape ``(n_frames, N_C, 5)``."""
        return np.asarray(self._data["poses"], dtype=float)

    @property
    def actions(self) -> np.ndarray:
        """The action of each frame (``camera * 8 + move``, -1 none)."""
        return np.asarray(self._data["actions"], dtype=np.int64)

    @property
    def start(self) -> np.ndarray:
        """The start poses ``(N_C, 5)``."""
        return np.asarray(self._data["start"], dtype=float)

    @property
    def goal(self) -> np.ndarray:
        """The goal poses ``(N_C, 5)``."""
        return np.asarray(self._data["goal"], dtype=float)

    @property
    def summary(self) -> dict[str, Any]:
        """The run's summary (a copy): ``mean_vr``, ``aggregate_reconstructed``,
        ``goal_reached``, ``goal_frame``, ``final_pose_error``, ``median_step_time_s``
        and more."""
        return dict(self._data["summary"])

    def __eq__(self, other: object) -> bool:
        """Runs are equal when their run objects are.

        Parameters
        ----------
        other : object
            Another run.

        Returns
        -------
        bool
            True for a :class:`Run` with an equal run object.
        """
        if not isinstance(other, Run):
            return NotImplemented
        return self._data == other._data

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        """One line: method, frames, mean VR and whether the goal was reached.

        Returns
        -------
        str
            The line.
        """
        s = self._data["summary"]
        reached = (f"goal reached at frame {s['goal_frame']}" if s["goal_reached"]
                   else "goal not reached")
        return (f"Run(method={self.method!r}, n_frames={self.n_frames}, "
                f"mean_vr={float(s['mean_vr']):.4f}, {reached})")


def load_run(path: str | os.PathLike[str]) -> Run:
    """Read a run file: what :meth:`Run.save` and ``coverage-opt interpolate -o`` write.

    Parameters
    ----------
    path : str or Path
        The ``coverage-opt/run@1`` file.

    Returns
    -------
    Run
        The run; ``load_run(p).to_dict()`` is the file's object.

    Raises
    ------
    InvalidFileError
        When the file is not a run file, or a field lacks or has the wrong shape.
    """
    from coverage_opt.io import RUN_SCHEMA, read_json

    return Run(read_json(path, RUN_SCHEMA), path)




def default_goal(scene: Scene, start: ArrayLike | None = None, *,
                 n_frames: int | None = None, progress: bool | None = None,
                 camera: CameraModel | None = None) -> GoalResult:
    """The default goal of :func:`interpolate` and ``coverage-opt interpolate``: goal
    poses for the run's last frame, solved from the start poses with hybrid.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The scene of the run.
    start : array_like (N_C, 5), optional
        The start poses (default: the Table 1 initial poses on the scene's wall).
    n_frames : int, optional
        Frames of the run (default: all of the scene's); the goal is for frame
        ``n_frames - 1``.
    progress : bool, optional
        A progress bar on stderr; None: only when stderr is a terminal.
    camera : CameraModel, optional
        The camera model of the goal's instances (default ``CameraModel()``).

    Returns
    -------
    GoalResult
        :func:`coverage_opt.goal.find_goal_poses` ``(scene, n_frames - 1, start,
        solver="hybrid")``.
    """
    from coverage_opt.goal.dispatch import find_goal_poses
    from problems.instances import InstanceConfig
    from problems.table1 import initial_poses

    n_f = scene.n_frames if n_frames is None else check_int(
        n_frames, "n_frames", min=1, max=scene.n_frames)
    poses = initial_poses(scene.wall) if start is None else start
    config = None if camera is None else InstanceConfig(camera=camera)
    return find_goal_poses(scene, n_f - 1, poses, solver="hybrid", config=config,
                           progress=_want_progress(progress))


def _goal_poses(scene: Scene, goal: Any, start: np.ndarray, n_frames: int | None,
                progress: bool, camera: CameraModel | None = None) -> np.ndarray:
    from coverage_opt.goal.local import GoalResult
    from problems.table1 import goal_poses

    if goal is None:
        return np.asarray(default_goal(scene, start, n_frames=n_frames,
                                       progress=progress, camera=camera).poses, dtype=float)
    if isinstance(goal, GoalResult):
        return np.asarray(goal.poses, dtype=float)
    if isinstance(goal, str):
        if goal != "table1":
            raise InvalidParameterError(
                f"goal must be None, 'table1', poses (N_C, 5) or a GoalResult, got "
                f"{goal!r} (a goal file: pass load_goal(path) or load_poses(path))")
        return goal_poses(scene.wall)
    return np.asarray(goal, dtype=float)


def interpolate(scene: Scene, method: str | Interpolator, *, start: ArrayLike | None = None,
                goal: ArrayLike | GoalResult | str | None = None, n_frames: int | None = None,
                seed: int | None = None, progress: bool | None = None,
                scene_path: str | os.PathLike[str] | None = None,
                camera: CameraModel | None = None, **options: Any) -> Run:
    """Move the cameras from start to goal poses, one step a frame: what
    ``coverage-opt interpolate`` does.

    Parameters
    ----------
    scene : problems.scenes.Scene
        The frames and the breathing wall.
    method : str or Interpolator
        A registered name (``"st"``, ``"rh"``, ... :func:`interpolator_names`; built
        with ``options``) or an interpolator object.
    start : array_like (N_C, 5), optional
        Start poses (default: the Table 1 initial poses on the scene's wall).
    goal : array_like (N_C, 5) or GoalResult or "table1", optional
        Goal poses, a :class:`~coverage_opt.goal.GoalResult` (its poses), or
        ``"table1"`` for the paper's Table 1 goal poses. Default: :func:`default_goal`,
        goal poses solved for the run's last frame from the start poses with hybrid,
        as the command does without ``--goal``.
    n_frames : int, optional
        Frames to run, in ``[1, scene.n_frames]`` (default: all).
    seed : int, optional
        Passed to the interpolator's reset.
    progress : bool, optional
        Progress bars on stderr (the goal's solve and the run); None: only when
        stderr is a terminal.
    scene_path : str or Path, optional
        The file ``scene`` was loaded from, recorded in the run (``scene.path``,
        resolved) so that ``coverage-opt plot`` and ``view`` find the scene.
    camera : CameraModel, optional
        The camera model the run is scored and planned with (default
        ``CameraModel()``, the cone; a
        :class:`~coverage_opt.geometry.PinholeCamera` for a camera with an image).
        The default goal is solved with it too.
    **options
        Keyword arguments of the interpolator's constructor (``method`` a name only).

    Returns
    -------
    Run
        The run; :meth:`Run.save` writes the file ``coverage-opt interpolate -o``
        writes.

    Raises
    ------
    InvalidParameterError
        For options with an interpolator object, a goal of another kind, start and
        goal poses of different shapes, or ``n_frames`` out of range.

    Examples
    --------
    >>> from problems import make_scene
    >>> scene = make_scene(frames=8, points=150)
    >>> run = interpolate(scene, "st", goal="table1", n_frames=4)
    >>> run.n_frames, len(run.decision_time_s)
    (4, 4)
    """
    from coverage_opt.interpolation.registry import make_interpolator
    from problems.table1 import initial_poses

    if isinstance(method, str):
        interp = make_interpolator(method, **options)
    elif isinstance(method, Interpolator):
        if options:
            raise InvalidParameterError(
                f"options {sorted(options)} apply only to a method given by name; "
                "pass them to the interpolator's constructor")
        interp = method
    else:
        raise InvalidParameterError(
            "method must be an interpolator name (see interpolator_names()) or an "
            f"Interpolator, got {type(method).__name__}")
    if n_frames is not None:
        check_int(n_frames, "n_frames", min=1, max=scene.n_frames)
    show = _want_progress(progress)
    first = (initial_poses(scene.wall) if start is None
             else np.asarray(start, dtype=float))
    end = _goal_poses(scene, goal, first, n_frames, show, camera)
    if first.shape != end.shape:
        raise InvalidParameterError(
            f"start poses have shape {first.shape} but goal poses {end.shape}")
    data = run_interpolation(interp, scene, first, end, n_frames=n_frames, seed=seed,
                             progress=show,
                             camera=CameraModel() if camera is None else camera)
    if scene_path is not None:
        data["scene"]["path"] = str(Path(scene_path).resolve())
    return Run(data)

"""The interpolator protocol and the run loop.

Interpolators only choose actions (:mod:`coverage_opt.interpolation.moves`: one
camera, one unit step, or -1 for none); :func:`run_interpolation` steps them through
the stepping core (:class:`~coverage_opt.interpolation.core.Stepper`, shared with the
RL environment), which applies the action if legal and keeps z on the breathing wall,
measures the run metrics on every frame and times each decision (the interpolation
and metrics conventions of the documentation).

The names of the moves and the legality rules are importable from here as well
(``Steps``, ``apply_action``, ``legal_mask``, ``steps_to_goal``, ``at_goal``, ...).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel
from coverage_opt.interpolation.core import (
    Stepper,
    action_poses,
    apply_action,
    is_legal,
    legal_mask,
)
from coverage_opt.interpolation.moves import (
    MOVE_NAMES,
    N_MOVES,
    Steps,
    at_goal,
    move_delta,
    move_index,
    pose_error,
    steps_to_goal,
)
from coverage_opt.progress import show_progress as _want_progress
from coverage_opt.scoring import frame_metrics
from coverage_opt.validation import check_int

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from problems.scenes import Scene

__all__ = [
    "MOVE_NAMES", "N_MOVES", "Steps", "move_delta", "apply_action", "is_legal",
    "at_goal", "steps_to_goal", "pose_error", "Interpolator", "run_interpolation",
    "InterpolationContext", "action_poses", "legal_mask", "move_index",
]

_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


@dataclass
class InterpolationContext:
    """What an interpolator is told at reset.

    :func:`run_interpolation` builds it: the scene, the start poses (z on the first
    frame's wall), the goal poses, the unit steps, the camera model, the number of
    frames and the weight cap ``eps``.

    Examples
    --------
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=5, points=100)
    >>> ctx = InterpolationContext(scene, initial_poses(), goal_poses(),
    ...                            Steps.for_scene(scene), CameraModel(), scene.n_frames)
    >>> ctx.n_frames, ctx.eps
    (5, 10.0)
    """

    scene: object
    start: np.ndarray
    goal: np.ndarray
    steps: Steps
    camera: CameraModel
    n_frames: int
    eps: float = 10.0


class Interpolator:
    """Base class of interpolators (found through ``coverage_opt.interpolators``).

    Subclasses set ``name`` and implement :meth:`act`; :meth:`reset` is called once
    per run before the first frame.

    Examples
    --------
    An interpolator that always moves camera 0 toward -x:

    >>> from problems import goal_poses, initial_poses, make_scene
    >>> class Drift(Interpolator):
    ...     name = "drift"
    ...     def act(self, frame, poses):
    ...         return move_index(0, -1)
    >>> scene = make_scene(frames=4, points=100)
    >>> run = run_interpolation(Drift(), scene, initial_poses(), goal_poses())
    >>> run["actions"], run["method"]
    ([1, 1, 1, 1], 'drift')
    """

    name: ClassVar[str] = ""
    #: The interpolator may leave the straight-line plans (rh, graph, rl).
    free_moves: ClassVar[bool] = False
    #: One line for ``coverage-opt interpolators`` (default: the docstring's first line).
    description: ClassVar[str] = ""
    #: The interpolator reads no frame after the current one (``act(frame, ...)`` uses
    #: frames up to ``frame`` only; the horizon length ``ctx.n_frames`` is no frame).
    #: One that reads future frames (``graph`` scores the frames where it expects to
    #: be) sets it False and offers a causal mode; live planning
    #: (:class:`coverage_opt.live.LivePlanner`) refuses a non-causal interpolator, and
    #: the live scene raises on a read of a frame not seen yet. A class attribute that
    #: an instance may override (``GraphPlanner(causal=True)``).
    causal: bool = True

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """Whether the interpolator can run here (its optional dependencies import).

        Returns
        -------
        ok : bool
            True when it can run (the base class: always).
        why : str
            Why not, when it cannot (empty otherwise).
        """
        return True, ""

    def reset(self, ctx: InterpolationContext, seed: int | None = None) -> None:
        """Start a run: keep the context as ``self.ctx``.

        Subclasses that override it call ``super().reset(ctx, seed)`` first.

        Parameters
        ----------
        ctx : InterpolationContext
            The scene, start and goal poses, steps, camera, frames and ``eps`` of the run.
        seed : int, optional
            Seed of the run, for interpolators that draw random numbers.
        """
        self.ctx = ctx

    def act(self, frame: int, poses: np.ndarray) -> int:  # pragma: no cover
        """The action for ``frame`` given the poses before it (z at frame's wall).

        Parameters
        ----------
        frame : int
            Index of the current frame.
        poses : ndarray (N_C, 5)
            The poses before the action (a copy: the interpolator may keep it).

        Returns
        -------
        int
            ``camera * 8 + move``, or -1 for no action.
        """
        raise NotImplementedError




def _named(name: str) -> Interpolator:
    """The interpolator registered as ``name``, with its default options: what
    :func:`~coverage_opt.interpolation.registry.make_interpolator` returns (looked up
    here through :func:`solvers.registry.load_class`, since the registry's module
    imports this one)."""
    from coverage_opt.errors import SolverUnavailableError
    from solvers.registry import load_class

    cls: type[Interpolator] = load_class("coverage_opt.interpolators", name,
                                         "interpolation method", "methods")
    ok, why = cls.available()
    if not ok:
        raise SolverUnavailableError(f"interpolation method {name!r} is unavailable: {why}")
    return cls()


def _source_to_world(scene: Any) -> dict[str, Any]:
    """The run file's ``source_to_world`` entry (none when the scene has no transform)."""
    m = getattr(scene, "source_to_world", None)
    return {} if m is None else {"source_to_world": np.asarray(m, dtype=float).tolist()}


def run_interpolation(interpolator: Interpolator | str, scene: Scene, start: ArrayLike,
                      goal: ArrayLike, *, n_frames: int | None = None,
                      camera: CameraModel = _DEFAULT_CAMERA, eps: float = 10.0,
                      seed: int | None = None, progress: bool | None = None
                      ) -> dict[str, Any]:
    """Run an interpolator over the scene's frames; return the ``run@1`` object.

    The low-level run loop; :func:`coverage_opt.interpolation.interpolate` wraps it
    with the default start and goal poses and returns a
    :class:`~coverage_opt.interpolation.run.Run`.

    Parameters
    ----------
    interpolator : Interpolator or str
        The policy that picks one action a frame, or a registered name (``"st"``,
        built with its default options by
        :func:`~coverage_opt.interpolation.registry.make_interpolator`).
    scene : problems.scenes.Scene
        The frames (points, normals, tool tip) and the breathing wall.
    start, goal : array_like (N_C, 5)
        Start poses (z is put on the first frame's wall) and goal poses.
    n_frames : int, optional
        Frames to run, in ``[1, scene.n_frames]`` (default: all frames of the scene).
    camera : CameraModel
        The camera model; its ``d_col`` is the collision distance.
    eps : float
        Weight cap distance of W.
    seed : int, optional
        Passed to the interpolator's :meth:`~Interpolator.reset`.
    progress : bool, optional
        Show a progress bar on stderr; None: only when stderr is a terminal.

    Returns
    -------
    dict
        The ``coverage-opt/run@1`` object: per-frame poses, actions and metrics, and
        the summary.

    Examples
    --------
    >>> from coverage_opt.interpolation import make_interpolator
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=10, points=200)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> run["schema"], run["n_frames"], len(run["vr"]), sorted(run["summary"])[:3]
    ('coverage-opt/run@1', 10, 10, ['aggregate_reconstructed', 'causal', 'final_pose_error'])
    >>> run_interpolation("st", scene, initial_poses(), goal_poses())["vr"] == run["vr"]
    True
    """
    from coverage_opt.io import RUN_SCHEMA, camera_to_dict

    if isinstance(interpolator, str):
        interpolator = _named(interpolator)
    elif not isinstance(interpolator, Interpolator):
        raise InvalidParameterError(
            "interpolator must be an Interpolator or a registered name (see "
            f"interpolator_names()), got {type(interpolator).__name__}")
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if start.shape != goal.shape or start.ndim != 2 or start.shape[1] != 5:
        raise InvalidParameterError(
            f"start and goal poses must both have shape (N_C, 5), got {start.shape} and "
            f"{goal.shape}"
        )
    n_f = scene.n_frames
    if n_frames is not None:
        check_int(n_frames, "n_frames", min=1, max=scene.n_frames)
        n_f = int(n_frames)
    steps = Steps.for_scene(scene)
    d_m = scene.d_m
    core = Stepper(scene, start, goal, steps, camera)
    ctx = InterpolationContext(scene, core.poses.copy(), goal.copy(), steps, camera, n_f, eps)
    t_reset = time.perf_counter()
    interpolator.reset(ctx, seed=seed)
    reset_time = time.perf_counter() - t_reset
    series: dict[str, list[float]] = {k: [] for k in ("vr", "v", "r", "w", "reconstructed", "step_time_s")}
    all_poses, actions = [], []
    goal_frame = None
    legal_count = 0
    frames = range(n_f)
    if _want_progress(progress):
        from tqdm import tqdm

        frames = tqdm(frames, desc=f"interpolate {interpolator.name}", unit="frame")
    for f in frames:
        seen = core.poses.copy()  # the interpolator gets its own copy
        t0 = time.perf_counter()
        action = int(interpolator.act(f, seen))
        dt = time.perf_counter() - t0
        res = core.step(action)
        poses = res.poses
        legal_count += int(res.legal)
        met = frame_metrics(poses, scene.points[f], scene.normals[f], scene.tool_tip[f], d_m,
                            camera, eps)
        for k in ("vr", "v", "r", "w", "reconstructed"):
            series[k].append(met[k])
        series["step_time_s"].append(dt)
        all_poses.append(poses)
        actions.append(action)
        if goal_frame is None and res.at_goal:
            goal_frame = f
    reached = bool(np.all(at_goal(poses, goal, steps)))
    return {
        "schema": RUN_SCHEMA,
        "method": interpolator.name,
        "n_frames": n_f,
        "n_cameras": int(start.shape[0]),
        "poses": np.array(all_poses).tolist(),
        "actions": actions,
        **series,
        "summary": {
            "mean_vr": float(np.mean(series["vr"])),
            "aggregate_reconstructed": int(np.sum(series["reconstructed"])),
            "goal_reached": reached,
            "goal_frame": goal_frame if reached else None,
            # the goal's z is taken on the last frame's wall, as the poses' is
            "final_pose_error": float(np.max(pose_error(
                poses, scene.wall.place(goal, float(scene.wall_offset[n_f - 1])), d_m))),
            "median_step_time_s": float(np.median(series["step_time_s"])),
            "illegal_actions": int(n_f - legal_count),
            "reset_time_s": float(reset_time),
            # whether the run used only the frames seen so far (Interpolator.causal)
            "causal": bool(getattr(interpolator, "causal", True)),
        },
        "start": start.tolist(),
        "goal": goal.tolist(),
        "d_m": d_m,
        "camera": camera_to_dict(camera),
        "source_units": getattr(scene, "source_units", "mm"),
        **_source_to_world(scene),
        "scene": {"name": getattr(scene, "name", "custom"),
                  "metadata": dict(getattr(scene, "metadata", {}) or {})},
    }

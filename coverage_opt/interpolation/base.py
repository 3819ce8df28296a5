"""Actions, legality, the interpolator protocol and the run loop.

An action moves one camera by one step: index ``camera * 8 + move`` with moves in the
order +x, -x, +y, -y, +Q_X, -Q_X, +Q_Y, -Q_Y; -1 is no action. Translation steps are
``d_M / 100`` mm, rotation steps ``pi / 100`` rad. An action that leaves the bounds
or brings the moved camera closer than ``d_col`` to another is illegal and leaves
the poses unchanged.

Interpolators only choose actions; :func:`run_interpolation` applies them, keeps z
on the breathing wall, measures the run metrics on every frame and times each
decision (the interpolation and metrics conventions of the documentation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, quaternion, quaternion_dot
from coverage_opt.scoring import frame_metrics

__all__ = [
    "MOVE_NAMES", "N_MOVES", "Steps", "move_delta", "apply_action", "is_legal",
    "at_goal", "steps_to_goal", "pose_error", "Interpolator", "run_interpolation",
    "InterpolationContext", "action_poses", "legal_mask", "move_index",
]

MOVE_NAMES = ("+x", "-x", "+y", "-y", "+QX", "-QX", "+QY", "-QY")
N_MOVES = 8
# (pose column, sign) of each move; pose columns are x=0, y=1, Q_X=3, Q_Y=4
_MOVE_COL = np.array([0, 0, 1, 1, 3, 3, 4, 4])
_MOVE_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
_DOF_COLS = np.array([0, 1, 3, 4])
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


@dataclass(frozen=True)
class Steps:
    """Unit step sizes: translation (mm) and rotation (rad).

    Examples
    --------
    >>> from problems import make_scene
    >>> steps = Steps.for_scene(make_scene(frames=2, points=100))  # d_M / 100 and pi / 100
    >>> steps.per_dof().round(4).tolist()
    [4.4677, 4.4677, 0.0314, 0.0314]
    """

    trans: float
    rot: float = float(np.pi / 100)

    @classmethod
    def for_scene(cls, scene) -> Steps:
        return cls(trans=scene.d_m / 100.0)

    def per_dof(self) -> np.ndarray:
        """Step of each free coordinate (x, y, Q_X, Q_Y)."""
        return np.array([self.trans, self.trans, self.rot, self.rot])


def move_delta(move: int, steps: Steps) -> tuple[int, float]:
    """Pose column and signed change of a move index in [0, 8).

    Examples
    --------
    >>> move_delta(1, Steps(trans=5.0))  # -x: column 0
    (0, -5.0)
    >>> col, delta = move_delta(4, Steps(trans=5.0))  # +Q_X: column 3, by pi / 100
    >>> col, round(delta, 4)
    (3, 0.0314)
    """
    size = steps.trans if move < 4 else steps.rot
    return int(_MOVE_COL[move]), float(_MOVE_SIGN[move] * size)


def is_legal(poses, camera: int, new_pose, *, bound: float, d_col: float) -> bool:
    """Whether moving ``camera`` to ``new_pose`` keeps bounds and avoids collisions.

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> is_legal(poses, 0, poses[0] + [10.0, 0, 0, 0, 0], bound=200.0, d_col=15.0)
    False
    >>> is_legal(poses, 0, poses[0] - [10.0, 0, 0, 0, 0], bound=200.0, d_col=15.0)
    True
    """
    if abs(new_pose[0]) > bound + 1e-9 or abs(new_pose[1]) > bound + 1e-9:
        return False
    others = np.delete(np.asarray(poses)[:, :3], camera, axis=0)
    if others.size and np.min(np.linalg.norm(others - new_pose[:3], axis=1)) < d_col:
        return False
    return True


def apply_action(poses, action: int, steps: Steps, wall, offset: float,
                 d_col: float = 15.0) -> tuple[np.ndarray, bool]:
    """Poses after ``action`` (z on the wall at ``offset``) and whether it was legal.

    Poses (N_C, 5) are returned as a new array; an illegal action or -1 leaves x, y,
    Q_X, Q_Y unchanged (z still follows the wall).

    Examples
    --------
    Camera 0 moving +x (action 0) would come within 15 mm of camera 1; -x is legal:

    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> new, legal = apply_action(poses, 0, Steps(trans=10.0), Wall(), 0.0)
    >>> legal, new[:, 0].tolist()
    (False, [0.0, 20.0])
    >>> new, legal = apply_action(poses, 1, Steps(trans=10.0), Wall(), 0.0)
    >>> legal, new[:, 0].tolist()
    (True, [-10.0, 20.0])
    """
    cur = wall.place(poses, offset)
    n_c = cur.shape[0]
    if action is None or action < 0:
        return cur, True
    if action >= n_c * N_MOVES:
        raise InvalidParameterError(f"action {action} out of range [0, {n_c * N_MOVES - 1}]")
    cam, move = divmod(int(action), N_MOVES)
    col, delta = move_delta(move, steps)
    new = cur[cam].copy()
    new[col] += delta
    if (abs(new[0]) > wall.bound + 1e-9 or abs(new[1]) > wall.bound + 1e-9
            or new[0] ** 2 + new[1] ** 2 > wall.radius**2):
        return cur, False
    new = wall.place(new[None, :], offset)[0]
    if not is_legal(cur, cam, new, bound=wall.bound, d_col=d_col):
        return cur, False
    cur[cam] = new
    return cur, True


def move_index(dof: int, sign) -> int:
    """Move index of one step along free coordinate ``dof`` (0..3 over x, y, Q_X, Q_Y)
    in the direction of ``sign`` (> 0: plus).

    Examples
    --------
    >>> move_index(0, +1), move_index(2, -1), MOVE_NAMES[move_index(2, -1)]
    (0, 5, '-QX')
    """
    return 2 * int(dof) + (0 if sign > 0 else 1)


def action_poses(poses, steps: Steps, wall, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The moved camera's new pose for every action, and which stay inside the bounds.

    Returns
    -------
    new : ndarray (N_C * 8, 5)
        Row ``a`` is the pose of camera ``a // 8`` after action ``a`` (z on the wall
        at ``offset``; rows that leave the bounds keep the old pose).
    inside : ndarray of bool (N_C * 8,)

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> new, inside = action_poses(poses, Steps(trans=10.0), Wall(), 0.0)
    >>> new.shape, bool(inside.all()), new[9, 0]  # action 9: camera 1, -x
    ((16, 5), True, np.float64(10.0))
    """
    cur = np.asarray(poses, dtype=float)
    n_c = cur.shape[0]
    new = np.repeat(cur, N_MOVES, axis=0)
    sizes = np.where(np.arange(N_MOVES) < 4, steps.trans, steps.rot) * _MOVE_SIGN
    rows = np.arange(n_c * N_MOVES)
    new[rows, np.tile(_MOVE_COL, n_c)] += np.tile(sizes, n_c)
    inside = ((np.abs(new[:, 0]) <= wall.bound + 1e-9) & (np.abs(new[:, 1]) <= wall.bound + 1e-9)
              & (new[:, 0] ** 2 + new[:, 1] ** 2 <= wall.radius**2))
    new[~inside] = np.repeat(cur, N_MOVES, axis=0)[~inside]
    return wall.place(new, offset), inside


def legal_mask(poses, steps: Steps, wall, offset: float, d_col: float = 15.0) -> np.ndarray:
    """Which of the ``N_C * 8`` actions are legal (bounds and collisions), as
    :func:`apply_action` decides.

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> legal_mask(poses, Steps(trans=10.0), Wall(), 0.0)[:2].tolist()  # +x, -x of camera 0
    [False, True]
    """
    cur = wall.place(poses, offset)
    n_c = cur.shape[0]
    new, ok = action_poses(cur, steps, wall, offset)
    if n_c > 1:
        dist = np.linalg.norm(new[:, None, :3] - cur[None, :, :3], axis=2)  # (N_C*8, N_C)
        dist[np.arange(n_c * N_MOVES), np.repeat(np.arange(n_c), N_MOVES)] = np.inf
        ok &= dist.min(axis=1) >= d_col
    return ok


def steps_to_goal(poses, goal, steps: Steps) -> np.ndarray:
    """Signed number of unit steps from poses to goal per camera and free coordinate,
    shape (N_C, 4) over (x, y, Q_X, Q_Y), rounded to the nearest step.

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> goal = poses + [[30.0, 0, 0, 0, 0], [0, -20.0, 0, 0, 0.0628]]
    >>> steps_to_goal(poses, goal, Steps(trans=10.0)).tolist()
    [[3, 0, 0, 0], [0, -2, 0, 2]]
    """
    diff = np.asarray(goal)[:, _DOF_COLS] - np.asarray(poses)[:, _DOF_COLS]
    return np.rint(diff / steps.per_dof()).astype(np.int64)


def at_goal(poses, goal, steps: Steps) -> np.ndarray:
    """Per camera: every free coordinate within half a step of the goal.

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> at_goal(poses, poses + [[4.0, 0, 0, 0, 0], [6.0, 0, 0, 0, 0]], Steps(trans=10.0)).tolist()
    [True, False]
    """
    diff = np.abs(np.asarray(goal)[:, _DOF_COLS] - np.asarray(poses)[:, _DOF_COLS])
    return np.all(diff <= 0.5 * steps.per_dof() + 1e-9, axis=1)


def pose_error(poses, goal, d_m: float) -> np.ndarray:
    """Per-camera goal distance ``O_G`` of eq. 26.

    ``O_G = |P - P_goal| / d_M + | |Q . Q_goal| - 1 |``: the position error relative
    to the scene size plus the rotation error.

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> pose_error(poses, poses + [[44.68, 0, 0, 0, 0], [0, 0, 0, 0, 0]], 446.8).round(4).tolist()
    [0.1, 0.0]
    """
    p, g = np.asarray(poses), np.asarray(goal)
    dq = quaternion_dot(quaternion(p[:, 3], p[:, 4]), quaternion(g[:, 3], g[:, 4]))
    return np.linalg.norm(p[:, :3] - g[:, :3], axis=1) / d_m + np.abs(dq - 1.0)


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

    @classmethod
    def available(cls) -> tuple[bool, str]:
        return True, ""

    def reset(self, ctx: InterpolationContext, seed=None) -> None:
        self.ctx = ctx

    def act(self, frame: int, poses: np.ndarray) -> int:  # pragma: no cover
        """The action for ``frame`` given the poses before it (z at frame's wall)."""
        raise NotImplementedError


def run_interpolation(interpolator: Interpolator, scene, start, goal, *,
                      n_frames: int | None = None, camera: CameraModel = _DEFAULT_CAMERA,
                      eps: float = 10.0, seed=None, progress: bool = False) -> dict:
    """Run an interpolator over the scene's frames; return the ``run@1`` object.

    Parameters
    ----------
    interpolator : Interpolator
    scene : problems.scene.Scene
    start, goal : array_like (N_C, 5)
    n_frames : int, optional
        Frames to run (default: all frames of the scene).
    camera : CameraModel
    eps : float
        Weight cap distance of W.
    seed : int, optional
    progress : bool
        Show a progress bar on stderr.

    Examples
    --------
    >>> from coverage_opt.interpolation import make_interpolator
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=10, points=200)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> run["schema"], run["n_frames"], len(run["vr"]), sorted(run["summary"])[:3]
    ('coverage-opt/run@1', 10, 10, ['aggregate_reconstructed', 'final_pose_error', 'goal_frame'])
    """
    from coverage_opt.io import RUN_SCHEMA

    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if start.shape != goal.shape or start.ndim != 2 or start.shape[1] != 5:
        raise InvalidParameterError(
            f"start and goal poses must both have shape (N_C, 5), got {start.shape} and "
            f"{goal.shape}"
        )
    n_f = scene.n_frames if n_frames is None else int(n_frames)
    if not 1 <= n_f <= scene.n_frames:
        raise InvalidParameterError(f"n_frames must be in [1, {scene.n_frames}], got {n_f}")
    steps = Steps.for_scene(scene)
    d_m = scene.d_m
    ctx = InterpolationContext(scene, scene.wall.place(start, scene.wall_offset[0]),
                               goal.copy(), steps, camera, n_f, eps)
    t_reset = time.perf_counter()
    interpolator.reset(ctx, seed=seed)
    reset_time = time.perf_counter() - t_reset
    poses = ctx.start.copy()
    series = {k: [] for k in ("vr", "v", "r", "w", "reconstructed", "step_time_s")}
    all_poses, actions = [], []
    goal_frame = None
    legal_count = 0
    frames = range(n_f)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, desc=f"interpolate {interpolator.name}", unit="frame")
    for f in frames:
        off = float(scene.wall_offset[f])
        poses = scene.wall.place(poses, off)
        t0 = time.perf_counter()
        action = int(interpolator.act(f, poses))
        dt = time.perf_counter() - t0
        poses, legal = apply_action(poses, action, steps, scene.wall, off, camera.d_col)
        legal_count += int(legal)
        met = frame_metrics(poses, scene.points[f], scene.normals[f], scene.tool_tip[f], d_m,
                            camera, eps)
        for k in ("vr", "v", "r", "w", "reconstructed"):
            series[k].append(met[k])
        series["step_time_s"].append(dt)
        all_poses.append(poses.copy())
        actions.append(action)
        if goal_frame is None and np.all(at_goal(poses, goal, steps)):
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
        },
        "start": start.tolist(),
        "goal": goal.tolist(),
        "d_m": d_m,
        "scene": {"name": getattr(scene, "name", "custom"),
                  "metadata": dict(getattr(scene, "metadata", {}) or {})},
    }

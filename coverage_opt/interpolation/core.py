"""The stepping core: which moves are legal and what one step does.

A move is legal when the moved camera stays inside ``|x|, |y| <= bound`` and on the
wall sphere's footprint, and comes no closer than ``d_col`` to any other camera (its
z follows the breathing wall). An illegal action, or -1, leaves x, y, Q_X and Q_Y
unchanged. The rule is written once (:func:`on_wall`, :func:`clear_of`) and applied
three ways, which agree move for move: to one action (:func:`apply_action`), to every
action at once (:func:`legal_mask`) and, on Python floats for the per-frame hot path
of the plan-following interpolators, by :class:`MoveChecker`.

:class:`Stepper` is the step itself: it holds the poses on the wall of the current
frame, applies one action a frame and reports legality and arrival.
:func:`coverage_opt.interpolation.base.run_interpolation` (an interpolator is a
policy that picks the action) and the Gymnasium environment
:class:`coverage_opt.rl.env.ViewpointInterpEnv` both step through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel
from coverage_opt.interpolation.moves import (
    MOVE_COLUMNS,
    MOVE_SIGNS,
    N_MOVES,
    Steps,
    at_goal,
    move_delta,
)

__all__ = ["on_wall", "clear_of", "is_legal", "apply_action", "action_poses", "legal_mask",
           "MoveChecker", "StepResult", "Stepper"]

#: Allowance of the bound test (a pose exactly on the bound after repeated steps).
BOUND_TOL = tolerance.GEOMETRY_ATOL
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe


def on_wall(x, y, wall):
    """Whether ``(x, y)`` lies inside the bounds and on the wall sphere's footprint.

    Works on floats and on arrays alike (elementwise).

    Parameters
    ----------
    x, y : float or ndarray
        Position on the wall (mm).
    wall : Wall
        Its ``bound`` and sphere ``radius``.

    Returns
    -------
    bool or ndarray of bool

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> bool(on_wall(10.0, 0.0, Wall())), on_wall(np.array([0.0, 250.0]), 0.0, Wall()).tolist()
    (True, [True, False])
    """
    lim = wall.bound + BOUND_TOL
    return (abs(x) <= lim) & (abs(y) <= lim) & (x * x + y * y <= wall.radius**2)


def clear_of(dist, d_col: float):
    """Whether distances between cameras keep them apart (``dist >= d_col``).

    Parameters
    ----------
    dist : float or ndarray
        Distances between cameras (mm).
    d_col : float
        Collision distance (mm).

    Returns
    -------
    bool or ndarray of bool

    Examples
    --------
    >>> clear_of(np.array([14.9, 15.0]), 15.0).tolist()
    [False, True]
    """
    return dist >= d_col


def is_legal(poses, camera: int, new_pose, *, bound: float, d_col: float) -> bool:
    """Whether moving ``camera`` to ``new_pose`` keeps bounds and avoids collisions.

    Parameters
    ----------
    poses : array_like (N_C, 5)
        Current poses of all cameras.
    camera : int
        Index of the camera that moves.
    new_pose : ndarray (5,)
        Its pose after the move.
    bound : float
        Limit of ``|x|`` and ``|y|`` (mm).
    d_col : float
        Collision distance to every other camera (mm).

    Returns
    -------
    bool

    Examples
    --------
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> is_legal(poses, 0, poses[0] + [10.0, 0, 0, 0, 0], bound=200.0, d_col=15.0)
    False
    >>> is_legal(poses, 0, poses[0] - [10.0, 0, 0, 0, 0], bound=200.0, d_col=15.0)
    True
    """
    if abs(new_pose[0]) > bound + BOUND_TOL or abs(new_pose[1]) > bound + BOUND_TOL:
        return False
    others = np.delete(np.asarray(poses)[:, :3], camera, axis=0)
    if others.size and not clear_of(np.min(np.linalg.norm(others - new_pose[:3], axis=1)),
                                    d_col):
        return False
    return True


def apply_action(poses, action: int, steps: Steps, wall, offset: float,
                 d_col: float = 15.0) -> tuple[np.ndarray, bool]:
    """Poses after ``action`` (z on the wall at ``offset``) and whether it was legal.

    Poses (N_C, 5) are returned as a new array; an illegal action or -1 leaves x, y,
    Q_X, Q_Y unchanged (z still follows the wall).

    Parameters
    ----------
    poses : array_like (N_C, 5)
        Poses before the action.
    action : int
        ``camera * 8 + move``, or -1 (or None) for no action.
    steps : Steps
        The unit step sizes.
    wall : Wall
        The breathing wall.
    offset : float
        The wall's breathing offset at the frame (mm).
    d_col : float
        Collision distance (mm).

    Returns
    -------
    poses : ndarray (N_C, 5)
        The poses after the action.
    legal : bool
        False when the action was refused.

    Raises
    ------
    InvalidParameterError
        The action is past the last camera's moves.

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
    if not on_wall(new[0], new[1], wall):
        return cur, False
    new = wall.place(new[None, :], offset)[0]
    if not is_legal(cur, cam, new, bound=wall.bound, d_col=d_col):
        return cur, False
    cur[cam] = new
    return cur, True


def action_poses(poses, steps: Steps, wall, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The moved camera's new pose for every action, and which stay on the wall.

    Parameters
    ----------
    poses : array_like (N_C, 5)
        Current poses.
    steps : Steps
        The unit step sizes.
    wall : Wall
        The breathing wall.
    offset : float
        The wall's breathing offset at the frame (mm).

    Returns
    -------
    new : ndarray (N_C * 8, 5)
        Row ``a`` is the pose of camera ``a // 8`` after action ``a`` (z on the wall
        at ``offset``; rows that leave the bounds keep the old pose).
    inside : ndarray of bool (N_C * 8,)
        :func:`on_wall` of each row's new position.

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
    sizes = np.where(np.arange(N_MOVES) < 4, steps.trans, steps.rot) * MOVE_SIGNS
    rows = np.arange(n_c * N_MOVES)
    new[rows, np.tile(MOVE_COLUMNS, n_c)] += np.tile(sizes, n_c)
    inside = on_wall(new[:, 0], new[:, 1], wall)
    new[~inside] = np.repeat(cur, N_MOVES, axis=0)[~inside]
    return wall.place(new, offset), inside


def legal_mask(poses, steps: Steps, wall, offset: float, d_col: float = 15.0) -> np.ndarray:
    """Which of the ``N_C * 8`` actions are legal (bounds and collisions), as
    :func:`apply_action` decides.

    Parameters
    ----------
    poses : array_like (N_C, 5)
        Current poses.
    steps : Steps
        The unit step sizes.
    wall : Wall
        The breathing wall.
    offset : float
        The wall's breathing offset at the frame (mm).
    d_col : float
        Collision distance (mm).

    Returns
    -------
    ndarray of bool (N_C * 8,)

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
        ok &= clear_of(dist.min(axis=1), d_col)
    return ok


class MoveChecker:
    """Legality of single moves on poses given as nested lists of floats.

    The same rule as :func:`apply_action` (:func:`on_wall`, :func:`clear_of`, z from
    the wall's height at the frame's offset), written out for scalars: the
    plan-following interpolators ask a few such questions per frame, where numpy's
    per-call overhead would dominate.

    Parameters
    ----------
    scene : problems.scenes.Scene
        Its wall and per-frame offsets.
    steps : Steps
    d_col : float
        Collision distance.

    Examples
    --------
    >>> from problems import make_scene
    >>> scene = make_scene(frames=2, points=50)
    >>> poses = scene.wall.place(np.array([[0.0, 0, 0, 0, 0], [20.0, 0, 0, 0, 0]]))
    >>> chk = MoveChecker(scene, Steps(trans=10.0), 15.0)
    >>> chk.legal(0, poses.tolist(), 0, 0), chk.legal(0, poses.tolist(), 0, 1)
    (False, True)
    """

    def __init__(self, scene, steps: Steps, d_col: float):
        wall = scene.wall
        # a live scene (coverage_opt.live) grows frame by frame: its offsets are read
        # where they are kept, not copied once
        live = getattr(scene, "live_offsets", None)
        self.offsets = (live if live is not None
                        else np.asarray(scene.wall_offset, dtype=float).tolist())
        self.trans = float(steps.trans)
        self.d_col = float(d_col)
        # on_wall's constants, and the wall's height terms, as Python floats
        self._lim, self._r2, self._cz = wall.bound + BOUND_TOL, wall.radius**2, wall.center_z

    def legal(self, frame: int, plist, cam: int, move: int) -> bool:
        """Whether ``move`` of camera ``cam`` is legal on ``frame`` (as
        :func:`apply_action` decides), the poses ``plist`` as N_C lists of 5 floats
        with z on that frame's wall.

        Parameters
        ----------
        frame : int
            The frame (its wall offset gives the moved camera's z).
        plist : list of list of float
            Current poses, N_C lists of 5 floats.
        cam : int
            The camera that moves.
        move : int
            Move index in [0, 8).

        Returns
        -------
        bool
        """
        lim, r2 = self._lim, self._r2
        p = plist[cam]
        x, y = p[0], p[1]
        if move < 4:
            delta = self.trans if move % 2 == 0 else -self.trans
            if move < 2:
                x += delta
            else:
                y += delta
            # on_wall, for floats
            if not (abs(x) <= lim and abs(y) <= lim and x * x + y * y <= r2):
                return False
        z = self._cz + self.offsets[frame] + math.sqrt(max(r2 - x * x - y * y, 0.0))
        # clear_of each other camera (their z are on the same wall, at the same offset)
        d_col = self.d_col
        for j, q in enumerate(plist):
            if j != cam:
                dx, dy, dz = x - q[0], y - q[1], z - q[2]
                if math.sqrt(dx * dx + dy * dy + dz * dz) < d_col:
                    return False
        return True


@dataclass(frozen=True)
class StepResult:
    """What one step did.

    Attributes
    ----------
    frame : int
        The frame the action was taken on.
    action : int
    legal : bool
        False when the action was refused (the poses stayed).
    before, poses : ndarray (N_C, 5)
        The poses before and after the action, z on that frame's wall.
    at_goal : bool
        Every camera within half a step of its goal after the action.

    Examples
    --------
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> r = Stepper(make_scene(frames=2, points=50), initial_poses(), goal_poses()).step(-1)
    >>> r.legal, r.moved, bool((r.poses == r.before).all())
    (True, None, True)
    """

    frame: int
    action: int
    legal: bool
    before: np.ndarray
    poses: np.ndarray
    at_goal: bool

    @property
    def moved(self) -> int | None:
        """The camera that moved (None for no action or an illegal one)."""
        if not self.legal or self.action < 0:
            return None
        return self.action // N_MOVES


class Stepper:
    """The poses of a run, stepped one action a frame over a scene's breathing wall.

    Parameters
    ----------
    scene : problems.scenes.Scene
    start, goal : array_like (N_C, 5)
        Start poses (z is put on the first frame's wall) and goal poses.
    steps : Steps, optional
        Default: :meth:`Steps.for_scene`.
    camera : CameraModel
        Its ``d_col`` is the collision distance.

    Examples
    --------
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> core = Stepper(make_scene(frames=3, points=50), initial_poses(), goal_poses())
    >>> r = core.step(1)  # camera 0, -x
    >>> r.frame, r.legal, r.moved, core.frame
    (0, True, 0, 1)
    """

    def __init__(self, scene, start, goal, steps: Steps | None = None,
                 camera: CameraModel = _DEFAULT_CAMERA):
        self.scene = scene
        self.steps = Steps.for_scene(scene) if steps is None else steps
        self.camera = camera
        self.goal = np.asarray(goal, dtype=float)
        self.frame = 0
        self.poses = scene.wall.place(np.asarray(start, dtype=float), self.offset(0))

    def offset(self, frame: int) -> float:
        """The wall's breathing offset at ``frame`` (the last frame's past the end).

        Parameters
        ----------
        frame : int
            Frame index (>= 0).

        Returns
        -------
        float
            Offset in mm.
        """
        return float(self.scene.wall_offset[min(frame, self.scene.n_frames - 1)])

    def step(self, action: int) -> StepResult:
        """Apply ``action`` (-1: none) on the current frame and move to the next one.

        An action the poses cannot take (out of range, or poses off the footprint)
        raises :class:`~coverage_opt.errors.InvalidParameterError`.

        Parameters
        ----------
        action : int
            ``camera * 8 + move``, or -1 for no action.

        Returns
        -------
        StepResult
        """
        f = self.frame
        before = self.poses
        new, legal = apply_action(before, int(action), self.steps, self.scene.wall,
                                  self.offset(f), self.camera.d_col)
        done = bool(np.all(at_goal(new, self.goal, self.steps)))
        self.frame = f + 1
        self.poses = self.scene.wall.place(new, self.offset(self.frame))
        return StepResult(f, int(action), bool(legal), before, new, done)

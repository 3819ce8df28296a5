"""Numpy-only pieces of the RL interpolator: the state, the action mask, the policy.

Everything here runs without torch or gymnasium, so a trained policy can be used
(``interpolate --method rl``) with numpy alone.

State (the project's conventions (docs/conventions.rst, Interpolation), eq. 21), a vector of length ``10 N_C + 9``::

    [poses (N_C x 5: x, y, z, Q_X, Q_Y), goal poses (N_C x 5),
     tool tip (3), tool tip velocity (3), tool rotation (2), breathing phase t_b]

``state="paper-time"`` appends the time to go (frames left / horizon), which the
mask and the alpha schedule depend on; ``state="paper"`` is eq. 21 exactly. Policies
of kind ``action-features`` see no coordinates at all but one row of per-action
features per action (:mod:`coverage_opt.rl.features`), valued by one network shared
across actions.

The network does not see the raw state but ``(state - shift) / scale`` with the
fixed, documented constants of :func:`observation_scaling` (millimetres and radians
brought to order one); they are stored in every policy file.

Action mask: an action is *allowed* at frame ``f`` of an ``F``-frame run when it is
legal (:func:`coverage_opt.interpolation.base.legal_mask`: bounds, wall footprint, no
collision, as :func:`~coverage_opt.interpolation.base.apply_action` decides) and, after it, the
unit steps still needed to bring every camera to its goal fit in the actions left
(``sum |steps_to_goal| <= F - f - 1 - reserve``). Once that leaves nothing, only
moves toward the goal are allowed; if cameras block each other so that none of those
is legal, sidesteps that still fit in the last ``reserve`` frames. Masking both in
training and at inference makes reaching every goal within the horizon a guarantee
rather than something learnt, as long as the start leaves enough frames and cameras
do not block each other for longer than the reserve (measured, not proven).

Policy file (``.npz``, read with ``allow_pickle=False``, never executed): arrays
``w0, b0, w1, b1, ...`` (layer ``l`` maps ``x -> x @ w_l + b_l``, ReLU between
layers), ``obs_shift``, ``obs_scale`` and ``meta``, a JSON string with
``schema = "coverage-opt/rl-policy@1"``, ``n_cameras`` (integer), ``noop``
(boolean), optionally ``kind`` (``"state"`` or ``"action-features"``), ``state``
(``"paper"`` or ``"paper-time"``), ``reserve`` (integer >= 0), ``stride`` (integer
>= 1), ``stop_at_goal`` (boolean), and free provenance fields. Anything else of the
wrong type is refused with a one-line error naming the file and the field.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.interpolation.base import N_MOVES, Steps, at_goal, legal_mask

__all__ = [
    "POLICY_SCHEMA",
    "RESERVE",
    "state_size",
    "n_actions",
    "build_observation",
    "observation_scaling",
    "action_mask",
    "MaskTracker",
    "Endgame",
    "Policy",
    "KINDS",
    "STATES",
    "load_policy",
    "default_policy_path",
]

POLICY_SCHEMA = "coverage-opt/rl-policy@1"
#: Frames the env and the interpolator keep back for cameras that block each other.
RESERVE = 12
# signed change of the (goal - pose) step count each move makes, per move index
_MOVE_DOF = np.array([0, 0, 1, 1, 2, 2, 3, 3])
_MOVE_SIGN = np.array([1, -1, 1, -1, 1, -1, 1, -1])
_DOF_COLS = np.array([0, 1, 3, 4])


def state_size(n_cameras: int, time: bool = False) -> int:
    """Length ``10 N_C + 9`` of the state vector (eq. 21), plus one with the time to go.

    Examples
    --------
    >>> state_size(6), state_size(6, time=True)
    (69, 70)
    """
    return 10 * int(n_cameras) + 9 + int(bool(time))


def n_actions(n_cameras: int, noop: bool = True) -> int:
    """Number of discrete actions: ``8 N_C`` moves, plus the no-op (last index).

    Examples
    --------
    >>> n_actions(6), n_actions(6, noop=False)
    (49, 48)
    """
    return N_MOVES * int(n_cameras) + int(bool(noop))


def build_observation(poses, goal, scene, frame: int, time_to_go: float | None = None
                      ) -> np.ndarray:
    """The state of eq. 21 at ``frame`` as float32, shape ``(10 N_C + 9,)``; with
    ``time_to_go`` (frames left / horizon) appended, ``(10 N_C + 10,)``.

    ``poses`` and ``goal`` (N_C, 5) are placed on the wall at the frame's breathing
    offset (z is not free), so the state does not depend on stale z values.
    """
    off = float(scene.wall_offset[frame])
    p = scene.wall.place(poses, off)
    g = scene.wall.place(goal, off)
    extra = [] if time_to_go is None else [float(time_to_go)]
    return np.concatenate([
        p.ravel(), g.ravel(), scene.tool_tip[frame], scene.tool_velocity[frame],
        scene.tool_rotation[frame], [float(scene.wall.phase(frame))], extra,
    ]).astype(np.float32)


def observation_scaling(n_cameras: int, time: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Fixed ``(shift, scale)`` that bring the state to order one for the network.

    x, y by 200 mm (the bound), z about 250 mm by 50 mm, angles unscaled, the tool
    tip about (0, 0, 70) by (150, 150, 70) mm, its velocity by 3 mm per frame, and the
    breathing phase from [0, 1) to [-1, 1) (and the time to go likewise).

    Examples
    --------
    >>> shift, scale = observation_scaling(1)
    >>> shift.shape, scale.shape
    ((19,), (19,))
    """
    pose_shift = np.array([0.0, 0.0, 250.0, 0.0, 0.0])
    pose_scale = np.array([200.0, 200.0, 50.0, 1.0, 1.0])
    n = int(n_cameras)
    t = [0.5] if time else []
    shift = np.concatenate([np.tile(pose_shift, 2 * n), [0, 0, 70.0], [0, 0, 0], [0, 0], [0.5],
                            t])
    scale = np.concatenate([np.tile(pose_scale, 2 * n), [150, 150, 70.0], [3, 3, 3], [1, 1],
                            [0.5], t])
    return shift.astype(np.float32), scale.astype(np.float32)


def action_mask(poses, goal, steps: Steps, actions_left: int, *, wall, offset: float,
                d_col: float = 15.0, noop: bool = True, reserve: int = 0,
                hold=None) -> np.ndarray:
    """Allowed actions (bool, length ``8 N_C + noop``); see the module docstring.

    Parameters
    ----------
    poses, goal : array_like (N_C, 5)
        Current poses (before this frame's action, z on the wall at ``offset``) and
        goal poses.
    steps : Steps
    actions_left : int
        Actions still to come *including* this one (``F - f`` at frame ``f``).
    wall : geometry.Wall
    offset : float
        Breathing offset of the current frame.
    d_col : float
        Collision distance.
    noop : bool
        Whether the action set has a no-op (last index).
    reserve : int
        Frames kept back for cameras that block each other near the end: free moves
        (and the no-op) are allowed only while the goal stays reachable with
        ``reserve`` actions to spare; after that only moves toward the goal along
        each camera's longest remaining coordinate, and sidesteps that still fit when
        no such move is legal.
    hold : array_like of bool (8 N_C,), optional
        Moves forbidden for now (see :class:`MaskTracker`).

    Examples
    --------
    >>> import numpy as np
    >>> from coverage_opt.geometry import Wall
    >>> poses = Wall().place(np.array([[0.0, 0, 0, 0, 0]]))
    >>> goal = poses.copy(); goal[0, 0] = 4.0
    >>> m = action_mask(poses, goal, Steps(trans=4.0), 1, wall=Wall(), offset=0.0)
    >>> np.flatnonzero(m).tolist()  # only +x still reaches the goal in time
    [0]
    """
    return _mask(poses, goal, steps, actions_left, wall, offset, d_col, noop, reserve,
                 hold)[0]


def _mask(poses, goal, steps, actions_left, wall, offset, d_col, noop, reserve, hold,
          priority=-1):
    """The action mask, for each unblocking move the camera it lets pass (else -1),
    and whether the reserve is reached (no free move left)."""
    p = np.asarray(poses, dtype=float)
    n_c = p.shape[0]
    per_dof = steps.per_dof()
    s = np.rint((np.asarray(goal)[:, _DOF_COLS] - p[:, _DOF_COLS]) / per_dof)  # goal - pose
    dist = int(np.abs(s).sum())
    s_m = s[:, _MOVE_DOF]
    # the move adds its sign to the pose, so the remaining count loses it
    new_dist = dist - np.abs(s_m) + np.abs(s_m - _MOVE_SIGN)

    legal = legal_mask(p, steps, wall, offset, d_col).reshape(n_c, N_MOVES)
    if hold is not None:
        legal = legal & ~np.asarray(hold, dtype=bool).reshape(n_c, N_MOVES)
    budget = actions_left - 1 - int(reserve)
    allowed = legal & (new_dist <= budget)
    noop_ok = noop and dist <= budget
    unblock = np.full(n_c * N_MOVES, -1, dtype=np.int64)
    tight = not (allowed.any() or noop_ok)
    if tight:
        allowed, unblock = _finishing_moves(p, s, legal, new_dist, dist, actions_left,
                                            d_col + 2 * steps.trans, priority)
        noop_ok = noop and not allowed.any()
    allowed = allowed.ravel()
    if noop:
        return np.append(allowed, noop_ok), unblock, tight
    if not allowed.any():
        # Without a no-op something must be allowed: the legal moves (never an illegal
        # one while a legal one exists). Only when no move at all is legal (cameras
        # hemmed in on every side) is the mask every move, each of which then leaves
        # the poses unchanged (apply_action), i.e. acts as a no-op.
        lg = legal_mask(p, steps, wall, offset, d_col)
        allowed = lg if lg.any() else np.ones(N_MOVES * n_c, dtype=bool)
    return allowed, unblock, tight


def _finishing_moves(p, s, legal, new_dist, dist, actions_left, near, priority=-1):
    """Allowed moves once the reserve is reached (see :func:`action_mask`).

    Each camera moves along the coordinate it has most steps left in, so a camera that
    stepped aside to let another pass does not step back (and block it again) before
    the end. When every such move is blocked, the blocked cameras step aside,
    perpendicular to their blocked translation and away from the nearest camera; if
    they cannot, the cameras within ``near`` of them move away (the blocked camera is
    hemmed in). The camera that was let pass (``priority``) moves first while it
    can. Returns the moves and, per move, the camera it unblocks (-1: none).
    """
    n_c = p.shape[0]
    remaining = np.abs(s)
    major = (remaining == remaining.max(axis=1, keepdims=True)) & (remaining > 0)
    toward = legal & (new_dist < dist)
    allowed = toward & major[:, _MOVE_DOF]
    none = np.full(n_c * N_MOVES, -1, dtype=np.int64)
    if 0 <= priority < n_c and allowed[priority].any():
        first = np.zeros_like(allowed)
        first[priority] = allowed[priority]
        return first, none
    if allowed.any():
        return allowed, none
    fits = legal & (new_dist <= actions_left - 1)
    side = np.zeros_like(legal)
    for_cam = np.full((n_c, N_MOVES), -1, dtype=np.int64)
    for i in range(n_c):
        for dof in np.flatnonzero(major[i, :2]):  # blocked translations of camera i
            perp = 1 - int(dof)
            others = np.delete(p[:, :2], i, axis=0)
            if others.size == 0:
                continue
            nearest = others[np.argmin(np.linalg.norm(others - p[i, :2], axis=1))]
            away = 1 if p[i, perp] >= nearest[perp] else -1
            for sign in (away, -away):
                move = 2 * perp + (0 if sign > 0 else 1)
                if fits[i, move]:
                    side[i, move] = True
                    for_cam[i, move] = i
                    break
    if side.any():
        return side, for_cam.ravel()
    push = np.zeros_like(legal)
    moves_xy = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=float)
    for i in np.flatnonzero(remaining.sum(axis=1) > 0):
        for j in range(n_c):
            gap = p[j, :2] - p[i, :2]
            if j == i or np.linalg.norm(gap) > near:
                continue
            away = (moves_xy @ gap > 0) & fits[j, :4]  # translations of j widening the gap
            push[j, :4] |= away
            for_cam[j, :4][away] = i
    if push.any():
        return push, for_cam.ravel()
    return fits, none


class MaskTracker:
    """The action mask of one episode, with holds on undoing unblocking moves.

    A camera that stepped aside (or was pushed aside) to unblock another would, one
    frame later, be offered the step back toward its goal and block it again; the
    tracker forbids that reverse move for ``hold_frames`` frames, and lets the camera
    that was unblocked move first for up to ``4 hold_frames`` frames.

    Call :meth:`mask` once per frame, then :meth:`update` with the action taken.
    """

    def __init__(self, n_cameras: int, *, noop: bool = True, reserve: int = 0,
                 hold_frames: int = 8):
        self.n_cameras, self.noop, self.reserve = int(n_cameras), bool(noop), int(reserve)
        self.hold_frames = int(hold_frames)
        self.reset()

    def reset(self) -> None:
        self.tight = False
        self._hold = np.zeros(self.n_cameras * N_MOVES, dtype=np.int64)
        self._unblock = np.full(self.n_cameras * N_MOVES, -1, dtype=np.int64)
        self._priority, self._priority_left = -1, 0

    def mask(self, poses, goal, steps: Steps, actions_left: int, *, wall, offset: float,
             d_col: float = 15.0) -> np.ndarray:
        allowed, self._unblock, self.tight = _mask(
            poses, goal, steps, actions_left, wall, offset, d_col, self.noop, self.reserve,
            self._hold > 0, self._priority if self._priority_left > 0 else -1)
        return allowed

    def update(self, action) -> None:
        np.maximum(self._hold - 1, 0, out=self._hold)
        self._priority_left = max(0, self._priority_left - 1)
        a = -1 if action is None else int(action)
        if 0 <= a < self._unblock.size and self._unblock[a] >= 0:
            self._hold[a ^ 1] = self.hold_frames  # moves pair up as (+, -): a ^ 1 undoes a
            self._priority, self._priority_left = int(self._unblock[a]), 4 * self.hold_frames


class Endgame:
    """``sv`` from the current poses, once the reserve is reached (as ``rh`` hands
    over): its straight-line plans and kept sidesteps get cameras that block each
    other past one another, where the mask's finishing moves alone can cycle.

    Call :meth:`act` once per frame from the first frame at which
    :attr:`MaskTracker.tight` is set; it stays active for the rest of the run.
    """

    def __init__(self):
        self._sv = None

    @property
    def active(self) -> bool:
        return self._sv is not None

    def act(self, ctx, frame: int, poses) -> int:
        """The endgame's action (-1: none) at ``frame``; ``ctx`` is the run's
        :class:`coverage_opt.interpolation.base.InterpolationContext`."""
        if self._sv is None:
            from coverage_opt.interpolation.base import steps_to_goal
            from coverage_opt.interpolation.slerp import GreedyVisibility

            self._sv = GreedyVisibility()
            self._sv.reset(ctx)
            self._sv.total = steps_to_goal(poses, ctx.goal, ctx.steps).tolist()
        return int(self._sv.act(frame, np.asarray(poses, dtype=float)))


KINDS = ("state", "action-features")
STATES = ("paper", "paper-time")


class Policy:
    """A trained Q-network evaluated with numpy (fully connected, ReLU).

    Parameters
    ----------
    layers : list of (W, b)
        ``W`` of shape (in, out), ``b`` of shape (out,).
    obs_shift, obs_scale : array_like
        Normalisation of the network's input (see :func:`observation_scaling`).
    meta : dict
        ``n_cameras``, ``noop``, ``kind`` and provenance (JSON-serialisable).

    ``kind="state"``: the network maps the state (``state`` "paper" or "paper-time")
    to one Q-value per action. ``kind="action-features"``: the network maps one
    action's feature row (:mod:`coverage_opt.rl.features`) to that action's Q-value;
    the observation is the ``(n_actions, N_FEATURES)`` matrix of rows.
    """

    def __init__(self, layers, obs_shift, obs_scale, meta):
        self.layers = [(np.ascontiguousarray(w, dtype=np.float32),
                        np.ascontiguousarray(b, dtype=np.float32)) for w, b in layers]
        self.obs_shift = np.asarray(obs_shift, dtype=np.float32)
        self.obs_scale = np.asarray(obs_scale, dtype=np.float32)
        self.meta = dict(meta)
        _check_meta(self.meta)
        self.n_cameras = int(self.meta["n_cameras"])
        self.noop = bool(self.meta.get("noop", True))
        self.kind = self.meta.get("kind", "state")
        self.state = self.meta.get("state", "paper")
        self._check()

    @property
    def n_inputs(self) -> int:
        if self.kind == "action-features":
            from coverage_opt.rl.features import N_FEATURES

            return N_FEATURES
        return state_size(self.n_cameras, self.state == "paper-time")

    def _check(self):
        n_in = self.n_inputs
        if self.obs_shift.shape != (n_in,) or self.obs_scale.shape != (n_in,):
            raise InvalidParameterError(f"input normalisation must have length {n_in}")
        if not (np.all(np.isfinite(self.obs_shift)) and np.all(np.isfinite(self.obs_scale))):
            raise InvalidParameterError("input normalisation holds NaN or infinite values")
        if not np.all(self.obs_scale > 0):
            raise InvalidParameterError("input scale must be > 0")
        if not self.layers:
            raise InvalidParameterError("the network has no layers")
        width = n_in
        for i, (w, b) in enumerate(self.layers):
            if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                raise InvalidParameterError(f"layer {i} has shapes {w.shape}, {b.shape}; "
                                            f"expected ({width}, n) and (n,)")
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise InvalidParameterError(f"layer {i} holds NaN or infinite weights")
            width = w.shape[1]
        want = 1 if self.kind == "action-features" else n_actions(self.n_cameras, self.noop)
        if width != want:
            raise InvalidParameterError(f"the network has {width} outputs, expected {want}")

    @property
    def n_actions(self) -> int:
        return n_actions(self.n_cameras, self.noop)

    def _forward(self, x) -> np.ndarray:
        x = (np.asarray(x, dtype=np.float32) - self.obs_shift) / self.obs_scale
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if i < last:
                np.maximum(x, 0.0, out=x)
        return x

    def q_values(self, obs) -> np.ndarray:
        """Q-values of every action for one observation (n_actions,) or a batch
        (B, n_actions)."""
        if self.kind == "action-features":
            obs = np.asarray(obs, dtype=np.float32)
            n_a = self.n_actions
            batch = obs.ndim == 3 or (obs.ndim == 2 and obs.shape[0] != n_a)
            q = self._forward(obs.reshape(-1, self.n_inputs))[:, 0]
            return q.reshape(-1, n_a) if batch else q.reshape(n_a)
        return self._forward(obs)

    def act(self, obs, mask=None) -> int:
        """Greedy action: the allowed action of highest Q-value."""
        q = self.q_values(obs)
        if mask is not None:
            q = np.where(mask, q, -np.inf)
        return int(np.argmax(q))

    def save(self, path) -> None:
        """Write the policy as a plain ``.npz`` (atomically)."""
        from coverage_opt.files import atomic_write

        arrays = {}
        for i, (w, b) in enumerate(self.layers):
            arrays[f"w{i}"], arrays[f"b{i}"] = w, b
        arrays["obs_shift"], arrays["obs_scale"] = self.obs_shift, self.obs_scale
        meta = {"schema": POLICY_SCHEMA, **self.meta}
        arrays["meta"] = np.array(json.dumps(meta))
        atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays), binary=True)

    @classmethod
    def load(cls, path) -> Policy:
        return load_policy(path)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_meta(meta: dict) -> None:
    """Types of the metadata fields the policy uses (see the module docstring);
    raises InvalidParameterError naming the field."""
    if "n_cameras" not in meta:
        raise InvalidParameterError("field 'n_cameras' is missing")
    checks = (
        ("n_cameras", lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
        ("noop", lambda v: isinstance(v, bool), "a boolean (true or false)"),
        ("reserve", lambda v: _is_int(v) and v >= 0, "an integer >= 0"),
        ("stride", lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
        ("stop_at_goal", lambda v: isinstance(v, bool), "a boolean (true or false)"),
        ("kind", lambda v: v in KINDS, "one of " + ", ".join(map(repr, KINDS))),
        ("state", lambda v: v in STATES, "one of " + ", ".join(map(repr, STATES))),
    )
    for name, ok, what in checks:
        if name in meta and not ok(meta[name]):
            raise InvalidParameterError(f"field {name!r} must be {what}, got "
                                        f"{_short(meta[name])}")


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def load_policy(path) -> Policy:
    """Read a policy ``.npz`` without executing anything from it.

    Raises
    ------
    InvalidFileError
        The file is missing, truncated, tampered with, or not a policy of this schema
        (one line naming the file and, where one is at fault, the field).
    """
    path = Path(path)
    if path.is_file() and not zipfile.is_zipfile(path):
        raise InvalidFileError(path, "not a policy .npz: no zip archive (truncated, damaged "
                                     "or another kind of file)")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            missing = {"meta", "obs_shift", "obs_scale", "w0", "b0"} - files
            if missing:
                raise InvalidFileError(path, f"not a policy file: lacks {', '.join(sorted(missing))}")
            raw = z["meta"]
            if raw.dtype.kind != "U" or raw.ndim != 0:
                raise InvalidFileError(path, "field 'meta' must be one JSON string")
            text = str(raw[()])
            if len(text) > 1_000_000:
                raise InvalidFileError(path, "field 'meta' is longer than 1,000,000 characters")
            try:
                meta = json.loads(text)
            except RecursionError:
                raise InvalidFileError(path, "field 'meta': JSON nested too deeply") from None
            layers = []
            i = 0
            while f"w{i}" in files:
                if f"b{i}" not in files:
                    raise InvalidFileError(path, f"layer {i} has weights but no bias")
                layers.append((np.array(z[f"w{i}"]), np.array(z[f"b{i}"])))
                i += 1
            shift, scale = np.array(z["obs_shift"]), np.array(z["obs_scale"])
    except InvalidFileError:
        raise
    except FileNotFoundError:
        raise InvalidFileError(path, "no such file") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile,
            json.JSONDecodeError) as exc:
        raise InvalidFileError(path, f"not a readable policy .npz ({type(exc).__name__}: "
                                     f"{str(exc)[:200]})") from None
    if not isinstance(meta, dict) or meta.get("schema") != POLICY_SCHEMA:
        got = meta.get("schema") if isinstance(meta, dict) else None
        raise InvalidFileError(path, f"unknown schema {_short(got)}, expected {POLICY_SCHEMA!r}")
    for name, arr in [("obs_shift", shift), ("obs_scale", scale)] + [
            (f"w{i}", w) for i, (w, _) in enumerate(layers)] + [
            (f"b{i}", b) for i, (_, b) in enumerate(layers)]:
        if arr.dtype.kind != "f":
            raise InvalidFileError(path, f"field {name!r} must be a floating-point array")
        if not np.all(np.isfinite(arr)):
            raise InvalidFileError(path, f"field {name!r} holds NaN or infinite values")
    try:
        return Policy(layers, shift, scale, meta)
    except (InvalidParameterError, KeyError, TypeError, ValueError) as exc:
        raise InvalidFileError(path, f"inconsistent policy: {exc}") from None


def default_policy_path() -> Path:
    """Where the shipped policy for the default scenario lies."""
    return Path(__file__).resolve().parent.parent / "data" / "rl_policy.npz"


def all_at_goal(poses, goal, steps: Steps) -> bool:
    return bool(np.all(at_goal(poses, goal, steps)))

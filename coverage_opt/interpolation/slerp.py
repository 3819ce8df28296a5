"""The paper's slerp baselines (Sec. 2.3.1): ``st``, ``sd``, ``sv``.

Each camera's plan is the straight line from its start to its goal in
``(x, y, Q_X, Q_Y)``, cut into unit steps. With ``n`` the signed step counts of
the four coordinates and ``L = |n|_1``, step ``s + 1`` of the plan goes to the
coordinate that lags most behind its proportional share ``|n_d| (s + 1) / L``
(ties: x, y, Q_X, Q_Y in that order), which is how slerp interleaves them. The
next planned step is worked out from the current poses, so a blocked step simply
stays next in line.

A step that is illegal (out of bounds, or the camera would come closer than
``d_col`` to another) is never proposed: the procedure tries the next camera in
its own order, and proposes no action (-1) when every camera is blocked or home.
"""

from __future__ import annotations

import math

import numpy as np

from coverage_opt.interpolation.base import (
    N_MOVES,
    InterpolationContext,
    Interpolator,
    move_index,
    steps_to_goal,
)

__all__ = ["StraightTurns", "FurthestDistance", "GreedyVisibility", "planned_move",
           "plan_moves"]


def planned_move(total, remaining) -> int | None:
    """The next unit step of a straight-line plan, as a move index in [0, 8).

    Parameters
    ----------
    total : array_like of int, shape (4,)
        Signed step counts of the whole plan over (x, y, Q_X, Q_Y).
    remaining : array_like of int, shape (4,)
        Signed steps still to go. When they no longer lie on the plan (a camera
        pushed off it), the plan restarts from here.

    Returns
    -------
    int or None
        None when nothing remains.

    Examples
    --------
    >>> planned_move([2, -1, 0, 0], [2, -1, 0, 0])  # +x first: it has the larger share
    0
    >>> planned_move([2, -1, 0, 0], [1, -1, 0, 0])  # then -y
    3
    """
    total = np.asarray(total, dtype=np.int64)
    rem = np.asarray(remaining, dtype=np.int64)
    if not rem.any():
        return None
    if np.any(rem * total < 0) or np.any(np.abs(rem) > np.abs(total)):
        total = rem
    mag = np.abs(total)
    length = int(mag.sum())
    done = mag - np.abs(rem)
    s = int(done.sum())
    lag = mag * (s + 1) / length - done
    lag[rem == 0] = -np.inf
    d = int(np.argmax(lag))
    return move_index(d, rem[d])


def planned_move_list(total, rem) -> int | None:
    """:func:`planned_move` on plain lists of ints (the per-frame hot path)."""
    r0, r1, r2, r3 = rem
    if not (r0 or r1 or r2 or r3):
        return None
    t0, t1, t2, t3 = total
    if (r0 * t0 < 0 or r1 * t1 < 0 or r2 * t2 < 0 or r3 * t3 < 0 or abs(r0) > abs(t0)
            or abs(r1) > abs(t1) or abs(r2) > abs(t2) or abs(r3) > abs(t3)):
        t0, t1, t2, t3 = r0, r1, r2, r3
    m0, m1, m2, m3 = abs(t0), abs(t1), abs(t2), abs(t3)
    d0, d1, d2, d3 = m0 - abs(r0), m1 - abs(r1), m2 - abs(r2), m3 - abs(r3)
    s1 = d0 + d1 + d2 + d3 + 1
    length = m0 + m1 + m2 + m3
    # the same arithmetic as planned_move (mag * (s + 1) / length - done), so ties agree
    best, best_lag = -1, -math.inf
    if r0:
        best, best_lag = 0, m0 * s1 / length - d0
    if r1 and m1 * s1 / length - d1 > best_lag:
        best, best_lag = 1, m1 * s1 / length - d1
    if r2 and m2 * s1 / length - d2 > best_lag:
        best, best_lag = 2, m2 * s1 / length - d2
    if r3 and m3 * s1 / length - d3 > best_lag:
        best = 3
    return 2 * best + (0 if rem[best] > 0 else 1)


def plan_moves(total) -> list[int]:
    """The whole straight-line plan of signed step counts ``total`` (4,) as move indices.

    Examples
    --------
    >>> plan_moves([3, 0, -1, 0])
    [0, 0, 5, 0]
    """
    total = np.asarray(total, dtype=np.int64)
    rem = total.copy()
    out = []
    while rem.any():
        m = planned_move(total, rem)
        out.append(m)
        rem[m // 2] -= 1 if m % 2 == 0 else -1
    return out


_HOLD_FRAMES = 60


class _SlerpBase(Interpolator):
    """Shared state: each camera's whole plan, and cheap per-frame bookkeeping.

    The per-frame work of ``st`` and ``sd`` is a few dozen scalar operations, so it
    is done on Python floats: numpy's per-call overhead would dominate it.
    """

    def reset(self, ctx: InterpolationContext, seed=None) -> None:
        super().reset(ctx, seed)
        self.total = steps_to_goal(ctx.start, ctx.goal, ctx.steps).tolist()
        g = np.asarray(ctx.goal, dtype=float)
        self._goal = [[row[0], row[1], row[3], row[4]] for row in g.tolist()]
        self._size = ctx.steps.per_dof().tolist()
        w = ctx.scene.wall
        self._wall = (w.radius**2, w.center_z, w.bound)
        self._d_col2 = ctx.camera.d_col**2
        self._offsets = np.asarray(ctx.scene.wall_offset, dtype=float).tolist()
        # camera -> (move it may not make, frame the hold started, steps it had
        # left along the other translation then): undoing a
        # sidestep while still beside the camera it avoids would only deadlock again
        self._hold: dict[int, tuple[int, int, int]] = {}
        # steps along the way that take a camera clear past another one
        self._pass_steps = int(math.ceil(2 * ctx.camera.d_col / self._size[0])) + 1

    def _remaining(self, plist):
        """Signed steps to go (N_C lists of 4 ints) from poses as nested lists."""
        size = self._size
        return [[round((g[0] - p[0]) / size[0]), round((g[1] - p[1]) / size[1]),
                 round((g[2] - p[3]) / size[2]), round((g[3] - p[4]) / size[3])]
                for p, g in zip(plist, self._goal, strict=True)]

    def _remaining_one(self, plist, cam):
        p, g, size = plist[cam], self._goal[cam], self._size
        return [round((g[0] - p[0]) / size[0]), round((g[1] - p[1]) / size[1]),
                round((g[2] - p[3]) / size[2]), round((g[3] - p[4]) / size[3])]

    def _release_holds(self, frame, rem):
        """A sidestep may be undone once the camera has got past what blocked it:
        it has gone ``_pass_steps`` steps along the other translation, or has none
        left there (or after ``_HOLD_FRAMES`` frames in any case)."""
        for cam, (move, since, base) in list(self._hold.items()):
            other = abs(rem[cam][1 - move // 2])
            if other == 0 or other <= base - self._pass_steps or frame - since > _HOLD_FRAMES:
                del self._hold[cam]

    def _ok(self, frame, plist, cam, move) -> bool:
        """Legal and not undoing a sidestep that is still needed."""
        h = self._hold.get(cam)
        if h is not None and h[0] == move:
            return False
        return self._legal(frame, plist, cam, move)

    def _legal(self, frame, plist, cam, move) -> bool:
        """Whether ``move`` of ``cam`` is legal, as :func:`apply_action` decides."""
        r2, cz, bound = self._wall
        p = plist[cam]
        x, y = p[0], p[1]
        if move < 4:
            delta = self._size[0] if move % 2 == 0 else -self._size[0]
            if move < 2:
                x += delta
            else:
                y += delta
            if abs(x) > bound + 1e-9 or abs(y) > bound + 1e-9 or x * x + y * y > r2:
                return False
        z = cz + self._offsets[frame] + math.sqrt(max(r2 - x * x - y * y, 0.0))
        # the others' z are on the same wall, at the same offset
        for j, q in enumerate(plist):
            if j != cam:
                dx, dy, dz = q[0] - x, q[1] - y, q[2] - z
                if dx * dx + dy * dy + dz * dz < self._d_col2:
                    return False
        return True

    def _next_move(self, cam, rem):
        return planned_move_list(self.total[cam], rem[cam])

    def _unblock(self, frame, plist, rem, order):
        """An action when every camera's next step is blocked: first any other step
        toward the goal (cameras in ``order``, larger remainders first), then a
        sideways translation that best clears the other cameras."""
        for cam in order:
            r = rem[cam]
            for d in sorted(range(4), key=lambda k: -abs(r[k])):
                if r[d]:
                    m = move_index(d, r[d])
                    if self._ok(frame, plist, cam, m):
                        return cam * N_MOVES + m
        # sideways (a coordinate with nothing left to go) before backwards
        best, best_key = -1, None
        for cam in order:
            if not any(rem[cam]):
                continue
            for m in range(4):
                if self._ok(frame, plist, cam, m):
                    h = self._hold.get(cam)
                    side = rem[cam][m // 2] == 0 or (h is not None and h[0] == m ^ 1)
                    key = (side, self._clearance(plist, cam, m))
                    if best_key is None or key > best_key:
                        best, best_key = cam * N_MOVES + m, key
        if best >= 0:
            cam, m = divmod(best, N_MOVES)
            if (m // 2 < 2 and rem[cam][m // 2] * (1 if m % 2 == 0 else -1) <= 0):
                h = self._hold.get(cam)
                if h is None or h[0] != m ^ 1:  # m ^ 1 is the opposite move
                    self._hold[cam] = (m ^ 1, frame, abs(rem[cam][1 - m // 2]))
        return best

    def _clearance(self, plist, cam, move):
        p = list(plist[cam])
        p[move // 2] += self._size[0] if move % 2 == 0 else -self._size[0]
        return min(((q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2) for j, q in enumerate(plist)
                   if j != cam) if len(plist) > 1 else 0.0


class StraightTurns(_SlerpBase):
    """``st``: ordinal turn taking. Cameras execute their next planned step in turn,
    round-robin; a camera that is home or blocked passes its turn to the next.

    Examples
    --------
    >>> StraightTurns().name
    'st'
    """

    name = "st"
    description = ("straight-line plans in (x, y, Q_X, Q_Y) cut into unit steps, "
                   "round-robin over cameras")

    def reset(self, ctx, seed=None):
        super().reset(ctx, seed)
        self._turn = 0

    def act(self, frame, poses):
        plist = poses.tolist()
        if self._hold:
            self._release_holds(frame, self._remaining(plist))
        n_c = len(plist)
        order = [(self._turn + k) % n_c for k in range(n_c)]
        for cam in order:  # only the cameras asked need their remainders
            m = planned_move_list(self.total[cam], self._remaining_one(plist, cam))
            if m is not None and self._ok(frame, plist, cam, m):
                self._turn = (cam + 1) % n_c
                return cam * N_MOVES + m
        a = self._unblock(frame, plist, self._remaining(plist), order)
        if a >= 0:
            self._turn = (a // N_MOVES + 1) % n_c
        return a


class FurthestDistance(_SlerpBase):
    """``sd``: the step goes to the camera and coordinate furthest from the goal, in
    unit steps (eq. 13, 14); ties go to the lower camera index, then to x, y, Q_X,
    Q_Y in that order. When that step is blocked, the next furthest pair moves.

    Examples
    --------
    >>> FurthestDistance().name
    'sd'
    """

    name = "sd"
    description = "the camera and coordinate furthest from its goal (eq. 13, 14)"

    def act(self, frame, poses):
        plist = poses.tolist()
        rem = self._remaining(plist)
        if self._hold:
            self._release_holds(frame, rem)
        pairs = [(-abs(r[d]), cam, d) for cam, r in enumerate(rem) for d in range(4) if r[d]]
        if not pairs:
            return -1
        _, cam, d = min(pairs)  # eq. 14; usually legal, so sort only when it is not
        m = move_index(d, rem[cam][d])
        if self._ok(frame, plist, cam, m):
            return cam * N_MOVES + m
        pairs.sort()
        for _, cam, d in pairs:
            m = move_index(d, rem[cam][d])
            if self._ok(frame, plist, cam, m):
                return cam * N_MOVES + m
        return self._unblock(frame, plist, rem, sorted({cam for _, cam, _ in pairs}))


class GreedyVisibility(_SlerpBase):
    """``sv``: among every camera's next planned step, the one after which eq. 3
    (binary semantics, ``sum_j w_j v_j`` at the new poses on the current frame) is
    largest.

    Ties, which the binary objective has often, go to the larger ``sum_j w_j
    O_VR[j]`` (the soft coverage), then to the camera with most steps left, then to
    the lower camera index.

    Examples
    --------
    >>> GreedyVisibility().name
    'sv'
    """

    name = "sv"
    description = "among every camera's next planned step, the one maximising eq. 3"

    def reset(self, ctx, seed=None):
        from coverage_opt.interpolation.fastscore import FrameScorer

        super().reset(ctx, seed)
        self.scorer = FrameScorer(ctx.scene, ctx.camera, ctx.eps)

    def act(self, frame, poses):
        plist = poses.tolist()
        rem = self._remaining(plist)
        if self._hold:
            self._release_holds(frame, rem)
        acts = []
        for cam in range(len(plist)):
            m = self._next_move(cam, rem)
            if m is not None and self._ok(frame, plist, cam, m):
                acts.append(cam * N_MOVES + m)
        if not acts:
            return self._unblock(frame, plist, rem, range(len(plist)))
        if len(acts) == 1:
            return acts[0]
        left = np.abs(np.asarray(rem)).sum(axis=1)
        return choose_best(self.scorer, frame, poses, self.ctx, acts, left)


def choose_best(scorer, frame, poses, ctx, acts, tiebreak, include_current=None):
    """The action of ``acts`` with the best eq. 3 after it, ties broken as documented
    in :class:`GreedyVisibility` (soft coverage, then larger ``tiebreak`` of the
    moved camera, then list order)."""
    from coverage_opt.interpolation.base import action_poses

    sc = ctx.scene
    off = float(sc.wall_offset[frame])
    new, _ = action_poses(poses, ctx.steps, sc.wall, off)
    acts = np.asarray(acts, dtype=np.int64)
    cams = acts // N_MOVES
    A = scorer.coverage(frame, poses)
    rows = scorer.coverage(frame, new[acts])
    binary, soft = scorer.swap_scores(frame, A, cams, rows)
    # lexsort: last key is primary; negate for descending, keep list order last
    order = np.lexsort((np.arange(len(acts)), -np.asarray(tiebreak)[cams], -soft, -binary))
    return int(acts[order[0]])

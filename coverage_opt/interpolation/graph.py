"""``graph``: route planning per camera on its pose lattice (beyond the paper).

At reset, each camera gets a lattice of poses in unit steps of (x, y, Q_X, Q_Y):
the straight-line plan from start to goal widened by a corridor of a few steps,
inside the bounds. Edges are the legal one-step moves between lattice poses. A
move into pose ``v`` costs ``1 + lam (1 - r(v))``, where ``r(v)`` in [0, 1] is how
much camera i at ``v`` adds to eq. 3 (binary semantics) given the other cameras
on their straight lines at the time camera i is expected there: the weighted
points that the others leave short of two views and that ``v`` completes. The
route is networkx's Dijkstra path; ``lam`` is the largest (found by bisection)
whose route still fits the camera's share of the horizon, so every route reaches
the goal in time (``lam`` near 0 gives a shortest route).

The routes read future frames (the frames where a camera is expected to pass), so
``graph`` is not causal (:attr:`~coverage_opt.interpolation.base.Interpolator.causal`);
``GraphPlanner(causal=True)`` is its causal mode: the frame current at reset (frame 0)
stands for every future frame, as live planning needs.

Execution is as in ``sv``: each frame, among the cameras' next route steps that are
legal, the one with the best eq. 3 on that frame (ties as in ``sv``). A camera
pushed off its route (a detour around another camera) is routed again from where
it stands; when the routes left no longer fit the frames left, every camera is
routed again on shortest routes.
"""

from __future__ import annotations

import itertools

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.interpolation.core import on_wall
from coverage_opt.interpolation.fastscore import COVER_TOL, FrameScorer
from coverage_opt.interpolation.moves import N_MOVES, move_index
from coverage_opt.interpolation.plans import PlanFollower, plan_moves
from coverage_opt.validation import check_int, check_number

__all__ = ["GraphPlanner"]

_LAM_MIN = 1e-3  # breaks ties among shortest routes by reward without lengthening them


class GraphPlanner(PlanFollower):
    """Per-camera reward-weighted shortest routes on a pose lattice (networkx).

    Parameters
    ----------
    corridor : tuple of 4 int
        How many steps the lattice extends beyond the straight-line plan in x, y,
        Q_X and Q_Y.
    margin : int
        Frames kept in reserve beyond the planned route lengths (for detours).
    time_bins : int
        The horizon is cut into this many periods; a lattice pose is scored on the
        middle frame of the period in which its camera is expected to pass.
    point_stride : int
        Score routes on every ``point_stride``-th point (planning only).
    lam_max : float
        Largest reward weight tried.
    causal : bool
        Score every lattice pose on the frame current at reset instead of the future
        frame where its camera is expected to pass (the causal mode; default off).

    Examples
    --------
    >>> GraphPlanner(corridor=(1, 1, 0, 0)).corridor
    (1, 1, 0, 0)
    """

    name = "graph"
    description = ("per-camera routes on the pose lattice (networkx), rewarding points the "
                   "others miss")
    free_moves = True
    causal = False  # the routes score future frames; GraphPlanner(causal=True) does not

    def __init__(self, corridor=(3, 3, 0, 0), margin: int = 6, time_bins: int = 8,
                 point_stride: int = 8, lam_max: float = 64.0, causal: bool = False):
        corridor = tuple(int(c) for c in corridor)
        if len(corridor) != 4 or min(corridor) < 0:
            raise InvalidParameterError(f"corridor must be 4 integers >= 0, got {corridor!r}")
        self.margin = check_int(margin, "margin", min=0)
        self.time_bins = check_int(time_bins, "time_bins", min=1)
        self.point_stride = check_int(point_stride, "point_stride", min=1)
        self.lam_max = check_number(lam_max, "lam_max", min=0, min_open=True)
        self.corridor = corridor
        self.causal = bool(causal)

    # -- planning ---------------------------------------------------------------

    def reset(self, ctx, seed=None):
        """Build each camera's lattice and route, and its share of the horizon.

        Each camera's step budget is its plan length plus its share (in proportion to
        that length) of the frames left over beyond ``margin``; its route is the one
        of the largest ``lam`` that fits it.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera and frames.
        seed : int, optional
            Unused (the routes are deterministic).
        """
        import networkx as nx  # noqa: F401  (fail here, not mid-run, when it is missing)

        super().reset(ctx, seed)
        self.scorer = FrameScorer(ctx.scene, ctx.camera, ctx.eps)
        self._start = np.asarray(ctx.start, dtype=float)
        total = np.asarray(self.total, dtype=np.int64)
        lengths = np.abs(total).sum(axis=1)
        slack = max(0, ctx.n_frames - self.margin - int(lengths.sum()))
        share = np.floor(slack * lengths / max(int(lengths.sum()), 1)).astype(int)
        self.budget = lengths + share
        self.graphs, self.reward, self.routes, self.lam = [], [], [], []
        for cam in range(total.shape[0]):
            g, r = self._lattice(cam, total)
            self.graphs.append(g)
            self.reward.append(r)
            lam, route = self._fit_route(cam, (0, 0, 0, 0), self.budget[cam])
            self.lam.append(lam)
            self.routes.append(route)

    def _lattice(self, cam, total):
        """The lattice graph of one camera and the reward of each of its nodes."""
        import networkx as nx

        ctx = self.ctx
        plan = plan_moves(total[cam])
        states = [np.zeros(4, dtype=np.int64)]
        for m in plan:
            nxt = states[-1].copy()
            nxt[m // 2] += 1 if m % 2 == 0 else -1
            states.append(nxt)
        states = np.array(states)
        box = [range(-c, c + 1) for c in self.corridor]
        offsets = np.array(list(itertools.product(*box)), dtype=np.int64)
        cand = (states[:, None, :] + offsets[None, :, :]).reshape(-1, 4)
        prog = np.repeat(np.arange(len(states)), len(offsets))
        # keep each node once, at the earliest plan state that reaches it
        _, first = np.unique(cand, axis=0, return_index=True)
        nodes, prog = cand[first], prog[first]
        size = ctx.steps.per_dof()
        pose = np.repeat(self._start[cam][None, :], len(nodes), axis=0)
        pose[:, [0, 1, 3, 4]] += nodes * size
        wall = ctx.scene.wall
        inside = on_wall(pose[:, 0], pose[:, 1], wall)
        nodes, prog, pose = nodes[inside], prog[inside], pose[inside]
        frac = prog / max(len(states) - 1, 1)
        reward = self._node_reward(cam, pose, frac)
        keys = [tuple(int(v) for v in n) for n in nodes]
        index = {k: i for i, k in enumerate(keys)}
        g = nx.DiGraph()
        g.add_nodes_from(keys)
        unit = [tuple(int(d == e) * sgn for e in range(4)) for d in range(4) for sgn in (1, -1)]
        g.add_edges_from((k, nb) for k in keys for u in unit
                         if (nb := (k[0] + u[0], k[1] + u[1], k[2] + u[2], k[3] + u[3])) in index)
        return g, {k: float(reward[i]) for k, i in index.items()}

    def _node_reward(self, cam, pose, frac):
        """Marginal eq. 3 value of each lattice pose, normalised to [0, 1]."""
        ctx = self.ctx
        sc = ctx.scene
        n_f = ctx.n_frames
        bins = np.minimum((frac * self.time_bins).astype(int), self.time_bins - 1)
        out = np.zeros(len(pose))
        scorer = FrameScorer(sc, ctx.camera, ctx.eps, stride=self.point_stride)
        for b in np.unique(bins):
            tau = (b + 0.5) / self.time_bins
            # causal mode: the current frame (reset's, 0) stands for the future
            frame = 0 if self.causal else min(int(tau * (n_f - 1)), n_f - 1)
            off = float(sc.wall_offset[frame])
            others = self._start + tau * (np.asarray(ctx.goal) - self._start)
            others = np.delete(sc.wall.place(others, off), cam, axis=0)
            o = scorer.coverage(frame, others).sum(axis=0)
            w = scorer.weights(frame)
            sel = bins == b
            p = sc.wall.place(pose[sel], off)
            rows = scorer.coverage(frame, p)
            gain = ((o[None, :] + rows >= 2.0 - COVER_TOL) & (o[None, :] < 2.0 - COVER_TOL)) @ w
            out[sel] = gain
        top = out.max() if out.size else 0.0
        return out / top if top > 0 else out

    def _route(self, cam, source, lam):
        import networkx as nx

        r = self.reward[cam]
        goal = tuple(int(v) for v in self.total[cam])
        return nx.dijkstra_path(self.graphs[cam], source, goal,
                                weight=lambda u, v, d: 1.0 + lam * (1.0 - r[v]))

    def _fit_route(self, cam, source, budget):
        """Largest ``lam`` (bisection) whose route from ``source`` has at most
        ``budget`` steps; the shortest route when none does."""
        best = (_LAM_MIN, self._route(cam, source, _LAM_MIN))
        if len(best[1]) - 1 > budget:
            return best
        route = self._route(cam, source, self.lam_max)
        if len(route) - 1 <= budget:
            return self.lam_max, route
        lo, hi = _LAM_MIN, self.lam_max
        for _ in range(7):
            mid = 0.5 * (lo + hi)
            route = self._route(cam, source, mid)
            if len(route) - 1 <= budget:
                lo, best = mid, (mid, route)
            else:
                hi = mid
        return best

    # -- execution --------------------------------------------------------------

    def _node(self, plist, cam):
        size = self.step_sizes
        p, s = plist[cam], self._start[cam]
        return (round((p[0] - s[0]) / size[0]), round((p[1] - s[1]) / size[1]),
                round((p[3] - s[3]) / size[2]), round((p[4] - s[4]) / size[3]))

    def _route_left(self, cam, node):
        try:
            return self.routes[cam].index(node)
        except ValueError:
            return None

    def _reroute(self, cam, node, shortest=False):
        if node not in self.graphs[cam]:
            # off the lattice: straight back onto the plan
            self.routes[cam] = [node]
            return
        lam = _LAM_MIN if shortest else self.lam[cam]
        self.routes[cam] = self._route(cam, node, lam)

    def act(self, frame, poses):
        """The allowed next route step with the best eq. 3 on ``frame`` (ties as in ``sv``).

        Cameras off their routes are routed again first, and every camera on a
        shortest route when the routes left no longer fit the frames left.

        Parameters
        ----------
        frame : int
            Index of the current frame.
        poses : ndarray (N_C, 5)
            The poses before the action, z on the frame's wall.

        Returns
        -------
        int
            ``camera * 8 + move``, or -1 for no action.
        """
        plist = poses.tolist()
        rem = self.remaining(plist)
        if self.holds:
            self.release_holds(frame, rem)
        n_c = len(plist)
        nodes = [self._node(plist, c) for c in range(n_c)]
        pos = []
        for c in range(n_c):
            p = self._route_left(c, nodes[c])
            if p is None:
                self._reroute(c, nodes[c])
                p = 0
            pos.append(p)
        left_steps = [max(len(self.routes[c]) - 1 - pos[c], 0) if any(rem[c]) else 0
                      for c in range(n_c)]
        if sum(left_steps) > self.ctx.n_frames - frame - 1:
            for c in range(n_c):
                if any(rem[c]):
                    self._reroute(c, nodes[c], shortest=True)
            pos = [0] * n_c
            left_steps = [len(self.routes[c]) - 1 if any(rem[c]) else 0 for c in range(n_c)]
        acts = []
        for c in range(n_c):
            if not any(rem[c]):
                continue
            route = self.routes[c]
            if pos[c] + 1 < len(route):
                nxt = route[pos[c] + 1]
                diff = [b - a for a, b in zip(nodes[c], nxt, strict=True)]
                d = next(i for i in range(4) if diff[i])
                m = move_index(d, diff[d])
            else:  # route exhausted off the lattice: straight toward the goal
                m = self.next_move(c, rem)
            if m is not None and self.allowed(frame, plist, c, m):
                acts.append(c * N_MOVES + m)
        if not acts:
            return self.unblock(frame, plist, rem, range(n_c))
        if len(acts) == 1:
            return acts[0]
        return self.scorer.best_action(frame, poses, self.ctx.steps, acts, np.asarray(left_steps))


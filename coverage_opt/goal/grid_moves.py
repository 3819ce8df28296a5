"""Moves on selections of instances with conflicts and a budget.

:class:`GridMoves` builds seeded greedy selections and improves them by moves of one
or two cameras at once that keep the budget and break no conflict; the global goal
search (:mod:`coverage_opt.goal.global_goal`) runs it on its candidate grid.
"""

from __future__ import annotations

import time

import numpy as np

from coverage_opt import tolerance
from coverage_opt.model import Instance
from coverage_opt.validation import check_int

__all__ = ["GridMoves", "pair_moves"]


class GridMoves:
    """Moves on a selection of an instance with conflicts and a budget.

    Every move keeps the budget and breaks no conflict, and is taken only when it
    gains, so a selection never gets worse. :meth:`improve` alternates the best
    single-camera move (cheap) until none gains with one round of the best move of
    two cameras at once; :meth:`construct` draws a seeded greedy start.

    Parameters
    ----------
    inst : Instance
        The instance, its conflicts and its budget.
    """

    def __init__(self, inst: Instance):
        self.inst = inst
        self.a, self.w = inst.coverage, inst.weights
        self.n_c, self.n_k = inst.n_cameras, inst.n_candidates
        self.cost = inst.motion_cost
        self.budget = tolerance.budget_limit(inst)
        self.conf = {(i, t): inst.conflict_matrix(i, t) for i in range(self.n_c)
                     for t in range(self.n_c) if t != i} if inst.has_conflicts else {}
        self.binary = inst.semantics == "binary"
        #: each camera's best value at each point (N_C, N_P)
        self.u = self.a.max(axis=1)
        #: what ended the last :meth:`improve`: "converged", "rounds" or "time"
        self.stopped_by = "converged"
        #: rounds of moves the last :meth:`improve` ran
        self.rounds = 0

    def value_at(self, base, block, w):
        """Binary coverage value of ``base + block`` on a subset of the points.

        Parameters
        ----------
        base : ndarray (P',)
            Sums of the other cameras at those points.
        block : ndarray (K, P')
            One camera's candidates at those points.
        w : ndarray (P',)
            Their weights.

        Returns
        -------
        ndarray (K,)
        """
        return tolerance.covered(base[None, :] + block) @ w

    def value(self, sums):
        """Eq. 3 of per-point coverage sums in the instance's semantics.

        Parameters
        ----------
        sums : ndarray (..., N_P)
            Coverage summed over the cameras, per point.

        Returns
        -------
        float or ndarray
            ``sum_j w_j v_j``, with ``v_j`` the covered indicator (binary) or
            ``min(1, sums / 2)`` (soft); one value per leading index.
        """
        if self.binary:
            return tolerance.covered(sums) @ self.w
        return np.minimum(1.0, 0.5 * sums) @ self.w

    def objective(self, sel) -> float:
        """The objective of a selection (its motion cost and conflicts aside).

        Parameters
        ----------
        sel : array_like of int (N_C,)
            One candidate index per camera.

        Returns
        -------
        float
        """
        return float(self.value(self.a[np.arange(self.n_c), sel].sum(axis=0)))

    def allowed(self, sel, i, skip=(), placed=None):
        """Candidates of ``i`` that conflict with none of the other cameras' choices
        (``placed``: only those cameras; ``skip``: not those).

        Parameters
        ----------
        sel : array_like of int (N_C,)
            The cameras' current choices.
        i : int
            The camera whose candidates are tested.
        skip : container of int
            Cameras left out of the test.
        placed : iterable of int, optional
            The only cameras tested against (default: all).

        Returns
        -------
        ndarray of bool (N_K,)
        """
        ok = np.ones(self.n_k, dtype=bool)
        cams = range(self.n_c) if placed is None else placed
        for t in cams:
            if t != i and t not in skip and (i, t) in self.conf:
                ok &= ~self.conf[(i, t)][:, sel[t]]
        return ok

    def _single(self, sel, cur):
        """Best single-camera moves until none gains."""
        while True:
            sums = self.a[np.arange(self.n_c), sel].sum(axis=0)
            spent = float(self.cost[np.arange(self.n_c), sel].sum())
            best = (cur + tolerance.gain_tol(cur), None)
            for i in range(self.n_c):
                left = self.budget - (spent - self.cost[i, sel[i]])
                ok = self.allowed(sel, i) & (self.cost[i] <= left)
                vals = np.where(ok, self.value(sums - self.a[i, sel[i]] + self.a[i]), -np.inf)
                k = int(np.argmax(vals))
                if vals[k] > best[0]:
                    best = (float(vals[k]), (i, k))
            if best[1] is None:
                return sel, cur
            sel[best[1][0]] = best[1][1]
            cur = best[0]

    def _pair_round(self, sel, cur, t_end, top):
        """The best move of two cameras at once (None when none gains)."""
        a, cost = self.a, self.cost
        sums = a[np.arange(self.n_c), sel].sum(axis=0)
        spent = float(cost[np.arange(self.n_c), sel].sum())
        best = (cur + tolerance.gain_tol(cur), None)
        for i in range(self.n_c):
            for i2 in range(i + 1, self.n_c):
                if t_end is not None and time.perf_counter() >= t_end:
                    self.stopped_by = "time"
                    return best
                rest = sums - a[i, sel[i]] - a[i2, sel[i2]]
                left = self.budget - (spent - cost[i, sel[i]] - cost[i2, sel[i2]])
                ok1 = self.allowed(sel, i, skip=(i2,)) & (cost[i] <= left)
                single = np.where(ok1, self.value(rest + a[i2, sel[i2]] + a[i]), -np.inf)
                live = None
                if self.binary:
                    # points covered whatever the pair does count as a constant; those
                    # it cannot cover count nothing (float addition is monotone, so
                    # both tests agree with the full sums)
                    done = tolerance.covered(rest)
                    live = ~done & tolerance.covered((rest + self.u[i]) + self.u[i2])
                    const = float(self.w[done].sum())
                    rest_l, w_l = rest[live], self.w[live]
                    a_il, a_i2l = a[i][:, live], a[i2][:, live]
                for k in np.argsort(-single, kind="stable")[:top]:
                    if not np.isfinite(single[k]):
                        break
                    trial = sel.copy()
                    trial[i] = k
                    ok2 = self.allowed(trial, i2) & (cost[i2] <= left - cost[i, k])
                    if not ok2.any():
                        continue
                    if live is None:
                        pv = self.value(rest[None, :] + a[i, k][None, :] + a[i2])
                    else:
                        # only the points the pair can still change (binary)
                        pv = const + self.value_at(rest_l + a_il[k], a_i2l, w_l)
                    vals = np.where(ok2, pv, -np.inf)
                    k2 = int(np.argmax(vals))
                    if vals[k2] > best[0]:
                        best = (float(vals[k2]), (i, int(k), i2, k2))
        return best

    def improve(self, selection, *, time_limit: float | None = 10.0, top: int = 24,
                max_rounds: int | None = None):
        """``selection`` improved by single and pair moves until none gains, or
        ``max_rounds`` rounds of pair moves, or ``time_limit`` seconds; never worse
        than ``selection``.

        A round is the single moves until none gains, then the best pair move. With
        ``max_rounds`` the result depends only on the inputs (the rounds are counted,
        not timed); ``time_limit`` is then a guard. :attr:`stopped_by` says what ended
        the last call: ``"converged"``, ``"rounds"`` or ``"time"``, and
        :attr:`rounds` how many rounds it ran.

        Parameters
        ----------
        selection : array_like of int (N_C,)
            A feasible selection.
        time_limit : float or None
            Seconds of moves (None: no clock).
        top : int
            Candidates of the first camera of a pair tried against the second's.
        max_rounds : int or None
            Rounds of moves (None: no count).

        Returns
        -------
        ndarray of int64 (N_C,)
        """
        if max_rounds is not None:
            check_int(max_rounds, "max_rounds", min=0)
        sel = np.array(selection, dtype=np.int64)
        t_end = None if time_limit is None else time.perf_counter() + time_limit
        cur = self.objective(sel)
        self.stopped_by, self.rounds = "converged", 0
        while True:
            if max_rounds is not None and self.rounds >= max_rounds:
                self.stopped_by = "rounds"
                break
            if t_end is not None and time.perf_counter() >= t_end:
                self.stopped_by = "time"
                break
            self.rounds += 1
            sel, cur = self._single(sel, cur)
            gain, move = self._pair_round(sel, cur, t_end, top)
            if move is None:
                break
            i, k, i2, k2 = move
            sel[i], sel[i2] = k, k2
            cur = gain
        return sel

    def construct(self, rng, *, choose_among: int = 5):
        """A seeded greedy start: cameras in random order, each taking one of its
        ``choose_among`` best candidates (by the soft value, since one camera alone
        covers nothing in the binary sense) among those that conflict with none of
        the cameras placed so far and keep the budget; None if some camera has none.

        Parameters
        ----------
        rng : numpy.random.Generator
            Draws the order of the cameras and each one's candidate.
        choose_among : int
            How many of its best candidates a camera draws from.

        Returns
        -------
        ndarray of int64 (N_C,) or None
        """
        sel = np.zeros(self.n_c, dtype=np.int64)
        placed: list = []
        sums = np.zeros(self.a.shape[2])
        spent = 0.0
        for i in rng.permutation(self.n_c):
            ok = self.allowed(sel, int(i), placed=placed) & (self.cost[i] <= self.budget - spent)
            if not ok.any():
                return None
            vals = np.where(ok, np.minimum(1.0, 0.5 * (sums + self.a[i])) @ self.w, -np.inf)
            order = np.argsort(-vals, kind="stable")
            top = order[:min(choose_among, int(ok.sum()))]
            k = int(rng.choice(top))
            sel[i] = k
            placed.append(int(i))
            sums = sums + self.a[i, k]
            spent += float(self.cost[i, k])
        return sel


def pair_moves(inst: Instance, selection, *, time_limit: float | None = 10.0, top: int = 24,
               max_rounds: int | None = None):
    """Improve a feasible selection of an instance with conflicts by moves of one or two
    cameras at once until none gains or ``time_limit`` (:meth:`GridMoves.improve`).

    For each pair of cameras, the ``top`` candidates of the first (ranked with the
    second at its current candidate) are tried against every candidate of the
    second; moves that break the budget or a conflict are skipped. The result is
    never worse than ``selection``.

    Parameters
    ----------
    inst : Instance
        The instance, its conflicts and its budget.
    selection : array_like of int (N_C,)
        A feasible selection.
    time_limit : float or None
        Seconds of moves (None: no clock).
    top : int
        Candidates of the first camera of a pair tried against the second's.
    max_rounds : int or None
        Rounds of moves (None: no count); with it the result depends only on the
        inputs.

    Returns
    -------
    ndarray of int64 (N_C,)
    """
    return GridMoves(inst).improve(selection, time_limit=time_limit, top=top,
                                   max_rounds=max_rounds)

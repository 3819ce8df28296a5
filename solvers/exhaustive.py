"""``exhaustive``: every one of the N_K ** N_C selections, the ground truth.

Meet in the middle: the cameras split into a head and a tail; the coverage sums of
all head assignments and all tail assignments are tabulated once, and each block of
head rows is combined with the whole tail table in one vectorised step. Before that,
points that no selection can cover are dropped, points every selection covers become
a constant, and points with identical coverage columns are merged (weights summed).
Ties go to the lower motion cost, then to the first selection in lexicographic
order, so the answer is deterministic.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import InvalidParameterError, ProblemTooLargeError
from coverage_opt.model import Instance, SolveStatus
from solvers.base import Deadline, Solver
from solvers.conflicts import ExhaustiveConflicts

__all__ = ["ExhaustiveSolver", "reduce_points", "constant_points"]

_BLOCK_ELEMS = 6_000_000


def constant_points(instance: Instance):
    """Masks of the points no selection can cover and of those every selection covers.

    Returns
    -------
    never, always : ndarray of bool (N_P,)
    """
    a = np.asarray(instance.coverage)
    hi = a.max(axis=1).sum(axis=0)
    lo = a.min(axis=1).sum(axis=0)
    if instance.semantics == "binary":
        return ~tolerance.covered(hi), tolerance.covered(lo)
    return hi <= 0.0, lo >= 2.0


def reduce_points(instance: Instance):
    """Point reduction that keeps every selection's objective unchanged.

    Returns
    -------
    a : ndarray (N_C, N_K, N_P')
        Coverage of the points that remain.
    w : ndarray (N_P',)
        Their (merged) weights.
    constant : float
        Objective contributed by points every selection covers fully.
    """
    a = np.asarray(instance.coverage)
    w = np.asarray(instance.weights)
    never, always = constant_points(instance)
    constant = float(w[always].sum())
    keep = ~(never | always)
    a, w = a[:, :, keep], w[keep]
    if a.shape[2] > 1:
        cols = a.reshape(-1, a.shape[2]).T
        uniq, inverse = np.unique(cols, axis=0, return_inverse=True)
        if uniq.shape[0] < cols.shape[0]:
            w = np.bincount(inverse.ravel(), weights=w, minlength=uniq.shape[0])
            a = uniq.T.reshape(a.shape[0], a.shape[1], -1)
    return np.ascontiguousarray(a), np.asarray(w, dtype=float), constant


def _table(a_part: np.ndarray, m_part: np.ndarray):
    """Coverage sums and costs of every assignment of a group of cameras."""
    n_c, n_k, n_p = a_part.shape
    sums = np.zeros((1, n_p))
    cost = np.zeros(1)
    for i in range(n_c):
        sums = (sums[:, None, :] + a_part[i][None, :, :]).reshape(-1, n_p)
        cost = (cost[:, None] + m_part[i][None, :]).reshape(-1)
    return sums, cost


class ExhaustiveSolver(Solver):
    """Enumerate all N_K ** N_C selections.

    Parameters
    ----------
    max_selections : int
        Refuse (``ProblemTooLargeError``) instances with more selections than this.
    threads : int
        Worker threads for the blocks (numpy releases the GIL in the kernels).

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> inst = random_instance(3, 4, 20, seed=1)
    >>> ExhaustiveSolver().solve(inst).status.value
    'optimal'
    """

    name = "exhaustive"
    exact = True
    provides_bound = True
    supports_conflicts = True

    def __init__(self, max_selections: int = 5_000_000, threads: int = 2):
        if int(max_selections) < 1:
            raise InvalidParameterError("max_selections must be >= 1")
        if int(threads) < 1:
            raise InvalidParameterError("threads must be >= 1")
        self.max_selections = int(max_selections)
        self.threads = int(threads)

    def _solve(self, instance: Instance, deadline: Deadline, seed):
        total = instance.n_selections
        if total > self.max_selections:
            raise ProblemTooLargeError(
                f"exhaustive search over {instance.n_candidates}^{instance.n_cameras} = "
                f"{total:,} selections exceeds max_selections={self.max_selections:,}; "
                "use an exact solver such as bnb or milp-highs"
            )
        a, w, constant = reduce_points(instance)
        if a.shape[2] == 0:  # every point is constant: a zero-weight dummy keeps shapes simple
            a, w = np.zeros(a.shape[:2] + (1,)), np.zeros(1)
        m = np.asarray(instance.motion_cost)
        n_c, n_k = instance.n_cameras, instance.n_candidates
        budget = instance.budget_limit
        tie = tolerance.tie_tol(instance)
        n_head = n_c // 2
        head_sums, head_cost = _table(a[:n_head], m[:n_head])
        tail_sums, tail_cost = _table(a[n_head:], m[n_head:])
        n_tail = tail_cost.shape[0]
        binary = instance.semantics == "binary"
        thr = tolerance.THRESHOLD
        # under a time limit smaller blocks, so that the deadline is checked often
        elems = _BLOCK_ELEMS if deadline.limit is None else _BLOCK_ELEMS // 6
        rows = max(1, elems // max(1, n_tail * max(1, a.shape[2])))
        conf = ExhaustiveConflicts(instance, n_head) if instance.has_conflicts else None

        def block(start: int):
            stop = min(start + rows, head_cost.shape[0])
            s = head_sums[start:stop, None, :] + tail_sums[None, :, :]
            if binary:
                vals = (s >= thr).astype(float)
            else:
                vals = np.minimum(1.0, 0.5 * s, out=s)
            obj = vals @ w if w.size else np.zeros(s.shape[:2])
            cost = head_cost[start:stop, None] + tail_cost[None, :]
            obj = np.where(cost <= budget, obj, -np.inf)
            if conf is not None:
                obj = np.where(conf.block_ok(start, stop), obj, -np.inf)
            # best objective, then lowest cost, then first index
            best_obj = obj.max()
            if not np.isfinite(best_obj):
                return None
            ties = obj >= best_obj - tie
            c = np.where(ties, cost, np.inf)
            flat = int(np.argmin(c.ravel()))
            h, t = divmod(flat, n_tail)
            return float(best_obj), float(c.ravel()[flat]), start + h, t

        best = None
        timed_out = False
        starts = list(range(0, head_cost.shape[0], rows))
        done = 0
        n_threads = min(self.threads, len(starts))
        # a pool only pays for several blocks; small instances (sweeps) skip its start-up
        pool = ThreadPoolExecutor(max_workers=n_threads) if n_threads > 1 else None
        try:
            for b0 in range(0, len(starts), max(1, n_threads)):
                batch = starts[b0:b0 + max(1, n_threads)]
                if deadline.expired():
                    timed_out = True
                    break
                for res in (pool.map(block, batch) if pool else map(block, batch)):
                    done += 1
                    if res is None:
                        continue
                    if (best is None or res[0] > best[0] + tie
                            or (abs(res[0] - best[0]) <= tie and res[1] < best[1])):
                        best = res
        finally:
            if pool is not None:
                pool.shutdown()
        stats = {"selections": total, "points_after_reduction": int(a.shape[2]),
                 "blocks_done": done, "blocks": len(starts)}
        if best is None:
            status = SolveStatus.TIME_LIMIT if timed_out else SolveStatus.INFEASIBLE
            return None, status, None, stats
        sel = np.concatenate([
            np.array(np.unravel_index(best[2], (n_k,) * n_head), dtype=np.int64).reshape(-1),
            np.array(np.unravel_index(best[3], (n_k,) * (n_c - n_head)),
                     dtype=np.int64).reshape(-1),
        ])
        if timed_out:
            return sel, SolveStatus.TIME_LIMIT, None, stats
        return sel, SolveStatus.OPTIMAL, best[0] + constant, stats

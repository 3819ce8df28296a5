"""``bnb``: an exact depth-first branch and bound written for this structure.

Cameras are fixed one at a time (one candidate each). A node keeps only its live
points (those whose value can still change: covered and hopeless points become a
constant), so deep nodes are cheap. At a node with coverage sums ``s`` of the fixed
cameras and remaining budget ``B``:

- binary semantics: each uncovered point that can still be covered is charged to one
  remaining camera, the one with the fewest candidates that keep the point coverable
  (with all other remaining cameras at their best for that point). Camera ``i``'s
  candidate ``k`` then earns ``G[i, k]``, the weight of its charged points that stay
  coverable; every point is charged once, so ``sum_i max_k G[i, k]`` plus the covered
  weight bounds every completion;
- soft semantics: the objective is concave in the sums, so the marginal gains at
  ``s`` add up to a bound (``G[i, k]`` the gain of candidate ``k`` alone);
- the budget enters through a Lagrangian: for any ``lam >= 0``,
  ``lam * B + sum_i max_k (G[i, k] - lam * c[i, k])`` is a bound (``c`` the cost
  above camera ``i``'s cheapest); a few values of ``lam`` are tried;
- a child's bound is the parent's with the branching camera's term replaced by the
  candidate's own (or, if lower, the point-wise bound with every other unfixed camera
  at its best), so children are pruned before they are visited and visited best
  first. The node branches on the camera with the fewest surviving children; the last
  two cameras are evaluated in one vectorised step.

A node of four or more cameras whose cameras split into two halves of few enough
candidate combinations (``mitm_combos``), at most ``mitm_depth`` cameras below the
root, is solved by meeting in the middle instead:
each half's combinations within the budget are tabulated (sums and costs, cheapest
first); a combination's bound is its value with the other half's cameras at the
point-wise best of the combinations the budget leaves to it (a prefix maximum, since
they are sorted by cost); the combinations of one half are then evaluated in blocks,
best bound first, against those of the other half whose own bound still beats the
incumbent, until no bound does. At paper scale (six cameras of about eight kept
candidates) this is one step at the root.

The incumbent starts from a greedy selection and swaps (:func:`solvers.core.presolve.
greedy_start`). The status is ``optimal`` only when the tree is exhausted; on a time
limit the best selection so far comes back with status ``time_limit``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from coverage_opt import tolerance
from coverage_opt.model import SolveStatus
from coverage_opt.validation import check_int
from solvers.base import Solver
from solvers.core.conflicts import BranchConflicts, conflict_free_start, find_feasible
from solvers.core.deadline import Deadline
from solvers.core.warmstart import greedy_start
from solvers.exact.mitm import MITM_ELEMS, MeetInTheMiddle

__all__ = ["BranchAndBoundSolver"]

# the largest table of sums of one half (combinations x points) met in the middle
_LAMBDA_STEPS = np.array([0.0, 0.01, 0.03, 0.06, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.0])


@lru_cache(maxsize=64)
def _rest_positions(n_c: int):
    """``rest[R][r]``: the positions ``0..R-1`` without ``r``, for ``R <= n_c``
    (read-only; built once per camera count)."""
    out = []
    for n in range(n_c + 1):
        row = []
        for r in range(n):
            x = np.delete(np.arange(n), r)
            x.setflags(write=False)
            row.append(x)
        out.append(tuple(row))
    return tuple(out)


class _Search(MeetInTheMiddle):
    """Depth-first search; every node works only on its live points.

    A node holds the unfixed cameras ``rem``, their coverage ``A (R, K, P)`` restricted
    to the points whose value can still change, the sums ``s (P,)`` of the fixed
    cameras there, the weights and the value ``const`` already earned elsewhere.
    """

    def __init__(self, pre, deadline: Deadline, tabulate_elems: int, mitm_combos: int = 0,
                 mitm_depth: int = 1):
        self.pre = pre
        self.deadline = deadline
        self.binary = pre.semantics == "binary"
        A, cost, mask = pre.padded()
        self.A0, self.cost, self.mask = A, cost, mask
        self.n_c = A.shape[0]
        self.budget = pre.budget_limit
        self.tie = pre.tie_tol
        self.cmin = np.array([c.min() for c in pre.cost])
        self.cheapest = np.array([int(np.argmin(c)) for c in pre.cost])
        self.thr = tolerance.THRESHOLD
        self.tabulate_elems = tabulate_elems
        self.mitm_combos = mitm_combos
        self.mitm_depth = mitm_depth
        self.mitm_rounds = 3
        self.chunk_elems = 12_000
        self.pair_elems = 160_000
        self.nodes = 0
        self.pruned = 0
        self.timed_out = False
        #: "work" or "time" once a limit has stopped the search
        self.stopped_by: str | None = None
        self.work_limit = deadline.work_limit
        self.best_obj = -np.inf
        self.best_sel: np.ndarray | None = None
        self.root_bound = None
        self.has_budget = bool(np.isfinite(self.budget))
        self.ones = np.ones(A.shape[1])
        # rest[R][r]: positions 0..R-1 without r
        self.rest = _rest_positions(self.n_c)
        # conflicts: fixing a camera bans what it conflicts with in self.cost / self.mask
        self.conf = BranchConflicts(pre, self.cost, self.mask) \
            if pre.instance.has_conflicts else None

    def out_of_work(self) -> bool:
        """Whether the node count has passed the work limit (then the search stops)."""
        if self.work_limit is not None and self.nodes > self.work_limit:
            self.timed_out, self.stopped_by = True, "work"
        return self.timed_out

    def clock_out(self) -> bool:
        """Whether the wall-clock guard has passed (then the search stops)."""
        if self.deadline.expired():
            self.timed_out, self.stopped_by = True, "time"
        return self.timed_out

    def value(self, sums, w) -> np.ndarray:
        if self.binary:
            return (sums >= self.thr) @ w
        return np.minimum(1.0, 0.5 * sums) @ w

    def offer(self, obj: float, local) -> None:
        if obj > self.best_obj + self.tie:
            self.best_obj = float(obj)
            self.best_sel = np.array(local, dtype=np.int64)

    def run(self, start_local):
        if start_local is not None:
            sums = sum(self.pre.a[i][start_local[i]] for i in range(self.n_c))
            self.offer(float(self.value(sums, self.pre.weights)), start_local)
        local = np.array(self.cheapest, dtype=np.int64)
        self._node(np.arange(self.n_c), self.A0, np.zeros(self.A0.shape[2]),
                   self.pre.weights, 0.0, self.budget, local)

    # -- leaves ----------------------------------------------------------------------
    def _finish(self, rem, A, s, w, const, b_rem, local):
        if len(rem) == 1:
            i = rem[0]
            feas = self.mask[i] & (self.cost[i] <= b_rem)
            vals = np.where(feas, self.value(s[None, :] + A[0], w), -np.inf)
            k = int(vals.argmax())
            if feas[k] and const + vals[k] > self.best_obj + self.tie:
                local[i] = k
                self.offer(const + float(vals[k]), local)
            return
        # every combination of the last two cameras in one step
        n_k = A.shape[1]
        c = np.zeros(())
        feas = np.ones((), dtype=bool)
        sums = s
        for r, i in enumerate(rem):
            shape = [1] * len(rem)
            shape[r] = n_k
            c = c + self.cost[i].reshape(shape)
            feas = feas & self.mask[i].reshape(shape)
            sums = sums + A[r].reshape(shape + [A.shape[2]])
        feas = feas & (c <= b_rem)
        if self.conf is not None:
            feas = feas & self.conf.pair_ok(rem)
        if not feas.any():
            return
        vals = np.where(feas, self.value(sums, w), -np.inf)
        ks = np.unravel_index(int(vals.argmax()), vals.shape)
        if const + vals[ks] > self.best_obj + self.tie:
            local[rem] = ks
            self.offer(const + float(vals[ks]), local)

    def _finish_batch(self, i, ks, A_i, rem, A, s, w, const, b_rem, local):
        """Candidates ``ks`` of camera ``i`` with every pair of the last two cameras."""
        i1, i2 = rem
        c = (self.cost[i, ks][:, None, None] + self.cost[i1][None, :, None]
             + self.cost[i2][None, None, :])
        feas = (self.mask[i1][None, :, None] & self.mask[i2][None, None, :]) & (c <= b_rem)
        if self.conf is not None:
            feas = feas & self.conf.batch_ok(i, ks, i1, i2)
        if not feas.any():
            return
        if self.binary:
            # compare the last camera against what the others leave to the threshold:
            # one pass over the (ks, K, K, P) block instead of a sum and a compare
            need = self.thr - (s + A_i[:, None, :] + A[0][None, :, :])
            vals = (A[1][None, None, :, :] >= need[:, :, None, :]) @ w
        else:
            sums = (s + A_i[:, None, None, :] + A[0][None, :, None, :]) + A[1][None, None, :, :]
            vals = self.value(sums, w)
        vals = np.where(feas, vals, -np.inf)
        t, k1, k2 = np.unravel_index(int(vals.argmax()), vals.shape)
        if const + vals[t, k1, k2] > self.best_obj + self.tie:
            local[i], local[i1], local[i2] = ks[t], k1, k2
            self.offer(const + float(vals[t, k1, k2]), local)

    # -- nodes -----------------------------------------------------------------------
    def _node(self, rem, A, s, w, const, b_rem, local):
        # nodes are small (a few thousand entries), so the number of numpy calls, not
        # the arithmetic, sets the cost: the steps below are arranged to keep it low
        self.nodes += 1
        # the work limit first, at every node (so the search stops at the same node on
        # any machine); big nodes (a dense goal grid) take long enough to look at the
        # clock every time
        if self.out_of_work() or ((self.nodes % 32 == 0 or A.size >= 1_000_000)
                                  and self.clock_out()):
            return
        R = len(rem)
        if R == 1 or (R == 2 and A.shape[1] ** 2 * A.shape[2] <= self.tabulate_elems):
            self._finish(rem, A, s, w, const, b_rem, local)
            return
        cost = self.cost[rem]
        if self.has_budget:
            cmin = self.cmin[rem]
            cmin_sum = float(cmin.sum())
            # every camera has a candidate within its slack iff the cheapest ones fit
            if cmin_sum > b_rem:
                return
            ok = cost <= (b_rem - cmin_sum + cmin)[:, None]    # padding costs inf
        else:
            ok = self.mask[rem]
        all_ok = bool(ok.all())
        Aok = A if all_ok else np.where(ok[:, :, None], A, 0.0)
        u = Aok.max(axis=1)                                  # (R, P)
        U = u.sum(axis=0)
        sU = s + U
        if self.binary:
            covered = s >= self.thr
            live = sU >= self.thr
            live &= ~covered
            const = const + float(np.dot(w, covered))
        else:
            sat = s >= 2.0
            live = ~sat & (U > 0)
            dead = ~live
            const = const + float(np.minimum(1.0, 0.5 * s[dead]) @ w[dead])
        n_live = int(np.count_nonzero(live))
        if n_live == 0:
            # nothing left to gain: complete with the cheapest candidates
            if self.conf is not None:
                if self.conf.complete(rem, b_rem, local) is not None:
                    self.offer(const, local)
                return
            local[rem] = self.cheapest[rem]
            self.offer(const, local)
            return
        # copies of A cost more than the dead points they drop until most are gone
        # (measured on the paper-scale and 20,000-point instances)
        if n_live < 0.3 * live.size:
            A, s, w, u, sU = A[:, :, live], s[live], w[live], u[:, live], sU[live]
            if not self.binary:
                Aok = A if all_ok else Aok[:, :, live]
                U = U[live]
        elif n_live < live.size:
            # zero weights keep the dead points out of this node's and the children's
            # sums without a copy
            w = w * live
        if self.conf is None and R >= 4 and self.mitm_combos \
                and self.n_c - R <= self.mitm_depth:
            n_ok = ok.sum(axis=1)
            halves, prods = self._split(n_ok)
            # (and the tables stay small: at most MITM_ELEMS sums a half)
            if max(prods) <= self.mitm_combos and max(prods) * A.shape[2] <= MITM_ELEMS:
                self._mitm(rem, A, s, w, const, b_rem, local, ok, cost, halves)
                return
        if self.binary:
            # candidate k keeps point j coverable (the other unfixed cameras at their
            # best) iff a_kj >= u_j - (s_j + U_j - 2)
            # (A, not Aok: the candidates outside ok are masked out next)
            psi = A >= (u - (sU - self.thr))[:, None, :]
            if not all_ok:
                psi &= ok[:, :, None]
            psi_f = psi.astype(float)
            cheap = psi_f @ w
            cheap += const
            # each point is charged to the camera with the fewest candidates keeping
            # it coverable (cameras that cannot change it are never charged)
            counts = np.where(u > 0, self.ones[:psi_f.shape[1]] @ psi_f, np.inf)
            charge = np.zeros_like(u)
            charge[counts.argmin(axis=0), np.arange(u.shape[1])] = w
            G = np.matmul(psi_f, charge[:, :, None])[:, :, 0]
        else:
            reach = s[None, None, :] + Aok + (U[None, :] - u)[:, None, :]
            cheap = const + np.minimum(1.0, 0.5 * reach) @ w
            base = np.minimum(1.0, 0.5 * s)
            G = (np.minimum(1.0, 0.5 * (s[None, None, :] + Aok)) - base) @ w
            const_soft = float(base @ w)
        Gm = G if all_ok else np.where(ok, G, -np.inf)
        if self.has_budget:
            crel = cost - cmin[:, None]
            if not all_ok:
                crel = np.where(ok, crel, 0.0)
            b_rel = b_rem - cmin_sum
            g_max = float(G.max())
            # any lam >= 0 gives a bound; the steps are relative to the instance's own
            # scale so that scaling the weights scales every bound alike
            lams = _LAMBDA_STEPS * (g_max / b_rel if g_max > 0.0 and b_rel > 0.0 else 0.0)
            red = Gm[None] - lams[:, None, None] * crel[None]
            best_red = red.max(axis=2)                        # (L, R)
            tot = best_red.sum(axis=1)
            tot += lams * b_rel
            t = int(tot.argmin())
            red, best_red, tot_t = red[t], best_red[t], float(tot[t])
        else:
            red = Gm
            best_red = red.max(axis=1)
            tot_t = float(best_red.sum())
        ub = const + (0.0 if self.binary else const_soft) + tot_t
        if self.root_bound is None:
            self.root_bound = ub
        if ub <= self.best_obj + self.tie:
            self.pruned += 1
            return
        strong = ub - best_red[:, None] + red
        child_ub = np.minimum(strong, cheap)
        if not all_ok:
            child_ub[~ok] = -np.inf
        alive = child_ub > self.best_obj + self.tie
        n_alive = alive.sum(axis=1)
        # branch where the fewest children survive (then the most decisive camera)
        spread = child_ub.max(axis=1) - (child_ub if all_ok else
                                         np.where(ok, child_ub, np.inf)).min(axis=1)
        r = int(np.lexsort((-spread, n_alive))[0])
        i = rem[r]
        rest = self.rest[R][r]
        rem_child, A_child = rem[rest], A[rest]
        ks = alive[r].nonzero()[0]
        if R == 3 and ks.size * A.shape[1] ** 2 * A.shape[2] <= self.tabulate_elems:
            # the surviving children are all leaves: one vectorised step for them all
            self._finish_batch(i, ks, A[r, ks], rem_child, A_child, s, w, const, b_rem,
                               local)
            local[i] = self.cheapest[i]
            return
        cub = child_ub[r]
        for k in (-cub).argsort(kind="stable"):
            if cub[k] <= self.best_obj + self.tie:
                break
            local[i] = k
            saved = None if self.conf is None else self.conf.ban(i, int(k))
            self._node(rem_child, A_child, s + A[r, k], w, const, b_rem - self.cost[i, k],
                       local)
            if saved is not None:
                self.conf.unban(saved)
            if self.timed_out:
                return
        local[i] = self.cheapest[i]


class BranchAndBoundSolver(Solver):
    """Exact depth-first branch and bound over one-hot camera choices.

    Parameters
    ----------
    tabulate_elems : int
        The last two cameras are enumerated together when ``K**2 * P`` is at most
        this, ``P`` the node's live points (also the size of a block of pairs in the
        meet-in-the-middle step).
    mitm_combos : int
        A node with four or more unfixed cameras is solved by meeting in the middle
        when its cameras split into two halves of at most this many candidate
        combinations each, and a half's table of sums (combinations x live points)
        has at most 4,000,000 entries (0: never).
    mitm_depth : int
        Nodes are met in the middle only where at most this many cameras are fixed
        above them (deeper nodes have tight bounds that the depth-first search uses
        better: on 12 cameras x 9 x 20,000 points, meeting in the middle at six fixed
        cameras took over twice as long).

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> sol = BranchAndBoundSolver().solve(random_instance(4, 5, 40, seed=3))
    >>> sol.status.value
    'optimal'
    """

    name = "bnb"
    exact = True
    provides_bound = True
    supports_conflicts = True
    reductions = frozenset({"budget", "points", "merge", "dominance"})
    work_unit = "nodes"

    def __init__(self, tabulate_elems: int = 400_000, mitm_combos: int = 4096,
                 mitm_depth: int = 1):
        for name, v in (("tabulate_elems", tabulate_elems), ("mitm_combos", mitm_combos),
                        ("mitm_depth", mitm_depth)):
            check_int(v, name, min=0)
        self.tabulate_elems = int(tabulate_elems)
        self.mitm_combos = int(mitm_combos)
        self.mitm_depth = int(mitm_depth)

    def solve_presolved(self, pre, deadline: Deadline, seed):
        """Branch and bound from the greedy (or conflict-free) start.

        Parameters
        ----------
        pre : Presolved
            The instance after the full presolve (dominance off with conflicts).
        deadline : Deadline
            Stops the search; the best selection so far is returned.
        seed : int or numpy.random.Generator or None
            Unused: the search is deterministic.

        Returns
        -------
        tuple
            ``(selection, status, bound, stats)`` as
            :meth:`~solvers.base.Solver.solve_presolved`: ``optimal`` when the tree
            is exhausted, ``time_limit`` with the root bound otherwise, and
            ``infeasible`` when every selection breaks a conflict.
        """
        instance = pre.instance
        t_pre = deadline.elapsed()      # the chain's checks and presolve
        start = (greedy_start(pre, deadline=deadline) if not instance.has_conflicts
                 else conflict_free_start(pre, deadline))
        stats = dict(pre.stats, presolve_s=t_pre, start_s=deadline.elapsed() - t_pre)
        if instance.has_conflicts and start is None:
            start = find_feasible(pre)
            if start is None:
                return None, SolveStatus.INFEASIBLE, None, stats
        if pre.n_points == 0:
            return start, SolveStatus.OPTIMAL, pre.constant, stats
        t_search = deadline.elapsed()
        search = _Search(pre, deadline, self.tabulate_elems, self.mitm_combos,
                         self.mitm_depth)
        search.run(start)
        root = search.root_bound
        stats.update(nodes=search.nodes, pruned=search.pruned,
                     search_s=deadline.elapsed() - t_search,
                     root_bound=None if root is None else root + pre.constant)
        sel = search.best_sel
        obj = search.best_obj + pre.constant
        if search.timed_out:
            stats["stopped_by"] = search.stopped_by
            bound = None if root is None else root + pre.constant
            return sel, SolveStatus.TIME_LIMIT, bound, stats
        return sel, SolveStatus.OPTIMAL, obj, stats

"""``bnb``: an exact depth-first branch and bound written for this structure.

Cameras are fixed one at a time (one candidate each), in an order fixed at the root
(the camera whose choice moves the bound most first). At a node with coverage sums
``s`` of the fixed cameras and remaining budget ``B``:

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
  candidate's own, so children are pruned before they are visited and visited best
  first; the last two cameras are evaluated in one vectorised step.

The incumbent starts from a greedy selection and swaps (:func:`solvers.presolve.
greedy_start`). The status is ``optimal`` only when the tree is exhausted; on a time
limit the best selection so far comes back with status ``time_limit``.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.model import BINARY_TOL, SolveStatus
from solvers.base import Deadline, Solver
from solvers.presolve import greedy_start, presolve

__all__ = ["BranchAndBoundSolver"]

_LAMBDA_STEPS = np.array([0.0, 0.03, 0.1, 0.3, 1.0, 3.0])


class _Search:
    def __init__(self, pre, deadline: Deadline, tabulate_elems: int, strong_from: int = 4):
        self.pre = pre
        self.deadline = deadline
        self.binary = pre.semantics == "binary"
        A, cost, mask = pre.padded()
        self.A, self.cost, self.mask = A, cost, mask
        self.w = pre.weights
        self.n_c = A.shape[0]
        self.budget = np.inf if pre.budget is None else pre.budget + 1e-9
        self.cmin = np.array([c.min() for c in pre.cost])
        self.thr = 2.0 - BINARY_TOL
        self.tabulate_elems = tabulate_elems
        self.strong_from = strong_from
        self.nodes = 0
        self.pruned = 0
        self.timed_out = False
        self.best_obj = -np.inf
        self.best_sel = None

    # -- values ----------------------------------------------------------------------
    def value(self, sums) -> np.ndarray:
        if self.binary:
            return (sums >= self.thr) @ self.w
        return np.minimum(1.0, 0.5 * sums) @ self.w

    def offer(self, obj: float, local) -> None:
        if obj > self.best_obj + 1e-12:
            self.best_obj = float(obj)
            self.best_sel = np.array(local, dtype=np.int64)

    # -- bound -----------------------------------------------------------------------
    def terms(self, s, rem, b_rem):
        """Constant part, G (R, K) and the relative costs (R, K) (inf: unaffordable)."""
        A = self.A[rem]
        cmin = self.cmin[rem]
        slack = b_rem - (cmin.sum() - cmin)
        ok = self.mask[rem] & (self.cost[rem] <= slack[:, None])
        crel = np.where(ok, self.cost[rem] - cmin[:, None], np.inf)
        Aok = np.where(ok[:, :, None], A, 0.0)
        w = self.w
        if self.binary:
            covered = s >= self.thr
            const = float(w[covered].sum())
            u = Aok.max(axis=1)                          # (R, P)
            U = u.sum(axis=0)
            live = ~covered & (s + U >= self.thr)
            if not live.any():
                return const, np.zeros(ok.shape), crel, ok
            sl = s[live]
            rest = (U[live] - u[:, live])                # (R, P')
            psi = (sl[None, None, :] + Aok[:, :, live] + rest[:, None, :] >= self.thr)
            psi &= ok[:, :, None]
            counts = psi.sum(axis=1)                     # (R, P')
            # cameras that cannot change the point (all candidates keep it) get no charge
            counts = np.where(u[:, live] > 0, counts, np.iinfo(np.int64).max)
            owner = np.argmin(counts, axis=0)
            charge = np.zeros((len(rem), sl.shape[0]))
            charge[owner, np.arange(sl.shape[0])] = w[live]
            G = np.einsum("rkp,rp->rk", psi, charge)
            return const, G, crel, ok
        base = np.minimum(1.0, 0.5 * s)
        const = float(base @ w)
        gain = np.minimum(1.0, 0.5 * (s[None, None, :] + Aok)) - base
        G = gain @ w
        return const, np.where(ok, G, 0.0), crel, ok

    def bound(self, const, G, crel, b_rel):
        """Best Lagrangian bound and its per-camera terms (for the children)."""
        if not np.isfinite(b_rel):
            terms = np.where(np.isfinite(crel), G, -np.inf)
            return const + float(terms.max(axis=1).sum()), 0.0
        scale = max(float(G.max()), 1e-12) / max(b_rel, 1e-9)
        lams = _LAMBDA_STEPS * scale
        vals = np.where(np.isfinite(crel)[None], G[None] - lams[:, None, None] *
                        np.where(np.isfinite(crel), crel, 0.0)[None], -np.inf)
        tot = lams * b_rel + vals.max(axis=2).sum(axis=1)
        t = int(np.argmin(tot))
        return const + float(tot[t]), float(lams[t])

    # -- search ----------------------------------------------------------------------
    def run(self, order, start_local):
        self.order = list(order)
        n_p = self.w.shape[0]
        best_a = np.where(self.mask[:, :, None], self.A, 0.0).max(axis=1)[self.order]
        # u_suffix[d]: sum over cameras order[d:] of their best value per point
        self.u_suffix = np.vstack([np.cumsum(best_a[::-1], axis=0)[::-1], np.zeros((1, n_p))])
        cm = self.cmin[self.order]
        self.cmin_suffix = np.append(np.cumsum(cm[::-1])[::-1], 0.0)
        s0 = np.zeros(self.w.shape[0])
        if start_local is not None:
            sums = sum(self.pre.a[i][start_local[i]] for i in range(self.n_c))
            self.offer(float(self.value(sums)), start_local)
        local = np.zeros(self.n_c, dtype=np.int64)
        self._node(0, s0, self.budget, local)

    def _finish_two(self, s, b_rem, local):
        i1, i2 = self.order[-2], self.order[-1]
        A1, A2 = self.A[i1], self.A[i2]
        c = self.cost[i1][:, None] + self.cost[i2][None, :]
        feas = self.mask[i1][:, None] & self.mask[i2][None, :] & (c <= b_rem)
        if not feas.any():
            return
        sums = s[None, None, :] + A1[:, None, :] + A2[None, :, :]
        vals = self.value(sums)
        vals = np.where(feas, vals, -np.inf)
        flat = int(np.argmax(vals))
        k1, k2 = divmod(flat, vals.shape[1])
        if vals[k1, k2] > self.best_obj + 1e-12:
            local[i1], local[i2] = k1, k2
            self.offer(float(vals[k1, k2]), local)

    def _finish_one(self, s, b_rem, local):
        i = self.order[-1]
        feas = self.mask[i] & (self.cost[i] <= b_rem)
        if not feas.any():
            return
        vals = np.where(feas, self.value(s[None, :] + self.A[i]), -np.inf)
        k = int(np.argmax(vals))
        if vals[k] > self.best_obj + 1e-12:
            local[i] = k
            self.offer(float(vals[k]), local)

    def _node(self, depth, s, b_rem, local):
        self.nodes += 1
        if self.nodes % 64 == 0 and self.deadline.expired():
            self.timed_out = True
            return
        left = self.n_c - depth
        if left == 1:
            self._finish_one(s, b_rem, local)
            return
        if left == 2 and self.A.shape[1] ** 2 * self.A.shape[2] <= self.tabulate_elems:
            self._finish_two(s, b_rem, local)
            return
        rem = self.order[depth:]
        i = rem[0]
        # cheap child bounds: every later camera at its best for every point at once
        child_ub = self.value(s[None, :] + self.A[i] + self.u_suffix[depth + 1][None, :])
        ok_i = self.mask[i] & (self.cost[i] <= b_rem - self.cmin_suffix[depth + 1])
        if left >= self.strong_from:
            const, G, crel, ok = self.terms(s, rem, b_rem)
            b_rel = b_rem - self.cmin[rem].sum()
            ub, lam = self.bound(const, G, crel, b_rel)
            if ub <= self.best_obj + 1e-12:
                self.pruned += 1
                return
            # children of camera i, each with the parent's bound at lam
            fin = np.isfinite(crel)
            red = np.where(fin, G - lam * np.where(fin, crel, 0.0), -np.inf)
            others = red[1:].max(axis=1).sum() if len(rem) > 1 else 0.0
            strong = const + (lam * b_rel if lam else 0.0) + others + red[0]
            child_ub = np.minimum(child_ub, strong)
            ok_i &= ok[0]
        for k in np.argsort(-child_ub, kind="stable"):
            if child_ub[k] <= self.best_obj + 1e-12:
                break
            if not ok_i[k]:
                continue
            local[i] = k
            self._node(depth + 1, s + self.A[i, k], b_rem - self.cost[i, k], local)
            if self.timed_out:
                return


class BranchAndBoundSolver(Solver):
    """Exact depth-first branch and bound over one-hot camera choices.

    Parameters
    ----------
    tabulate_elems : int
        The last two cameras are enumerated together when ``K**2 * P`` is at most this.
    strong_from : int
        Nodes with at least this many unfixed cameras compute the charged bound;
        deeper nodes use only the cheap one (every camera at its best per point).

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

    def __init__(self, tabulate_elems: int = 400_000, strong_from: int = 3):
        if isinstance(tabulate_elems, bool) or not isinstance(tabulate_elems, int) \
                or tabulate_elems < 0:
            raise InvalidParameterError(
                f"tabulate_elems must be an integer >= 0, got {tabulate_elems!r}")
        if isinstance(strong_from, bool) or not isinstance(strong_from, int) or strong_from < 1:
            raise InvalidParameterError(f"strong_from must be an integer >= 1, got {strong_from!r}")
        self.tabulate_elems = tabulate_elems
        self.strong_from = strong_from

    def _solve(self, instance, deadline: Deadline, seed):
        pre = presolve(instance)
        n_c = pre.n_cameras
        start = greedy_start(pre)
        stats = dict(pre.stats)
        if pre.n_points == 0:
            return pre.to_original(start), SolveStatus.OPTIMAL, pre.constant, stats
        search = _Search(pre, deadline, self.tabulate_elems, self.strong_from)
        # the camera whose choice moves the root bound most is branched on first
        const, G, crel, _ = search.terms(np.zeros(pre.n_points), list(range(n_c)), search.budget)
        fin = np.isfinite(crel)
        spread = np.where(fin, G, -np.inf).max(axis=1) - np.where(fin, G, np.inf).min(axis=1)
        order = [int(i) for i in np.argsort(-spread, kind="stable")]
        b_rel = search.budget - search.cmin.sum()
        root_ub, _ = search.bound(const, G, crel, b_rel)
        search.run(order, start)
        stats.update(nodes=search.nodes, pruned=search.pruned, root_bound=root_ub + pre.constant)
        sel = pre.to_original(search.best_sel)
        obj = search.best_obj + pre.constant
        if search.timed_out:
            return sel, SolveStatus.TIME_LIMIT, max(root_ub + pre.constant, obj), stats
        return sel, SolveStatus.OPTIMAL, obj, stats

"""``lp-relax``: the LP relaxation of the strengthened MILP, a bound and a rounding.

The relaxation (through cvxpy, Clarabel by default, HiGHS as an option) gives an
upper bound on the optimum. Its candidate values are rounded to a selection (the
largest value of each camera, and a few seeded draws with the values as
probabilities), each repaired to keep the budget and improved by single-camera
swaps; the best is reported. Status ``optimal`` when the selection reaches the
bound, ``feasible`` otherwise.
"""

from __future__ import annotations

import warnings

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.model import SolveStatus
from solvers.base import Deadline, Solver, module_available
from solvers.milp_highs import build_milp
from solvers.presolve import Presolved, greedy_start, improve

__all__ = ["LpRelaxSolver", "repair"]

_BACKENDS = ("clarabel", "highs")


def repair(pre: Presolved, local) -> np.ndarray:
    """Make a selection (positions in ``pre.candidates``) keep the budget.

    While over budget, one camera moves to a cheaper candidate: the move that loses
    the least objective per unit of cost saved.
    """
    sel = np.array(local, dtype=np.int64)
    if pre.budget is None:
        return sel
    n_c = pre.n_cameras

    def total(s):
        return float(sum(pre.cost[i][s[i]] for i in range(n_c)))

    def obj(s):
        if pre.n_points == 0:
            return 0.0
        return float(pre.values(sum(pre.a[i][s[i]] for i in range(n_c))) @ pre.weights)

    while total(sel) > pre.budget + 1e-9:
        base_obj = obj(sel)
        best = None
        for i in range(n_c):
            for k in range(len(pre.cost[i])):
                save = pre.cost[i][sel[i]] - pre.cost[i][k]
                if save <= 1e-12:
                    continue
                trial = sel.copy()
                trial[i] = k
                loss = base_obj - obj(trial)
                key = loss / save
                if best is None or key < best[0]:
                    best = (key, i, k)
        if best is None:  # cannot happen on a feasible instance; fall back to cheapest
            return np.array([int(np.argmin(c)) for c in pre.cost], dtype=np.int64)
        sel[best[1]] = best[2]
    return sel


class LpRelaxSolver(Solver):
    """LP relaxation bound with rounding and repair.

    Parameters
    ----------
    backend : {"clarabel", "highs"}
        LP solver used through cvxpy.
    samples : int
        Seeded randomized roundings tried besides the deterministic one.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> inst = random_instance(3, 4, 30, seed=2)
    >>> sol = LpRelaxSolver().solve(inst, seed=0)
    >>> sol.bound >= sol.objective
    True
    """

    name = "lp-relax"
    exact = False
    provides_bound = True

    def __init__(self, backend: str = "clarabel", samples: int = 8):
        if backend not in _BACKENDS:
            raise InvalidParameterError(
                f"backend must be one of {', '.join(_BACKENDS)}, got {backend!r}")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
            raise InvalidParameterError(f"samples must be an integer >= 0, got {samples!r}")
        self.backend = backend
        self.samples = samples

    @classmethod
    def available(cls):
        return module_available("cvxpy", "clarabel")

    def _solve(self, instance, deadline: Deadline, seed):
        import cvxpy as cp

        from solvers.milp_cvxpy import cvxpy_problem

        model = build_milp(instance)
        pre = model.pre
        stats = dict(pre.stats)
        prob, x, inv = cvxpy_problem(model, relax=True)
        remaining = deadline.remaining()
        opts = {}
        if self.backend == "clarabel":
            solver = cp.CLARABEL
            if remaining is not None:
                opts["time_limit"] = max(1e-3, remaining)
        else:
            from solvers.milp_highs import new_highs

            new_highs()  # HiGHS's start-up banner goes nowhere
            solver = cp.HIGHS
            if remaining is not None:
                opts["time_limit"] = max(1e-3, remaining)
        bound, xval, lp_val = None, None, None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=solver, **opts)
            stats["lp_status"] = prob.status
            if prob.status == "optimal" and x.value is not None:
                # interior-point round-off: widen the bound a little so that it stays valid
                lp_val = float(prob.value) + model.offset
                bound = lp_val + 1e-6 * max(1.0, abs(lp_val))
                xval = np.asarray(x.value)[inv]
        except cp.error.SolverError as exc:
            stats["lp_status"] = f"solver error: {exc}"
        rng = np.random.default_rng(seed if seed is not None else 0)
        candidates = [greedy_start(pre)]
        if xval is not None:
            cx = np.clip(xval[:model.n_choice], 0.0, None)
            probs = []
            for i in range(pre.n_cameras):
                p = cx[model.col_cam == i]
                p = p / p.sum() if p.sum() > 0 else np.full(p.size, 1.0 / p.size)
                probs.append(p)
            candidates.append(np.array([int(np.argmax(p)) for p in probs]))
            for _ in range(self.samples):
                candidates.append(np.array([int(rng.choice(p.size, p=p)) for p in probs]))
        best_obj, best = -np.inf, None
        for cand in candidates:
            if deadline.expired() and best is not None:
                break
            sel = improve(pre, repair(pre, cand))
            val = float(pre.values(sum(pre.a[i][sel[i]] for i in range(pre.n_cameras)))
                        @ pre.weights) if pre.n_points else 0.0
            if val > best_obj + 1e-12:
                best_obj, best = val, sel
        status = SolveStatus.FEASIBLE
        if bound is None:
            status = SolveStatus.TIME_LIMIT if deadline.expired() else SolveStatus.FEASIBLE
        elif best_obj + pre.constant >= lp_val - 1e-9 * max(1.0, abs(lp_val)):
            status = SolveStatus.OPTIMAL
        return pre.to_original(best), status, bound, stats

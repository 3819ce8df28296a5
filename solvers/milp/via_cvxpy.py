"""``milp-cvxpy``: the model of ``milp-highs`` handed to HiGHS through cvxpy.

What it shares with ``milp-highs``, and so does not check: the presolve, the greedy
warm start, the canonical coverage levels, the model itself
(:func:`solvers.milp.highs.build_milp`, single-camera hull rows), its scaling
(:func:`solvers.milp.highs.scaled_model`), the HiGHS options
(:data:`solvers.milp.highs.TUNED_OPTIONS`) and the MILP solver (HiGHS). What it does
check: the way from that matrix model to HiGHS and back, by a second route (cvxpy's
problem, its HiGHS interface and status map, against ``milp-highs``'s direct
highspy calls). An independent cross-check of the model is ``exhaustive`` (and
``bnb``, which shares only the presolve), as the contract tests do. cvxpy can
report a user-limit status with variables filled by zeros when HiGHS stops on its
time limit before finding a feasible point; a selection is accepted only when HiGHS
says it has a primal feasible solution *and* the values are one-hot and keep the
budget.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt import tolerance
from coverage_opt.model import SolveStatus, evaluate
from solvers.base import Solver, module_available
from solvers.core.deadline import Deadline
from solvers.core.presolve import FULL, Presolved, canonical_levels
from solvers.core.warmstart import greedy_start
from solvers.milp.highs import BuildExpired, MilpModel, build_milp

__all__ = ["CvxpyMilpSolver", "cvxpy_problem", "one_hot_selection"]


def cvxpy_problem(model: MilpModel, *, relax: bool = False) -> tuple[Any, Any, np.ndarray]:
    """The cvxpy problem of a :class:`~solvers.milp.highs.MilpModel` and its variable.

    Parameters
    ----------
    model : MilpModel
        The model.
    relax : bool
        State every column as continuous (the LP relaxation).

    Returns
    -------
    problem : cvxpy.Problem
        The maximisation of ``c x`` (the offset left out) under the model's rows and
        bounds.
    x : cvxpy.Expression
        The columns, integer ones first.
    inv : ndarray of int64
        ``x.value[inv]`` are the column values in the model's order.
    """
    import cvxpy as cp

    n = model.c.shape[0]
    integer = model.integer & (not relax)
    n_int = int(integer.sum())
    # one Variable per kind; the model's column order is restored with a permutation
    parts, order = [], []
    if n_int:
        xb = cp.Variable(n_int, boolean=True, name="binary")
        parts.append(xb)
        order.append(np.flatnonzero(integer))
    if n - n_int:
        xc = cp.Variable(n - n_int, name="continuous")
        parts.append(xc)
        order.append(np.flatnonzero(~integer))
    perm = np.concatenate(order)
    x = cp.hstack(parts) if len(parts) > 1 else parts[0]
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    A = model.A.tocsc()[:, perm]
    lo, hi = model.col_lo[perm], model.col_hi[perm]
    cons = [x >= lo, x <= hi]
    eq = np.isfinite(model.row_lo) & np.isfinite(model.row_hi) & (model.row_lo == model.row_hi)
    up = np.isfinite(model.row_hi) & ~eq
    low = np.isfinite(model.row_lo) & ~eq
    if eq.any():
        cons.append(A[eq] @ x == model.row_hi[eq])
    if up.any():
        cons.append(A[up] @ x <= model.row_hi[up])
    if low.any():
        cons.append(A[low] @ x >= model.row_lo[low])
    prob = cp.Problem(cp.Maximize(model.c[perm] @ x), cons)
    return prob, x, inv


def one_hot_selection(model: MilpModel, xval: ArrayLike | None,
                      tol: float = tolerance.ONE_HOT_TOL) -> np.ndarray | None:
    """The selection encoded by candidate columns, or None when they are not one-hot.

    Parameters
    ----------
    model : MilpModel
        The model the values belong to.
    xval : array_like or None
        Column values in the model's order (None: no solution).
    tol : float
        How far each camera's candidate values may sum from 1.

    Returns
    -------
    ndarray of int64 or None
        Original candidate indices, or None when the values are missing, not finite,
        not one-hot or break the budget.
    """
    if xval is None:
        return None
    xval = np.asarray(xval, dtype=float)
    if xval.shape != model.c.shape or not np.all(np.isfinite(xval)):
        return None
    cx = xval[:model.n_choice]
    for i in range(model.pre.n_cameras):
        v = cx[model.col_cam == i]
        if abs(v.sum() - 1.0) > tol or np.sum(v > 0.5) != 1:
            return None
    sel = model.selection(xval)
    # back-end tolerances may stretch the budget row; the budget here is exact
    if not evaluate(model.pre.instance, sel).feasible:
        return None
    return sel


_CVXPY_STATUS = {
    "optimal": SolveStatus.OPTIMAL,
    "optimal_inaccurate": SolveStatus.FEASIBLE,
    "user_limit": SolveStatus.TIME_LIMIT,
    "infeasible": SolveStatus.INFEASIBLE,
    "infeasible_inaccurate": SolveStatus.ERROR,
    "unbounded": SolveStatus.ERROR,
    "unbounded_inaccurate": SolveStatus.ERROR,
    "infeasible_or_unbounded": SolveStatus.ERROR,
    "solver_error": SolveStatus.ERROR,
}


class CvxpyMilpSolver(Solver):
    """The model of ``milp-highs`` stated in cvxpy and solved by HiGHS (see the module
    docstring for what the two share).

    Parameters
    ----------
    mip_gap : float
        Relative MIP gap handed to HiGHS (``optimal`` only when it is 0).
    threads : int
        HiGHS threads.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> CvxpyMilpSolver().solve(random_instance(3, 3, 15, seed=4)).status.value
    'optimal'
    """

    name = "milp-cvxpy"
    exact = True
    provides_bound = True
    settles = True
    reductions = FULL

    def __init__(self, mip_gap: float = 0.0, threads: int = 1):
        from solvers.milp.highs import check_mip_params

        self.mip_gap, self.threads = check_mip_params(mip_gap, threads)

    @classmethod
    def available(cls):
        """Whether cvxpy and highspy can be imported (neither is imported here).

        Returns
        -------
        tuple of (bool, str)
        """
        return module_available("cvxpy", "highspy")

    def solve_presolved(self, pre: Presolved, deadline: Deadline, seed):
        """Build the model as ``milp-highs`` does and solve it through cvxpy.

        Parameters
        ----------
        pre : Presolved
            The instance after the full presolve.
        deadline : Deadline
            HiGHS's time limit is what is left of it.
        seed : int or numpy.random.Generator or None
            Unused: HiGHS runs with ``random_seed`` 0.

        Returns
        -------
        tuple
            ``(selection, status, bound, stats)`` as
            :meth:`~solvers.base.Solver.solve_presolved`.
        """
        import cvxpy as cp

        from solvers.milp.highs import (
            TUNED_OPTIONS,
            _ensure_threads,
            _share,
            mip_abs_gap,
            new_highs,
            scaled_model,
        )

        new_highs()  # HiGHS's start-up banner goes nowhere

        # the model and options of milp-highs (see HighsMilpSolver), on the objective
        # and budget row scaled as there (solvers.milp.highs.scaled_model)
        instance = pre.instance
        start = greedy_start(pre, deadline=deadline)
        stats = {}
        try:
            model = build_milp(canonical_levels(pre, deadline=_share(deadline, 0.25)),
                               max_subset=1, names=False, deadline=deadline)
        except BuildExpired:
            model = None
        if model is None or deadline.expired():
            stats["cvxpy_status"] = "deadline before the back-end"
            return start, SolveStatus.TIME_LIMIT, None, stats
        obj_scale = tolerance.objective_scale(instance)
        scaled = scaled_model(model, obj_scale, tolerance.cost_scale(instance))
        prob, x, inv = cvxpy_problem(scaled)
        opts = {"mip_rel_gap": self.mip_gap, "mip_abs_gap": mip_abs_gap(self.mip_gap),
                "threads": self.threads, "random_seed": 0, **TUNED_OPTIONS}
        limit = deadline.backend_limit()
        if limit is not None:
            opts["time_limit"] = limit
        _ensure_threads(self.threads)
        try:
            with warnings.catch_warnings():
                # cvxpy warns on every user-limit status; the status is mapped below
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=cp.HIGHS, **opts)
        except cp.error.SolverError as exc:
            stats["error"] = str(exc)
            return None, SolveStatus.ERROR, None, stats
        status = _CVXPY_STATUS.get(prob.status, SolveStatus.ERROR)
        stats["cvxpy_status"] = prob.status
        if status == SolveStatus.INFEASIBLE:
            # the instance is feasible (Solver.solve checked): a back-end defect
            stats["reason"] = "HiGHS (through cvxpy) reported a feasible instance infeasible"
            status = SolveStatus.ERROR
        info = prob.solver_stats.extra_stats if prob.solver_stats else None
        has_sol = info is not None and int(info.primal_solution_status) == 2
        sel = None
        if has_sol and x.value is not None:
            sel = one_hot_selection(model, np.asarray(x.value)[inv])
        bound = None
        if info is not None and status != SolveStatus.ERROR:
            dual = float(info.mip_dual_bound)
            if np.isfinite(dual) and abs(dual) < 1e300:
                bound = (-dual + scaled.offset) * (obj_scale if obj_scale > 0.0 else 1.0) \
                    + tolerance.backend_slack(instance)
        greedy = pre.to_original(start)
        if sel is None or evaluate(instance, greedy).objective > \
                evaluate(instance, sel).objective + tolerance.tie_tol(instance):
            sel = greedy
        # whether the verified objective meets the bound: solvers.base.finish
        return pre.to_local(sel), status, bound, stats

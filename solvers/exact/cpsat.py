"""``cpsat``: the coverage model on OR-tools CP-SAT (optional, for comparison).

CP-SAT works on integers, so the data are scaled and rounded, always so that the
integer model is a *relaxation* of the real one: every selection that keeps the
real budget keeps the integer budget (costs rounded down, the budget and its
tolerance up), every point that a selection really covers is covered in the
integer model too (coverage values rounded up, the threshold ``2 - COVERAGE_TOL``
down; soft values may round up by half a unit), and the integer objective is never
below the real one (weights rounded up). The integer optimum is therefore a valid
upper bound. Its selection (and the greedy start) is then verified with
:func:`~coverage_opt.model.evaluate` on the real data; when the best verified
objective falls short of the bound by more than the optimality tolerance (rounding
let a point count, or the budget, that the real data do not, or made near-ties look
apart), CP-SAT enumerates every selection whose integer objective is at least the
best verified one's (a superset of those that really beat it) and each is verified:
when the enumeration completes, the best verified selection is optimal. The status
is ``optimal`` only when the best verified objective meets a proven bound within the
tolerance of :mod:`coverage_opt.tolerance`; past ``max_solutions`` or on the
deadline the best verified selection comes back as ``feasible`` or ``time_limit``
with the valid bound. CP-SAT never sees an infeasible model on a feasible instance (the cheapest
selection keeps the integer budget), so ``infeasible`` is never reported for one.

OR-tools is imported only inside :meth:`CpSatSolver.solve`; without it the solver
reports itself unavailable.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import SolverUnavailableError
from coverage_opt.interrupts import call_interruptibly
from coverage_opt.model import SolveStatus, evaluate
from coverage_opt.validation import check_int
from solvers.base import Solver, module_available
from solvers.core.conflicts import conflict_free_start, local_conflicts
from solvers.core.deadline import Deadline
from solvers.core.presolve import FULL, Presolved
from solvers.core.warmstart import greedy_start

__all__ = ["CpSatSolver"]

#: Coverage values are multiplied by this (a power of two, so exactly) and rounded
#: up (larger scales made CP-SAT 9.15 return wrong optima on enforced rows).
_COV_SCALE = {"binary": 2**20, "soft": 2**20}
#: Costs: the dearest selection becomes about this many units.
_COST_UNITS = 2**30
#: The weights (normalised to sum 1) become about this many units (soft: times the
#: values v_j <= the coverage scale, so the objective stays within int64).
_W_UNITS = {"binary": 2**44, "soft": 2**28}


def _int_weights(w: np.ndarray, units: float) -> list[int]:
    """Weights as integers, rounded up (``floor + 1`` is never below the real value
    whatever the round-off of the division)."""
    total = float(w.sum())
    if total <= 0.0:
        return [0] * w.shape[0]
    return [int(math.floor(x / total * units)) + 1 for x in w]


def _limits(solver: Any, deadline: Deadline) -> None:
    """The wall-clock guard and the work limit (CP-SAT's deterministic time, in its
    deterministic seconds) on a ``CpSolver``; with a work limit, several workers
    interleave their search, which CP-SAT runs deterministically."""
    limit = deadline.backend_limit()
    if limit is not None:
        solver.parameters.max_time_in_seconds = limit
    if deadline.work_limit is not None:
        solver.parameters.max_deterministic_time = float(deadline.work_limit)
        if solver.parameters.num_search_workers > 1:
            solver.parameters.interleave_search = True


def _stopped_by(deadline: Deadline) -> str:
    """Which limit ended a search that did not finish: the clock once it has passed,
    otherwise the work limit."""
    return "time" if deadline.work_limit is None or deadline.expired() else "work"


class CpSatSolver(Solver):
    """The coverage model solved by CP-SAT (``pip install coverage-opt[cpsat]``).

    Parameters
    ----------
    workers : int
        CP-SAT search workers (1 makes runs reproducible).
    presolve : bool
        Use the shared presolve first (False: the model on the raw instance, the
        baseline of the benchmarks).
    hint : bool
        Hint CP-SAT with a greedy selection.
    max_solutions : int
        Most selections verified one by one when the integer optimum fails its
        verification (see the module docstring); past it the status is ``feasible``.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> CpSatSolver().solve(random_instance(3, 4, 20, seed=1)).status.value
    'optimal'
    """

    name = "cpsat"
    exact = True
    provides_bound = True
    supports_conflicts = True
    work_unit = "deterministic seconds"

    def __init__(self, workers: int = 1, presolve: bool = True, hint: bool = True,
                 max_solutions: int = 5000):
        check_int(workers, "workers", min=1)
        check_int(max_solutions, "max_solutions", min=1)
        self.workers = int(workers)
        self.presolve = bool(presolve)
        self.hint = bool(hint)
        self.max_solutions = int(max_solutions)

    @classmethod
    def available(cls):
        """Whether OR-tools can be imported (it is not imported here).

        Returns
        -------
        tuple of (bool, str)
        """
        return module_available("ortools")

    @property
    def reductions(self):
        """The full presolve, or only the budget reduction with ``presolve=False``."""
        return FULL if self.presolve else frozenset({"budget"})

    def solve_presolved(self, pre: Presolved, deadline: Deadline, seed):
        """Solve the integer model with CP-SAT and verify its answers (module docstring).

        Parameters
        ----------
        pre : Presolved
            The presolved instance.
        deadline : Deadline
            Handed to CP-SAT as its time limit and checked while the model is built.
        seed : int or numpy.random.Generator or None
            Draws CP-SAT's random seed (None: seed 0).

        Returns
        -------
        tuple
            ``(selection, status, bound, stats)`` as
            :meth:`~solvers.base.Solver.solve_presolved`.
        """
        # the search verifies every selection on the original instance, so it keeps
        # original indices; the chain wants positions in pre.candidates
        sel, status, bound, stats = self._search(pre, deadline, seed)
        return (None if sel is None else pre.to_local(sel)), status, bound, stats

    def _search(self, pre: Presolved, deadline: Deadline, seed):
        try:
            from ortools.sat.python import cp_model
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise SolverUnavailableError(f"solver 'cpsat' needs ortools: {exc}") from exc

        instance = pre.instance
        stats: dict[str, Any] = {}
        if instance.has_conflicts:
            start = conflict_free_start(pre, deadline)  # None when the quick search finds none
        else:
            start = greedy_start(pre, deadline=deadline)
        best_sel = None if start is None else pre.to_original(start)
        best_obj = -math.inf if best_sel is None else evaluate(instance, best_sel).objective
        if pre.n_points == 0 and best_sel is not None:
            return best_sel, SolveStatus.OPTIMAL, best_obj, stats
        n_c, n_p = pre.n_cameras, pre.n_points
        binary = pre.semantics == "binary"
        tie, tol = tolerance.tie_tol(instance), tolerance.opt_tol(instance)

        # Any: ortools sets the CamelCase methods used here (the names its older
        # releases know) on the class at run time, outside its stubs
        model: Any = cp_model.CpModel()
        C = [[model.NewBoolVar(f"C_{i}_{k}") for k in range(len(pre.candidates[i]))]
             for i in range(n_c)]
        for i in range(n_c):
            model.AddExactlyOne(C[i])
        if pre.budget is not None:
            scale = tolerance.cost_scale(instance)
            unit = scale / _COST_UNITS if scale > 0.0 else 1.0
            # costs down (never below 0), the budget with its tolerance up
            icost = [[max(0, int(math.floor(c / unit)) - 1) for c in pre.cost[i]]
                     for i in range(n_c)]
            ibudget = int(math.ceil(pre.budget_limit / unit)) + 1
            model.Add(sum(icost[i][k] * C[i][k] for i in range(n_c)
                          for k in range(len(C[i]))) <= ibudget)
        for (i, i2), m in local_conflicts(pre).items():
            if i < i2:
                for k, k2 in zip(*np.nonzero(m), strict=True):
                    model.AddBoolOr([C[i][int(k)].Not(), C[i2][int(k2)].Not()])
        # soft: v_j in [0, S] stands for min(1, sum / 2) * S
        cov_scale, units = _COV_SCALE[pre.semantics], _W_UNITS[pre.semantics]
        # points too light to matter (together at most a quarter of the optimality
        # tolerance) stay out of the model, counted as covered in the bound: weights
        # over many decades make CP-SAT's search crawl
        order = np.argsort(pre.weights, kind="stable")
        light = np.zeros(n_p, dtype=bool)
        light[order[np.cumsum(pre.weights[order]) <= 0.25 * tol]] = True
        dropped = float(pre.weights[light].sum())
        w_total = float(pre.weights[~light].sum())
        wint = _int_weights(np.where(light, 0.0, pre.weights), units)
        denom = units * (1 if binary else cov_scale)
        thr = int(math.floor(tolerance.THRESHOLD * cov_scale))
        terms, exprs = [], []
        cov = [np.ceil(pre.a[i] * cov_scale).astype(np.int64) for i in range(n_c)]
        built = True
        for j in range(n_p):
            if j % 64 == 0 and deadline.expired():
                built = False
                break
            if light[j]:
                continue
            expr = [int(cov[i][k, j]) * C[i][k] for i in range(n_c)
                    for k in np.flatnonzero(cov[i][:, j])]
            if not expr:
                continue
            if binary:
                v = model.NewBoolVar(f"v_{j}")
                model.Add(sum(expr) >= thr).OnlyEnforceIf(v)
            else:
                v = model.NewIntVar(0, cov_scale, f"v_{j}")
                model.Add(2 * v <= sum(expr) + 1)
            terms.append((wint[j], v))
            exprs.append((v, expr))
        if not built or deadline.expired():
            stats["cpsat_status"] = "deadline before the back-end"
            return best_sel, SolveStatus.TIME_LIMIT, None, stats
        if not terms and best_sel is not None:  # nothing a selection can change is left
            return best_sel, SolveStatus.OPTIMAL, w_total + dropped + pre.constant, stats
        objective = sum(wj * v for wj, v in terms) if terms else 0
        model.Maximize(objective)

        def real(units_value: float) -> float:
            """A bound in integer units as a bound on the real objective."""
            # widened by the round-off of the conversion (coverage_opt.tolerance)
            return (units_value / denom * w_total * (1.0 + tolerance.TIE_RTOL) + pre.constant
                    + dropped)

        solver = cp_model.CpSolver()
        solver.parameters.num_search_workers = self.workers
        solver.parameters.random_seed = 0 if seed is None else int(
            np.random.default_rng(seed).integers(0, 2**31 - 1))
        if self.hint and start is not None:
            for i in range(n_c):
                for k in range(len(C[i])):
                    model.AddHint(C[i][k], int(k == start[i]))
        _limits(solver, deadline)
        # CP-SAT's own SIGINT handler would stop the search and return its best as if
        # it had finished (the command then wrote its output and exited 0): the
        # search runs in a thread instead, and a signal stops it and raises
        solver.parameters.catch_sigint_signal = False
        code = call_interruptibly(lambda: solver.Solve(model), solver.StopSearch)
        stats["cpsat_status"] = solver.StatusName(code)
        rounds = 1
        if code == cp_model.INFEASIBLE and instance.has_conflicts:
            # costs down and the budget up only widen the feasible set and the conflicts
            # are exact: no selection of the real instance is feasible either
            return None, SolveStatus.INFEASIBLE, None, stats
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            # the relaxation holds the real (non-empty) feasible set: no INFEASIBLE
            status = SolveStatus.TIME_LIMIT if code == cp_model.UNKNOWN else \
                SolveStatus.ERROR
            if status == SolveStatus.ERROR:
                stats["reason"] = f"CP-SAT status {solver.StatusName(code)}"
            stats.update(rounds=rounds, branches=int(solver.NumBranches()))
            if status == SolveStatus.TIME_LIMIT:
                stats["stopped_by"] = _stopped_by(deadline)
            return best_sel, status, None, stats
        # no selection scores more than every point at its full weight
        bound = max(min(real(float(solver.BestObjectiveBound())),
                        w_total + dropped + pre.constant),
                    best_obj)

        def offer(local) -> None:
            nonlocal best_sel, best_obj
            sel = pre.to_original(local)
            ev = evaluate(instance, sel)
            if ev.feasible and ev.objective > best_obj + tie:
                best_sel, best_obj = sel, ev.objective

        offer([int(np.argmax([solver.Value(c) for c in C[i]])) for i in range(n_c)])
        status = SolveStatus.OPTIMAL if best_obj >= bound - tol else (
            SolveStatus.TIME_LIMIT if code != cp_model.OPTIMAL else SolveStatus.FEASIBLE)
        if status == SolveStatus.FEASIBLE and not deadline.expired():
            # rounding let the integer optimum look better than it is: enumerate every
            # selection whose integer objective could beat the best verified one (the
            # point values now fixed by the candidates) and verify each
            rounds = 2
            for v, expr in exprs:
                if binary:
                    model.Add(sum(expr) <= thr - 1).OnlyEnforceIf(v.Not())
                else:
                    t = model.NewIntVar(0, n_c * cov_scale + 1, "")
                    h = model.NewIntVar(0, (n_c * cov_scale + 1) // 2, "")
                    model.Add(t == sum(expr) + 1)
                    model.AddDivisionEquality(h, t, 2)
                    model.AddMinEquality(v, [h, cov_scale])
            model.ClearObjective()
            model.ClearHints()
            if best_sel is not None:
                target = (best_obj - pre.constant - dropped) / w_total * denom
                floor_units = int(math.floor(target - abs(target) * tolerance.TIE_RTOL)) - 1
                model.Add(objective >= floor_units)
            seen: set = set()
            cap = self.max_solutions

            class _Verify(cp_model.CpSolverSolutionCallback):
                def __init__(self):
                    super().__init__()
                    self.full = self.met = False

                def on_solution_callback(self):
                    local = tuple(int(np.argmax([self.Value(c) for c in C[i]]))
                                  for i in range(n_c))
                    if local not in seen:
                        seen.add(local)
                        offer(local)
                    if best_obj >= bound - tol:      # the bound is met: done
                        self.met = True
                        self.StopSearch()
                    elif len(seen) >= cap or deadline.expired():
                        self.full = True
                        self.StopSearch()

            solver = cp_model.CpSolver()
            solver.parameters.num_search_workers = 1
            solver.parameters.enumerate_all_solutions = True
            solver.parameters.catch_sigint_signal = False
            _limits(solver, deadline)
            cb = _Verify()
            code2 = call_interruptibly(lambda: solver.Solve(model, cb), solver.StopSearch)
            stats.update(enumerated=len(seen), cpsat_enum_status=solver.StatusName(code2))
            if cb.met:
                status = SolveStatus.OPTIMAL
            elif code2 in (cp_model.OPTIMAL, cp_model.INFEASIBLE) and not cb.full:
                # every selection left out scores below the best verified one
                bound, status = best_obj, SolveStatus.OPTIMAL
            elif deadline.expired():
                status = SolveStatus.TIME_LIMIT
        stats.update(rounds=rounds, branches=int(solver.NumBranches()))
        if status == SolveStatus.TIME_LIMIT:
            stats["stopped_by"] = _stopped_by(deadline)
        return best_sel, status, bound, stats

"""``cpsat``: the coverage model on OR-tools CP-SAT (optional, for comparison).

CP-SAT works on integers, so coverage values, costs and weights are scaled and
rounded: costs upwards and the budget downwards (a selection CP-SAT accepts always
keeps the real budget), coverage to the nearest ``1 / scale``. The answer is
re-evaluated on the real instance like every solver's. OR-tools is imported only
inside :meth:`CpSatSolver.solve`; without it the solver reports itself unavailable.
"""

from __future__ import annotations

import math

import numpy as np

from coverage_opt.errors import InvalidParameterError, SolverUnavailableError
from coverage_opt.model import SolveStatus, evaluate
from solvers.base import Deadline, Solver, module_available
from solvers.conflicts import conflict_free_start, local_conflicts
from solvers.presolve import greedy_start, presolve

__all__ = ["CpSatSolver"]

_SCALE = 10**6
_W_SCALE = 10**6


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
    """

    name = "cpsat"
    exact = True
    provides_bound = True
    supports_conflicts = True

    def __init__(self, workers: int = 1, presolve: bool = True, hint: bool = True):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InvalidParameterError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.presolve = bool(presolve)
        self.hint = bool(hint)

    @classmethod
    def available(cls):
        return module_available("ortools")

    def _solve(self, instance, deadline: Deadline, seed):
        try:
            from ortools.sat.python import cp_model
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise SolverUnavailableError(f"solver 'cpsat' needs ortools: {exc}") from exc

        pre = presolve(instance) if self.presolve else presolve(instance, dominance=False,
                                                                 points=False)
        stats = dict(pre.stats)
        n_c, n_p = pre.n_cameras, pre.n_points
        binary = pre.semantics == "binary"
        model = cp_model.CpModel()
        C = [[model.NewBoolVar(f"C_{i}_{k}") for k in range(len(pre.candidates[i]))]
             for i in range(n_c)]
        for i in range(n_c):
            model.AddExactlyOne(C[i])
        if pre.budget is not None:
            icost = [[int(math.ceil(c * _SCALE - 1e-6)) for c in pre.cost[i]] for i in range(n_c)]
            model.Add(sum(icost[i][k] * C[i][k] for i in range(n_c)
                          for k in range(len(C[i]))) <= int(math.floor((pre.budget + 1e-9)
                                                                        * _SCALE)))
        for (i, i2), m in local_conflicts(pre).items():
            if i < i2:
                for k, k2 in zip(*np.nonzero(m), strict=True):
                    model.AddBoolOr([C[i][int(k)].Not(), C[i2][int(k2)].Not()])
        terms = []
        for j in range(n_p):
            expr = []
            for i in range(n_c):
                for k, val in enumerate(pre.a[i][:, j]):
                    iv = int(round(val * _SCALE))
                    if iv:
                        expr.append(iv * C[i][k])
            if not expr:
                continue
            wj = int(round(pre.weights[j] * _W_SCALE))
            if binary:
                v = model.NewBoolVar(f"v_{j}")
                model.Add(sum(expr) >= 2 * _SCALE).OnlyEnforceIf(v)
                terms.append((wj, v))
            else:
                v = model.NewIntVar(0, _SCALE, f"v_{j}")
                model.Add(2 * v <= sum(expr))
                terms.append((wj, v))
        denom = _W_SCALE * (1 if binary else _SCALE)
        model.Maximize(sum(wj * v for wj, v in terms))
        start = None
        if self.hint:
            start = greedy_start(pre) if not instance.has_conflicts else conflict_free_start(pre)
        if start is not None:
            for i in range(n_c):
                for k in range(len(C[i])):
                    model.AddHint(C[i][k], int(k == start[i]))
        solver = cp_model.CpSolver()
        solver.parameters.num_search_workers = self.workers
        solver.parameters.random_seed = 0 if seed is None else int(
            np.random.default_rng(seed).integers(0, 2**31 - 1))
        remaining = deadline.remaining()
        if remaining is not None:
            solver.parameters.max_time_in_seconds = max(1e-3, remaining)
        code = solver.Solve(model)
        status_map = {
            cp_model.OPTIMAL: SolveStatus.OPTIMAL,
            cp_model.FEASIBLE: SolveStatus.TIME_LIMIT if remaining is not None
            else SolveStatus.FEASIBLE,
            cp_model.INFEASIBLE: SolveStatus.INFEASIBLE,
            cp_model.UNKNOWN: SolveStatus.TIME_LIMIT,
            cp_model.MODEL_INVALID: SolveStatus.ERROR,
        }
        status = status_map.get(code, SolveStatus.ERROR)
        stats.update(cpsat_status=solver.StatusName(code), branches=int(solver.NumBranches()))
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return None, status, None, stats
        local = [int(np.argmax([solver.Value(c) for c in C[i]])) for i in range(n_c)]
        # rounding of the weights: widen the bound by the largest possible error
        slack = len(terms) * (0.5 / _W_SCALE + n_c / _SCALE) + 1e-9
        bound = float(solver.BestObjectiveBound()) / denom + pre.constant + slack
        sel = pre.to_original(local)
        ev = evaluate(instance, sel)
        if not ev.feasible:  # cannot happen with costs rounded up; kept as a guard
            return None, SolveStatus.ERROR, None, stats
        if status == SolveStatus.OPTIMAL and ev.objective < bound - 2 * slack - 1e-9:
            # the integer model's optimum is not the real one (rounding)
            status = SolveStatus.FEASIBLE
        return sel, status, bound, stats

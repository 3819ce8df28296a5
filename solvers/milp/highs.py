"""``milp-highs``: the strengthened coverage MILP (:mod:`solvers.milp.model`) solved
by HiGHS, called directly through highspy.

The model is built after the shared presolve (:mod:`solvers.core.presolve`) and the
canonical coverage levels (:func:`solvers.core.presolve.canonical_levels`); its rows and
their proofs of validity live in :mod:`solvers.milp.model` (re-exported here:
``build_milp``, ``MilpModel``, ``BuildExpired``, ``scaled_model``). HiGHS starts from
the shared greedy selection (improved by single-camera swaps), which is usually
already optimal, so its work is to prove the bound.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coverage_opt import tolerance
from coverage_opt.model import SolveStatus, evaluate
from coverage_opt.validation import check_choice, check_int, check_number
from solvers.base import Solver, module_available
from solvers.core.conflicts import conflict_free_start
from solvers.core.deadline import Deadline
from solvers.core.presolve import Presolved, canonical_levels
from solvers.core.warmstart import greedy_start
from solvers.milp.model import (
    FORMULATIONS,
    BuildExpired,
    MilpModel,
    build_milp,
    check_max_subset,
    scaled_model,
)

__all__ = ["HighsMilpSolver", "MilpModel", "build_milp", "BuildExpired", "scaled_model"]


_BANNER_SHOWN = [False]


def new_highs() -> Any:
    """A silent ``highspy.Highs``; HiGHS prints a banner on the process's stdout when
    the first one is built, which would spoil machine-readable command output.

    Returns
    -------
    highspy.Highs
        With ``output_flag`` off.
    """
    import highspy

    if _BANNER_SHOWN[0]:
        h = highspy.Highs()
    else:
        import os
        import sys

        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_SHOWN[0] = True
    h.setOptionValue("output_flag", False)
    return h


def highs_model(model: MilpModel, *, relax: bool = False, maximize: bool = False) -> Any:
    """A ``highspy.Highs`` object holding ``model``: minimising ``-c x - offset``, or
    with ``maximize`` the model as stated (for files meant for other solvers).

    Parameters
    ----------
    model : MilpModel
        The model.
    relax : bool
        Drop the integrality (the LP relaxation).
    maximize : bool
        State the objective as a maximisation of ``c x + offset``.

    Returns
    -------
    highspy.Highs
        Silent (:func:`new_highs`), with the model passed, not yet run.
    """
    import highspy

    h = new_highs()
    lp = highspy.HighsLp()
    lp.num_col_ = int(model.c.shape[0])
    lp.num_row_ = int(model.A.shape[0])
    if maximize:
        lp.col_cost_ = model.c
        lp.offset_ = model.offset
        lp.sense_ = highspy.ObjSense.kMaximize
    else:
        lp.col_cost_ = -model.c
        lp.offset_ = -model.offset
    lp.col_lower_ = model.col_lo
    lp.col_upper_ = model.col_hi
    inf = highspy.kHighsInf
    lp.row_lower_ = np.where(np.isfinite(model.row_lo), model.row_lo, -inf)
    lp.row_upper_ = np.where(np.isfinite(model.row_hi), model.row_hi, inf)
    A = model.A.tocsc()
    A.sort_indices()
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(float)
    lp.a_matrix_.num_col_ = lp.num_col_
    lp.a_matrix_.num_row_ = lp.num_row_
    if not relax:
        lp.integrality_ = [highspy.HighsVarType.kInteger if b else highspy.HighsVarType.kContinuous
                           for b in model.integer]
    if model.col_names:
        lp.col_names_ = model.col_names
    if model.row_names:
        lp.row_names_ = model.row_names
    h.passModel(lp)
    return h


def _status_map():
    import highspy

    S = highspy.HighsModelStatus
    return {
        S.kOptimal: SolveStatus.OPTIMAL,
        S.kInfeasible: SolveStatus.INFEASIBLE,
        S.kTimeLimit: SolveStatus.TIME_LIMIT,
        S.kInterrupt: SolveStatus.TIME_LIMIT,
        S.kIterationLimit: SolveStatus.TIME_LIMIT,
        S.kSolutionLimit: SolveStatus.FEASIBLE,
        S.kObjectiveBound: SolveStatus.FEASIBLE,
        S.kObjectiveTarget: SolveStatus.FEASIBLE,
    }


def check_mip_params(mip_gap: Any, threads: Any) -> tuple[float, int]:
    """Validate the HiGHS MIP gap and thread count shared by the MILP solvers.

    Parameters
    ----------
    mip_gap : float
        Relative MIP gap, in ``[0, 1)``.
    threads : int
        HiGHS threads, at least 1.

    Returns
    -------
    tuple of (float, int)
        The two values, checked.

    Raises
    ------
    InvalidParameterError
        When either is out of its range (or not a number).
    """
    check_number(mip_gap, "mip_gap", min=0, max=1, max_open=True)
    check_int(threads, "threads", min=1)
    return float(mip_gap), int(threads)


class HighsMilpSolver(Solver):
    """The strengthened coverage MILP solved by HiGHS (through highspy).

    Parameters
    ----------
    mip_gap : float
        Relative MIP gap at which HiGHS stops; status ``optimal`` is reported only
        when the gap is closed to round-off (a larger gap gives ``feasible``).
    threads : int
        HiGHS threads.
    strengthen : bool
        Strengthen the model (:mod:`solvers.milp.model`; False: the plain model of
        the conventions, docs/conventions.rst, The coverage problem).
    presolve : bool
        Use the shared presolve (False: the plain model on all points).
    warm_start : bool
        Hand HiGHS the greedy selection (improved by swaps) as its first incumbent.
    levels : bool
        Binary semantics: lower coverage values to their canonical levels first
        (:func:`solvers.core.presolve.canonical_levels`), which tightens the relaxation.
    max_subset : int
        Largest camera set of the hull inequalities (:func:`build_milp`). Pairs
        (the default) roughly quarter the nodes on the hard instances of
        ``examples/bench_exact.py``; triples tighten the root a little more but
        cost more per LP than they save.
    tuned : bool
        HiGHS options for this model (:data:`TUNED_OPTIONS`): the greedy start is
        usually already optimal, so primal heuristics and root restarts only cost
        time; the search is left to prove the bound. HiGHS's presolve probing is
        off too: on this model it costs seconds and saves no nodes.
    formulation : {"strong", "hull"}
        Which strengthening (:data:`solvers.milp.model.FORMULATIONS`): ``"hull"`` is
        the model of the earlier releases, kept for comparison.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> HighsMilpSolver().solve(random_instance(3, 4, 20, seed=1)).status.value
    'optimal'
    """

    name = "milp-highs"
    exact = True
    provides_bound = True
    supports_conflicts = True
    work_unit = "nodes"
    settles = True

    def __init__(self, mip_gap: float = 0.0, threads: int = 1, strengthen: bool = True,
                 presolve: bool = True, warm_start: bool = True, levels: bool = True,
                 max_subset: int = 2, tuned: bool = True, formulation: str = "strong"):
        self.mip_gap, self.threads = check_mip_params(mip_gap, threads)
        self.strengthen = bool(strengthen)
        self.presolve = bool(presolve)
        self.warm_start = bool(warm_start)
        self.levels = bool(levels)
        self.max_subset = check_max_subset(max_subset)
        self.tuned = bool(tuned)
        check_choice(formulation, "formulation", FORMULATIONS)
        self.formulation = formulation

    @classmethod
    def available(cls):
        """Whether highspy can be imported (it is not imported here).

        Returns
        -------
        tuple of (bool, str)
        """
        return module_available("highspy")

    @property
    def reductions(self):
        """The full presolve, or only the budget reduction with ``presolve=False``."""
        return frozenset({"budget", "points", "merge", "dominance"} if self.presolve else
                         {"budget"})

    def solve_presolved(self, pre, deadline: Deadline, seed):
        """Build the MILP of ``pre`` and solve it with HiGHS (:func:`solve_highs`).

        Parameters
        ----------
        pre : Presolved
            The presolved instance (canonical levels are applied here).
        deadline : Deadline
            A quarter of what is left may go to the canonical levels; the model is
            built and HiGHS runs under the rest.
        seed : int or numpy.random.Generator or None
            Sets HiGHS's ``random_seed`` (None: 0).

        Returns
        -------
        tuple
            ``(selection, status, bound, stats)`` as
            :meth:`~solvers.base.Solver.solve_presolved`; on a deadline while the
            model is built, the warm start with status ``time_limit``.
        """
        # the warm start first: it is the answer if the deadline comes early
        start = _warm_start(pre, deadline)
        if self.presolve and self.levels and self.strengthen:
            pre = canonical_levels(pre, deadline=_share(deadline, 0.25))
        try:
            model = build_milp(pre, strengthen=self.strengthen, max_subset=self.max_subset,
                               names=False, deadline=deadline,
                               **FORMULATIONS[self.formulation])
        except BuildExpired:
            return (start, SolveStatus.TIME_LIMIT, None,
                    dict(pre.stats, model_status="deadline while building the model"))
        sel, status, bound, stats = solve_highs(
            model, deadline, mip_gap=self.mip_gap, threads=self.threads, seed=seed,
            warm_start=self.warm_start, options=TUNED_OPTIONS if self.tuned else None,
            start=start)
        return (None if sel is None else pre.to_local(sel)), status, bound, stats


def _share(deadline: Deadline, fraction: float) -> Deadline:
    """A deadline ``fraction`` of the way to ``deadline`` (itself without a limit):
    an optional step (canonical levels) must leave the back-end most of the time."""
    remaining = deadline.remaining()
    return deadline if remaining is None else Deadline(max(1e-6, fraction * remaining))  # not a tolerance: seconds


def _seed_int(seed) -> int:
    if seed is None:
        return 0
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    return int(seed) % (2**31 - 1)


_THREADS: list[int | None] = [None]


def _ensure_threads(threads: int) -> None:
    """HiGHS keeps one global scheduler; it refuses a run whose thread count differs
    from the scheduler's, so the scheduler is rebuilt when the count changes."""
    import highspy

    if _THREADS[0] != threads:
        # another HiGHS run in this process (an LP through cvxpy, say) may have
        # started the scheduler with its own count
        highspy.Highs.resetGlobalScheduler(True)
        _THREADS[0] = threads


#: HiGHS's ``presolve_rule_off`` bit of its presolve probing (rule 15,
#: ``kPresolveRuleProbing`` of ``PresolveRuleType`` in ``lp_data/HConst.h``).
PRESOLVE_PROBING_OFF = 1 << 15

#: HiGHS options of ``milp-highs`` (``tuned=True``). None of them changes what is
#: proven (the gap stays 0); on the paper-scale instances they halve the time.
#: HiGHS's presolve probing is off: on this model (one-hot rows, contribution
#: columns, hull rows) it spends seconds tracing the implications of every
#: candidate through the contribution columns and finds nothing the search needs:
#: on ``examples/bench_milp.py``'s hard instance (seed 0) its presolve took 5.7 of
#: 13.5 s, without probing 0.2 s, with about as many nodes (129 against 115; paper
#: frame 0: 51 against 105).
TUNED_OPTIONS = {
    "presolve_rule_off": PRESOLVE_PROBING_OFF,
    "mip_heuristic_effort": 0.0,
    "mip_heuristic_run_feasibility_jump": False,
    "mip_heuristic_run_rins": False,
    "mip_heuristic_run_rens": False,
    "mip_heuristic_run_root_reduced_cost": False,
    "mip_allow_restart": False,
    "mip_pscost_minreliable": 0,
}


def mip_abs_gap(mip_gap: float) -> float:
    """HiGHS's absolute gap on the scaled objective (``1e-10`` of the sum of the
    weights when the gap is to be closed).

    Parameters
    ----------
    mip_gap : float
        The relative gap asked for (0: closed).

    Returns
    -------
    float
        :data:`~coverage_opt.tolerance.HIGHS_ABS_GAP_CLOSED` for a gap of 0, else
        :data:`~coverage_opt.tolerance.HIGHS_ABS_GAP`.
    """
    return tolerance.HIGHS_ABS_GAP_CLOSED if mip_gap == 0.0 else tolerance.HIGHS_ABS_GAP


def _warm_start(pre: Presolved, deadline: Deadline):
    """The greedy start, or with conflicts a conflict-free one (None if none is found)."""
    if pre.instance.has_conflicts:
        return conflict_free_start(pre, deadline)
    return greedy_start(pre, deadline=deadline)


def solve_highs(model: MilpModel, deadline: Deadline, *, mip_gap: float = 0.0,
                threads: int = 1, seed=None, warm_start: bool = True, options=None,
                start=None):
    """Solve a :class:`MilpModel` with HiGHS; returns the ``_solve`` tuple.

    The objective goes to HiGHS divided by the instance's objective scale (the sum of
    the weights) and the budget row by its cost scale, so HiGHS's absolute
    tolerances mean the same for any units. ``options`` are extra HiGHS options
    (name to value); a name this HiGHS does not know is skipped. ``start`` is a
    selection (positions in ``model.pre.candidates``) to warm-start from (default: the
    greedy start). When the deadline
    has passed before HiGHS could start, the warm start comes back with status
    ``time_limit``.

    Parameters
    ----------
    model : MilpModel
        The (unscaled) model.
    deadline : Deadline
        HiGHS's time limit is what is left of it.
    mip_gap : float
        Relative MIP gap (0: closed; above 0 an optimum is reported ``feasible``
        unless HiGHS closed the gap anyway).
    threads : int
        HiGHS threads.
    seed : int or numpy.random.Generator, optional
        Sets HiGHS's ``random_seed`` (None: 0).
    warm_start : bool
        Hand HiGHS ``start`` as its first incumbent.
    options : dict, optional
        Extra HiGHS options, name to value.
    start : array_like of int, optional
        Positions in ``model.pre.candidates``; with ``warm_start`` and without a
        start, the greedy start is computed.

    Returns
    -------
    selection : ndarray of int64 or None
        Original candidate indices (the better of HiGHS's and the start's).
    status : SolveStatus
    bound : float or None
        HiGHS's dual bound, widened by :func:`~coverage_opt.tolerance.backend_slack`.
    stats : dict
    """
    import highspy

    pre = model.pre
    inst = pre.instance
    obj_scale = tolerance.objective_scale(inst)
    stats = {"rows": int(model.A.shape[0]), "cols": int(model.A.shape[1]), **pre.stats}
    if start is None and (warm_start or deadline.expired()):
        start = _warm_start(pre, deadline)
    if deadline.expired():
        stats["model_status"] = "deadline before the back-end"
        return (None if start is None else pre.to_original(start)), SolveStatus.TIME_LIMIT, \
            None, stats
    h = highs_model(scaled_model(model, obj_scale, tolerance.cost_scale(inst)))
    _ensure_threads(int(threads))
    h.setOptionValue("threads", int(threads))
    h.setOptionValue("mip_rel_gap", float(mip_gap))
    h.setOptionValue("mip_abs_gap", mip_abs_gap(mip_gap))
    h.setOptionValue("random_seed", _seed_int(seed))
    # HiGHS's own feasibility tolerances stay at their defaults (tighter ones, 1e-9,
    # made HiGHS 1.16 report wrong optima); its rows already carry the coverage and
    # budget tolerances, and every answer is verified on the real data
    for key, value in (options or {}).items():
        # an option this HiGHS lacks returns an error status (no exception): it only tunes
        h.setOptionValue(key, value)
    if inst.has_conflicts and deadline.limit is not None:
        # HiGHS 1.16's MIP presolve does not look at the clock: on the global goal
        # instance (6 x 435 x 3,200, 45,063 conflicts) it ran 212 s past a 10 s limit;
        # without it the limit holds (11.4 s)
        h.setOptionValue("presolve", "off")
    remaining = deadline.remaining()
    if remaining is not None:
        h.setOptionValue("time_limit", max(1e-3, remaining))
    if deadline.work_limit is not None:
        # the work limit: HiGHS's node count (its MIP search is deterministic for a
        # given model, options and thread count; the clock stays a guard)
        h.setOptionValue("mip_max_nodes", int(deadline.work_limit))
    if warm_start and start is not None:
        x0 = model.start_vector(start)
        h.setSolution(x0.shape[0], np.arange(x0.shape[0], dtype=np.int32), x0)
    h.run()
    status = h.getModelStatus()
    info = h.getInfo()
    stats.update(model_status=h.modelStatusToString(status), nodes=int(info.mip_node_count))
    mapped = _status_map().get(status, SolveStatus.ERROR)
    if status == highspy.HighsModelStatus.kSolutionLimit and deadline.work_limit is not None:
        # HiGHS names its node limit a solution limit
        mapped = SolveStatus.TIME_LIMIT
        stats["stopped_by"] = "work"
    elif mapped == SolveStatus.TIME_LIMIT:
        stats["stopped_by"] = "time"
    has_sol = info.primal_solution_status == highspy.kSolutionStatusFeasible
    sel = None
    if has_sol:
        sel = model.selection(np.asarray(h.getSolution().col_value))
        # HiGHS accepts rows within its feasibility tolerance; the budget here is exact
        if not evaluate(inst, sel).feasible:
            sel = None
    if mapped == SolveStatus.INFEASIBLE and not inst.has_conflicts:
        # the instance is feasible (Solver.solve checked): a back-end defect, said so
        stats["reason"] = "HiGHS reported a feasible instance infeasible"
        mapped = SolveStatus.ERROR
    if start is not None:
        # HiGHS may drop a start it cannot verify; the greedy selection is still valid
        greedy = pre.to_original(start)
        if sel is None or evaluate(inst, greedy).objective > \
                evaluate(inst, sel).objective + tolerance.tie_tol(inst):
            sel = greedy
    bound = None
    dual = info.mip_dual_bound
    if np.isfinite(dual) and abs(dual) < 1e300 and mapped != SolveStatus.ERROR:
        bound = -float(dual) * obj_scale if obj_scale > 0.0 else -float(dual)
        bound += tolerance.backend_slack(inst)     # HiGHS's own tolerances
    if mapped == SolveStatus.OPTIMAL and mip_gap > 0.0 and info.mip_gap > tolerance.HIGHS_GAP_ZERO:
        mapped = SolveStatus.FEASIBLE
    if sel is None and mapped in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE):
        mapped = SolveStatus.ERROR
    # whether the verified objective meets the bound is the shared status rule
    # (solvers.base.finish)
    return sel, mapped, bound, stats

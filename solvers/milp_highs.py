"""``milp-highs``: the MILP of the project's conventions (docs/conventions.rst, The coverage problem), strengthened, built directly in highspy.

The plain model (``v_j <= 0.5 sum_ik a_ikj C_ik``) has a weak LP relaxation: one
camera seeing a point fully already lets ``v_j = 1/2``. Here, after the shared
presolve (:mod:`solvers.presolve`), the binary semantics gets the convex hull of
each point's threshold in the space of the per-camera contributions
``y_ij = sum_k a_ikj C_ik`` with ``0 <= y_ij <= u_ij = max_k a_ikj``: ``v_j = 1``
needs ``sum_i y_ij >= 2``, so for every set ``T`` of cameras with
``sum_{i in T} u_ij < 2``,

    (2 - sum_{i in T} u_ij) v_j <= sum_{i not in T} y_ij

(``T`` empty is the plain row; ``T = {i}`` says that some other camera must see the
point). Together they describe ``conv{(y, v)}`` exactly for each point on its own.
Before that, coverage values are lowered to their canonical levels
(:func:`solvers.presolve.canonical_levels`), which shrinks ``u`` and tightens the
relaxation further. What is left of the gap comes from interactions between points
(and the budget), which only the search closes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from coverage_opt import tolerance
from coverage_opt.errors import InvalidParameterError
from coverage_opt.model import SolveStatus, evaluate
from solvers.base import Deadline, Solver, module_available
from solvers.conflicts import add_conflict_rows, conflict_free_start
from solvers.presolve import Presolved, canonical_levels, greedy_start, presolve

__all__ = ["HighsMilpSolver", "MilpModel", "build_milp", "BuildExpired"]


class BuildExpired(Exception):
    """The deadline passed while a model was being built."""


@dataclass
class MilpModel:
    """A maximisation MILP ``max c x + offset`` s.t. ``row_lo <= A x <= row_hi``.

    Columns ``0 .. n_c - 1`` are the candidate binaries ``C`` (``col_cam``,
    ``col_pos`` give each one's camera and position in ``pre.candidates``), then one
    column per kept point ``v_j``.
    """

    pre: Presolved
    c: np.ndarray
    offset: float
    A: sp.csc_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integer: np.ndarray
    col_cam: np.ndarray
    col_pos: np.ndarray
    col_names: list
    row_names: list
    #: ``y = Y @ C``: the contribution columns after the point columns (may be empty)
    Y: sp.csr_matrix | None = None
    #: index of the budget row (None without a budget)
    budget_row: int | None = None

    @property
    def n_choice(self) -> int:
        return int(self.col_cam.shape[0])

    def selection(self, x: np.ndarray) -> np.ndarray:
        """Original candidate indices from a column vector (largest C per camera)."""
        local = []
        for i in range(self.pre.n_cameras):
            cols = np.flatnonzero(self.col_cam == i)
            local.append(int(self.col_pos[cols[np.argmax(x[cols])]]))
        return self.pre.to_original(local)

    def start_vector(self, local) -> np.ndarray:
        """Column values of a selection given as positions in ``pre.candidates``."""
        x = np.zeros(self.c.shape[0])
        for col in range(self.n_choice):
            if local[self.col_cam[col]] == self.col_pos[col]:
                x[col] = 1.0
        sums = sum(self.pre.a[i][local[i]] for i in range(self.pre.n_cameras)) \
            if self.pre.n_points else np.zeros(0)
        n_v = self.pre.n_points
        x[self.n_choice:self.n_choice + n_v] = self.pre.values(sums)
        if self.Y is not None and self.Y.shape[0]:
            x[self.n_choice + n_v:] = self.Y @ x[:self.n_choice]
        return x


def build_milp(instance_or_pre, *, strengthen: bool = True, max_subset: int = 2,
               presolved: bool = True, names: bool = True, deadline=None) -> MilpModel:
    """Build the coverage MILP (the project's conventions (docs/conventions.rst, The coverage problem)) as sparse arrays.

    Parameters
    ----------
    instance_or_pre : Instance or Presolved
    strengthen : bool
        Binary semantics: state the threshold through contribution columns ``y_ij``
        with the hull inequalities of the module docstring (False: the plain rows
        ``2 v_j <= sum a C`` of the project's conventions (docs/conventions.rst, The coverage problem)).
    max_subset : {1, 2}
        Largest camera set ``T`` enumerated for the hull inequalities (sets of two
        matter only where coverage values are fractional).
    presolved : bool
        When given an Instance, presolve it first (otherwise only the identity map).
    names : bool
        Name rows and columns (for model files); without, ``row_names`` and
        ``col_names`` are empty lists, which saves time on large models.
    deadline : solvers.base.Deadline, optional
        Checked between the blocks of rows: past it, :class:`BuildExpired` is raised.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> m = build_milp(random_instance(3, 4, 20, seed=0))
    >>> m.A.shape[1] == m.c.shape[0]
    True
    """
    if max_subset not in (1, 2):
        raise InvalidParameterError(f"max_subset must be 1 or 2, got {max_subset!r}")
    if isinstance(instance_or_pre, Presolved):
        pre = instance_or_pre
    else:
        pre = presolve(instance_or_pre) if presolved else presolve(
            instance_or_pre, dominance=False, points=False)
    n_c, n_p = pre.n_cameras, pre.n_points
    binary = pre.semantics == "binary"
    # the binary threshold with its tolerance (coverage_opt.tolerance): the model
    # counts a point exactly when evaluate does
    thr = tolerance.THRESHOLD
    col_cam = np.concatenate([np.full(len(c), i) for i, c in enumerate(pre.candidates)])
    col_pos = np.concatenate([np.arange(len(c)) for c in pre.candidates])
    n_x = col_cam.shape[0]
    a_cols = np.concatenate(pre.a, axis=0) if n_p else np.zeros((n_x, 0))  # (n_x, P)
    with_names = bool(names)
    rows, cols, vals, lo, hi, names = [], [], [], [], [], []
    budget_row = None
    n_rows = [0]

    def add_rows(count, low, high, label):
        """Reserve ``count`` rows; returns the index of the first."""
        first = n_rows[0]
        n_rows[0] += count
        lo.append(np.full(count, low, dtype=float))
        hi.append(np.full(count, high, dtype=float))
        if with_names:
            names.extend(label(t) for t in range(count))
        if deadline is not None and deadline.expired():
            raise BuildExpired("deadline reached while building the MILP")
        return first

    def add_entries(r, c, v):
        rows.append(np.asarray(r, dtype=np.int64).ravel())
        cols.append(np.asarray(c, dtype=np.int64).ravel())
        vals.append(np.broadcast_to(np.asarray(v, dtype=float), np.shape(r)).ravel())

    r0 = add_rows(n_c, 1.0, 1.0, lambda t: f"one_{t}")
    add_entries(r0 + col_cam, np.arange(n_x), 1.0)
    if pre.budget is not None:
        r0 = add_rows(1, -np.inf, pre.budget_limit, lambda t: "budget")
        budget_row = r0
        add_entries(np.full(n_x, r0), np.arange(n_x), np.concatenate(pre.cost))
    if pre.instance.has_conflicts:
        add_conflict_rows(pre, col_cam, col_pos, add_rows, add_entries)
    v_col = n_x + np.arange(n_p)
    n_col = n_x + n_p
    extra_lo = np.zeros(0)
    extra_hi = np.zeros(0)
    extra_names: list = []
    Y = None
    if binary and strengthen and n_p:
        u = np.array([pre.a[i].max(axis=0) for i in range(n_c)])        # (n_c, P)
        # coefficient tightening: a value that cannot reach the threshold even with
        # every other camera at its best never matters
        others = u.sum(axis=0)[None, :] - u
        a_cols = np.where(tolerance.covered(a_cols + others[col_cam]), a_cols, 0.0)
        u = np.array([a_cols[col_cam == i].max(axis=0) for i in range(n_c)])
        sees = u > 0
        # y_ij: camera i's contribution to point j, a column of its own so that the
        # threshold rows stay short
        pair_i, pair_j = np.nonzero(sees)
        n_y = pair_i.size
        y_of = np.full((n_c, n_p), -1, dtype=np.int64)
        y_of[pair_i, pair_j] = n_col + np.arange(n_y)
        extra_lo, extra_hi = np.zeros(n_y), u[pair_i, pair_j]
        extra_names = [f"y_{i}_{j}" for i, j in zip(pair_i, pair_j, strict=True)] \
            if with_names else []
        r0 = add_rows(n_y, 0.0, 0.0, lambda t: f"y_{pair_i[t]}_{pair_j[t]}")
        row_of = np.full((n_c, n_p), -1, dtype=np.int64)
        row_of[pair_i, pair_j] = r0 + np.arange(n_y)
        x_idx, j_idx = np.nonzero(a_cols)
        add_entries(row_of[col_cam[x_idx], j_idx], x_idx, -a_cols[x_idx, j_idx])
        add_entries(r0 + np.arange(n_y), n_col + np.arange(n_y), 1.0)
        Y = sp.csr_matrix((a_cols[x_idx, j_idx],
                           (row_of[col_cam[x_idx], j_idx] - r0, x_idx)), shape=(n_y, n_x))
        # the threshold itself: 2 v_j <= sum_i y_ij (2 less the coverage tolerance)
        r0 = add_rows(n_p, -np.inf, 0.0, lambda t: f"p{t}")
        add_entries(r0 + np.arange(n_p), v_col, thr)
        add_entries(r0 + pair_j, y_of[pair_i, pair_j], -1.0)
        # T = {i}: (2 - u_ij) v_j <= sum_{i' != i} y_i'j
        ci, cj = np.nonzero(sees)
        r0 = add_rows(ci.size, -np.inf, 0.0, lambda t: f"p{cj[t]}_{ci[t]}")
        rid = r0 + np.arange(ci.size)
        add_entries(rid, v_col[cj], thr - u[ci, cj])
        for other in range(n_c):
            m = (ci != other) & sees[other, cj]
            add_entries(rid[m], y_of[other, cj[m]], -1.0)
        if max_subset >= 2:
            for i1 in range(n_c):
                for i2 in range(i1 + 1, n_c):
                    rhs = thr - u[i1] - u[i2]
                    m = sees[i1] & sees[i2] & (rhs > 1e-9) & (sees.sum(axis=0) > 2)
                    js = np.flatnonzero(m)
                    if not js.size:
                        continue
                    r0 = add_rows(js.size, -np.inf, 0.0,
                                  lambda t, js=js, i1=i1, i2=i2: f"p{js[t]}_{i1}_{i2}")
                    rid = r0 + np.arange(js.size)
                    add_entries(rid, v_col[js], rhs[js])
                    for other in range(n_c):
                        if other in (i1, i2):
                            continue
                        mm = sees[other, js]
                        add_entries(rid[mm], y_of[other, js[mm]], -1.0)
    elif n_p:
        # plain rows: 2 v_j <= sum a C (binary), v_j <= 0.5 sum a C (soft)
        r0 = add_rows(n_p, -np.inf, 0.0, lambda t: f"p{t}")
        add_entries(r0 + np.arange(n_p), v_col, thr if binary else 1.0)
        x_idx, j_idx = np.nonzero(a_cols)
        add_entries(r0 + j_idx, x_idx, -(1.0 if binary else 0.5) * a_cols[x_idx, j_idx])
    n_extra = extra_lo.shape[0]
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_rows[0], n_col + n_extra))
    c = np.concatenate([np.zeros(n_x), pre.weights, np.zeros(n_extra)])
    col_names = ([f"C_{col_cam[t]}_{pre.candidates[col_cam[t]][col_pos[t]]}"
                  for t in range(n_x)] + [f"v_{j}" for j in range(n_p)] + extra_names
                 if with_names else [])
    return MilpModel(pre, c, pre.constant, A, np.concatenate(lo), np.concatenate(hi),
                     np.concatenate([np.zeros(n_col), extra_lo]),
                     np.concatenate([np.ones(n_col), extra_hi]),
                     np.array([True] * n_x + [binary] * n_p + [False] * n_extra, dtype=bool),
                     col_cam, col_pos, col_names, names, Y, budget_row)


_BANNER_SHOWN = [False]


def new_highs():
    """A silent ``highspy.Highs``; HiGHS prints a banner on the process's stdout when
    the first one is built, which would spoil machine-readable command output."""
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


def highs_model(model: MilpModel, *, relax: bool = False, maximize: bool = False):
    """A ``highspy.Highs`` object holding ``model``: minimising ``-c x - offset``, or
    with ``maximize`` the model as stated (for files meant for other solvers)."""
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


def check_mip_params(mip_gap, threads) -> tuple[float, int]:
    """Validate the HiGHS MIP gap and thread count shared by the MILP solvers."""
    if isinstance(mip_gap, bool) or not (isinstance(mip_gap, (int, float))
                                         and 0.0 <= mip_gap < 1.0):
        raise InvalidParameterError(f"mip_gap must be in [0, 1), got {mip_gap!r}")
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidParameterError(f"threads must be an integer >= 1, got {threads!r}")
    return float(mip_gap), threads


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
        Add the hull inequalities (False: the plain model of the project's conventions (docs/conventions.rst, The coverage problem)).
    presolve : bool
        Use the shared presolve (False: the plain model on all points).
    warm_start : bool
        Hand HiGHS a greedy selection as its first incumbent.
    levels : bool
        Binary semantics: lower coverage values to their canonical levels first
        (:func:`solvers.presolve.canonical_levels`), which tightens the relaxation.
    max_subset : {1, 2}
        Largest camera set of the hull inequalities (:func:`build_milp`). The rows
        for pairs tighten the root a little but cost more per LP than they save in
        nodes on the paper-scale instances, so they are off by default.
    tuned : bool
        HiGHS options for this model (:data:`TUNED_OPTIONS`): the greedy start is
        usually already optimal, so primal heuristics and root restarts only cost
        time; the search is left to prove the bound.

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

    def __init__(self, mip_gap: float = 0.0, threads: int = 1, strengthen: bool = True,
                 presolve: bool = True, warm_start: bool = True, levels: bool = True,
                 max_subset: int = 1, tuned: bool = True):
        self.mip_gap, self.threads = check_mip_params(mip_gap, threads)
        self.strengthen = bool(strengthen)
        self.presolve = bool(presolve)
        self.warm_start = bool(warm_start)
        self.levels = bool(levels)
        if max_subset not in (1, 2):
            raise InvalidParameterError(f"max_subset must be 1 or 2, got {max_subset!r}")
        self.max_subset = max_subset
        self.tuned = bool(tuned)

    @classmethod
    def available(cls):
        return module_available("highspy")

    @property
    def reductions(self):
        return frozenset({"budget", "points", "merge", "dominance"} if self.presolve else
                         {"budget"})

    def solve_presolved(self, pre, deadline: Deadline, seed):
        # the warm start first: it is the answer if the deadline comes early
        start = _warm_start(pre, deadline)
        if self.presolve and self.levels and self.strengthen:
            pre = canonical_levels(pre, deadline=_share(deadline, 0.25))
        try:
            model = build_milp(pre, strengthen=self.strengthen, max_subset=self.max_subset,
                               names=False, deadline=deadline)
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
    return deadline if remaining is None else Deadline(max(1e-6, fraction * remaining))


def _seed_int(seed) -> int:
    if seed is None:
        return 0
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    return int(seed) % (2**31 - 1)


_THREADS = [None]


def _ensure_threads(threads: int) -> None:
    """HiGHS keeps one global scheduler; it refuses a run whose thread count differs
    from the scheduler's, so the scheduler is rebuilt when the count changes."""
    import highspy

    if _THREADS[0] != threads:
        # another HiGHS run in this process (an LP through cvxpy, say) may have
        # started the scheduler with its own count
        highspy.Highs.resetGlobalScheduler(True)
        _THREADS[0] = threads


#: HiGHS options of ``milp-highs`` (``tuned=True``). None of them changes what is
#: proven (the gap stays 0); on the paper-scale instances they halve the time.
TUNED_OPTIONS = {
    "mip_heuristic_effort": 0.0,
    "mip_heuristic_run_feasibility_jump": False,
    "mip_heuristic_run_rins": False,
    "mip_heuristic_run_rens": False,
    "mip_heuristic_run_root_reduced_cost": False,
    "mip_allow_restart": False,
    "mip_pscost_minreliable": 0,
}


def scaled_model(model: MilpModel, obj_scale: float, cost_scale: float) -> MilpModel:
    """``model`` with the objective divided by ``obj_scale`` and the budget row by
    ``cost_scale`` (the same model: back-ends with absolute tolerances then see
    numbers near 1 whatever the units of the instance)."""
    c, offset, A, hi = model.c, model.offset, model.A, model.row_hi
    if obj_scale > 0.0:
        c, offset = c / obj_scale, offset / obj_scale
    if cost_scale > 0.0 and model.budget_row is not None:
        r = model.budget_row
        d = np.ones(A.shape[0])
        d[r] = 1.0 / cost_scale
        A = sp.csc_matrix(sp.diags(d) @ A)
        hi = hi.copy()
        hi[r] = hi[r] / cost_scale
    return replace(model, c=c, offset=offset, A=A, row_hi=hi)


def mip_abs_gap(mip_gap: float) -> float:
    """HiGHS's absolute gap on the scaled objective (``1e-10`` of the sum of the
    weights when the gap is to be closed)."""
    return 1e-10 if mip_gap == 0.0 else 1e-6


def _warm_start(pre: Presolved, deadline: Deadline):
    """The greedy start, or with conflicts a conflict-free one (None if none is found)."""
    if pre.instance.has_conflicts:
        return conflict_free_start(pre)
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
    if warm_start and start is not None:
        x0 = model.start_vector(start)
        h.setSolution(x0.shape[0], np.arange(x0.shape[0], dtype=np.int32), x0)
    h.run()
    status = h.getModelStatus()
    info = h.getInfo()
    stats.update(model_status=h.modelStatusToString(status), nodes=int(info.mip_node_count))
    mapped = _status_map().get(status, SolveStatus.ERROR)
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
    if mapped == SolveStatus.OPTIMAL and mip_gap > 0.0 and info.mip_gap > 1e-9:
        mapped = SolveStatus.FEASIBLE
    if sel is None and mapped in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE):
        mapped = SolveStatus.ERROR
    # whether the verified objective meets the bound is the shared status rule
    # (solvers.base.finish)
    return sel, mapped, bound, stats

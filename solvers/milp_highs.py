"""``milp-highs``: the MILP of SPEC section 5, strengthened, built directly in highspy.

The plain model (``v_j <= 0.5 sum_ik a_ikj C_ik``) has a weak LP relaxation: one
camera seeing a point fully already lets ``v_j = 1/2``. Here, after the shared
presolve (:mod:`solvers.presolve`), the binary semantics gets the convex hull of
each point's threshold in the space of the per-camera contributions
``y_ij = sum_k a_ikj C_ik`` with ``0 <= y_ij <= u_ij = max_k a_ikj``: ``v_j = 1``
needs ``sum_i y_ij >= 2``, so for every set ``T`` of cameras with
``sum_{i in T} u_ij < 2``,

    (2 - sum_{i in T} u_ij) v_j <= sum_{i not in T} y_ij

(``T`` empty is the plain row; ``T = {i}`` says that some other camera must see the
point). Together they describe ``conv{(y, v)}`` exactly, which is what makes the
model solve in well under a second at paper scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.sparse as sp

from coverage_opt.errors import InvalidParameterError
from coverage_opt.model import SolveStatus
from solvers.base import Deadline, Solver, module_available
from solvers.presolve import Presolved, greedy_start, presolve

__all__ = ["HighsMilpSolver", "MilpModel", "build_milp"]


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


def build_milp(instance_or_pre, *, strengthen: bool = True, max_subset: int = 3,
               presolved: bool = True, aggregate: bool = True) -> MilpModel:
    """Build the coverage MILP (SPEC section 5) as sparse arrays.

    Parameters
    ----------
    instance_or_pre : Instance or Presolved
    strengthen : bool
        Add the hull inequalities of the binary threshold (module docstring).
    max_subset : int
        Largest camera set ``T`` enumerated for them.
    presolved : bool
        When given an Instance, presolve it first (otherwise only the identity map).
    aggregate : bool
        Binary semantics: one continuous column ``y_ij`` per camera and point, so
        that the threshold rows are short (False: the rows hold the ``C`` directly).

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> m = build_milp(random_instance(3, 4, 20, seed=0))
    >>> m.A.shape[1] == m.c.shape[0]
    True
    """
    if isinstance(instance_or_pre, Presolved):
        pre = instance_or_pre
    else:
        pre = presolve(instance_or_pre) if presolved else presolve(
            instance_or_pre, dominance=False, points=False)
    n_c, n_p = pre.n_cameras, pre.n_points
    binary = pre.semantics == "binary"
    col_cam = np.concatenate([np.full(len(c), i) for i, c in enumerate(pre.candidates)])
    col_pos = np.concatenate([np.arange(len(c)) for c in pre.candidates])
    n_x = col_cam.shape[0]
    n_col = n_x + n_p
    a_cols = np.concatenate(pre.a, axis=0) if n_p else np.zeros((n_x, 0))  # (n_x, P)
    rows, cols, vals, lo, hi, names = [], [], [], [], [], []

    def add_row(c_idx, c_val, low, high, name):
        r = len(lo)
        rows.append(np.full(len(c_idx), r))
        cols.append(np.asarray(c_idx, dtype=np.int64))
        vals.append(np.asarray(c_val, dtype=float))
        lo.append(low)
        hi.append(high)
        names.append(name)

    for i in range(n_c):
        idx = np.flatnonzero(col_cam == i)
        add_row(idx, np.ones(idx.size), 1.0, 1.0, f"one_{i}")
    costs = np.concatenate(pre.cost)
    if pre.budget is not None:
        add_row(np.arange(n_x), costs, -np.inf, pre.budget, "budget")
    # coefficient tightening: a value that cannot reach the threshold even with every
    # other camera at its best never matters, and zeros make more rows sparse
    u_all = np.array([pre.a[i].max(axis=0) if n_p else np.zeros(0) for i in range(n_c)])
    if binary and n_p:
        others = u_all.sum(axis=0)[None, :] - u_all
        useless = a_cols + others[col_cam] < 2.0 - 1e-9
        a_cols = np.where(useless, 0.0, a_cols)
        u_all = np.array([a_cols[col_cam == i].max(axis=0) for i in range(n_c)])
    extra_lo, extra_hi, extra_int, extra_names = [], [], [], []
    y_col = {}
    if binary and aggregate:
        # y_ij: camera i's contribution to point j, a continuous column of its own so
        # that the threshold rows stay short
        for j in range(n_p):
            for i in np.flatnonzero(u_all[:, j] > 0):
                y_col[(int(i), j)] = n_col + len(extra_lo)
                extra_lo.append(0.0)
                extra_hi.append(float(u_all[i, j]))
                extra_int.append(False)
                extra_names.append(f"y_{i}_{j}")
        y_rows, y_cols_, y_vals = [], [], []
        for t, ((i, j), col) in enumerate(y_col.items()):
            idx = np.flatnonzero((col_cam == i) & (a_cols[:, j] > 0))
            add_row(np.append(idx, col), np.append(-a_cols[idx, j], 1.0), 0.0, 0.0,
                    f"y_{i}_{j}")
            y_rows.append(np.full(idx.size, t))
            y_cols_.append(idx)
            y_vals.append(a_cols[idx, j])
    Y = None
    if y_col:
        Y = sp.csr_matrix((np.concatenate(y_vals), (np.concatenate(y_rows),
                                                    np.concatenate(y_cols_))),
                          shape=(len(y_col), n_x))
    for j in range(n_p):
        col_a = a_cols[:, j]
        nz = np.flatnonzero(col_a)
        if binary:
            seeing = np.flatnonzero(u_all[:, j] > 0)
            if aggregate:
                ys = np.array([y_col[(int(i), j)] for i in seeing], dtype=np.int64)
                add_row(np.append(ys, n_x + j), np.append(-np.ones(ys.size), 2.0), -np.inf,
                        0.0, f"p{j}")
            else:
                add_row(np.append(nz, n_x + j), np.append(-col_a[nz], 2.0), -np.inf, 0.0,
                        f"p{j}")
            if not strengthen:
                continue
            u = u_all[:, j]
            for size in range(1, min(max_subset, seeing.size - 1) + 1):
                for T in combinations(seeing.tolist(), size):
                    rhs = 2.0 - u[list(T)].sum()
                    if rhs <= 1e-9:
                        continue
                    name = f"p{j}_" + "_".join(map(str, T))
                    if aggregate:
                        ys = np.array([y_col[(int(i), j)] for i in seeing if i not in T],
                                      dtype=np.int64)
                        add_row(np.append(ys, n_x + j), np.append(-np.ones(ys.size), rhs),
                                -np.inf, 0.0, name)
                    else:
                        sel = nz[~np.isin(col_cam[nz], T)]
                        add_row(np.append(sel, n_x + j), np.append(-col_a[sel], rhs),
                                -np.inf, 0.0, name)
        else:
            add_row(np.append(nz, n_x + j), np.append(-0.5 * col_a[nz], 1.0), -np.inf, 0.0,
                    f"p{j}")
    n_extra = len(extra_lo)
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(len(lo), n_col + n_extra))
    c = np.concatenate([np.zeros(n_x), pre.weights, np.zeros(n_extra)])
    col_names = [f"C_{col_cam[t]}_{pre.candidates[col_cam[t]][col_pos[t]]}"
                 for t in range(n_x)] + [f"v_{j}" for j in range(n_p)] + extra_names
    return MilpModel(pre, c, pre.constant, A, np.array(lo, dtype=float),
                     np.array(hi, dtype=float),
                     np.concatenate([np.zeros(n_col), extra_lo]),
                     np.concatenate([np.ones(n_col), extra_hi]),
                     np.array([True] * n_x + [binary] * n_p + extra_int, dtype=bool),
                     col_cam, col_pos, col_names, names, Y)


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
    lp.col_names_ = model.col_names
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
        Add the hull inequalities (False: the plain model of SPEC section 5).
    presolve : bool
        Use the shared presolve (False: the plain model on all points).
    warm_start : bool
        Hand HiGHS a greedy selection as its first incumbent.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> HighsMilpSolver().solve(random_instance(3, 4, 20, seed=1)).status.value
    'optimal'
    """

    name = "milp-highs"
    exact = True
    provides_bound = True

    def __init__(self, mip_gap: float = 0.0, threads: int = 1, strengthen: bool = True,
                 presolve: bool = True, warm_start: bool = True):
        if not (isinstance(mip_gap, (int, float)) and 0.0 <= mip_gap < 1.0):
            raise InvalidParameterError(f"mip_gap must be in [0, 1), got {mip_gap!r}")
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise InvalidParameterError(f"threads must be an integer >= 1, got {threads!r}")
        self.mip_gap = float(mip_gap)
        self.threads = threads
        self.strengthen = bool(strengthen)
        self.presolve = bool(presolve)
        self.warm_start = bool(warm_start)

    @classmethod
    def available(cls):
        return module_available("highspy")

    def _solve(self, instance, deadline: Deadline, seed):
        model = build_milp(instance, strengthen=self.strengthen, presolved=self.presolve)
        return solve_highs(model, deadline, mip_gap=self.mip_gap, threads=self.threads,
                           seed=seed, warm_start=self.warm_start)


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
        if _THREADS[0] is not None or threads != 1:
            highspy.Highs.resetGlobalScheduler(True)
        _THREADS[0] = threads


def solve_highs(model: MilpModel, deadline: Deadline, *, mip_gap: float = 0.0,
                threads: int = 1, seed=None, warm_start: bool = True):
    """Solve a :class:`MilpModel` with HiGHS; returns the ``_solve`` tuple."""
    import highspy

    pre = model.pre
    h = highs_model(model)
    _ensure_threads(int(threads))
    h.setOptionValue("threads", int(threads))
    h.setOptionValue("mip_rel_gap", float(mip_gap))
    # the default absolute gap (1e-6) is not small against point weights of ~1e-2
    h.setOptionValue("mip_abs_gap", 1e-10 if mip_gap == 0.0 else 1e-6)
    h.setOptionValue("random_seed", _seed_int(seed))
    remaining = deadline.remaining()
    if remaining is not None:
        h.setOptionValue("time_limit", max(1e-3, remaining))
    start = None
    if warm_start:
        start = greedy_start(pre)
        x0 = model.start_vector(start)
        h.setSolution(x0.shape[0], np.arange(x0.shape[0], dtype=np.int32), x0)
    h.run()
    status = h.getModelStatus()
    info = h.getInfo()
    stats = {"model_status": h.modelStatusToString(status), "nodes": int(info.mip_node_count),
             "rows": int(model.A.shape[0]), "cols": int(model.A.shape[1]), **pre.stats}
    mapped = _status_map().get(status, SolveStatus.ERROR)
    has_sol = info.primal_solution_status == highspy.kSolutionStatusFeasible
    sel = None
    if has_sol:
        x = np.asarray(h.getSolution().col_value)
        sel = model.selection(x)
    elif start is not None and mapped != SolveStatus.INFEASIBLE:
        # HiGHS may drop a start it cannot verify; the greedy selection is still valid
        sel = pre.to_original(start)
    bound = None
    dual = info.mip_dual_bound
    if np.isfinite(dual) and abs(dual) < 1e300 and mapped != SolveStatus.ERROR:
        bound = -float(dual)
    if mapped == SolveStatus.OPTIMAL and mip_gap > 0.0 and info.mip_gap > 1e-9:
        mapped = SolveStatus.FEASIBLE
    if sel is None and mapped in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE):
        mapped = SolveStatus.ERROR
    return sel, mapped, bound, stats

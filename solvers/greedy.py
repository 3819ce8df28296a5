"""``greedy``: the paper's G, cost-effective single camera changes.

From all-stay, repeatedly make the single camera change with the best gain per added
motion cost that keeps the budget; stop when no change gains. Changes that do not
raise the motion cost (the cost may fall when previous-step terms are non-zero) are
"free": while any free change gains, the one with the largest gain is made before
any change that spends budget. The answer is the better, by the paper's B, of that
greedy end point and the best single change from the start: without that
comparison cost-effectiveness greedy has no guarantee under a knapsack budget
(Khuller, Moss and Naor 1999).

If all-stay breaks the budget but the instance is feasible (stay is not always the
cheapest candidate once a camera has previous-step terms), the search starts from
every camera's cheapest candidate instead.

The module also holds the warm start of the exact solvers, :func:`greedy_start`
(the same cost-effectiveness rule from every camera's cheapest candidate, on a
:class:`~solvers.presolve.Presolved`, ties of the ratio going to the larger gain),
and the local search :func:`improve` that polishes it and the LP roundings.
"""

from __future__ import annotations

import numpy as np

from coverage_opt.model import Instance, SolveStatus
from solvers.base import Deadline, Solver
from solvers.incremental import TOL, CoverageState, better, presolve_reductions
from solvers.presolve import Presolved

__all__ = ["GreedySolver", "greedy_search", "start_selection", "greedy_start", "improve"]


def start_selection(instance: Instance) -> np.ndarray:
    """All-stay if it keeps the budget, else every camera's cheapest candidate.

    Examples
    --------
    >>> import numpy as np
    >>> from coverage_opt.model import Instance
    >>> a = np.full((2, 2, 1), 0.5)
    >>> start_selection(Instance(a, [1.0], [[0.0, 1.0], [0.0, 1.0]], budget=0)).tolist()
    [0, 0]
    >>> start_selection(Instance(a, [1.0], [[3.0, 1.0], [0.0, 1.0]], budget=1)).tolist()
    [1, 0]
    """
    stay = np.zeros(instance.n_cameras, dtype=np.int64)
    if instance.fits_budget(float(instance.motion_cost[:, 0].sum())):
        return stay
    return instance.cheapest_selection().astype(np.int64)


def greedy_search(state: CoverageState, *, fixed=None, deadline: Deadline | None = None,
                  max_steps: int | None = None) -> int:
    """Run the greedy rule on ``state`` in place; returns the number of changes made.

    Parameters
    ----------
    state : CoverageState
        Start selection; left at the greedy end point.
    fixed : sequence of int, optional
        Cameras that keep their candidate (used to complete partial assignments).
    deadline : Deadline, optional
        Checked before each change.
    max_steps : int, optional
        Safety cap (default ``4 * N_C * N_K``; every change strictly raises the
        objective, so the loop ends anyway).

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> st = CoverageState(random_instance(4, 5, 40, seed=3))
    >>> start = st.objective
    >>> steps = greedy_search(st)
    >>> st.objective >= start and st.feasible
    True
    """
    free_cams = np.ones(state.n_c, dtype=bool)
    if fixed is not None:
        free_cams[np.asarray(list(fixed), dtype=np.int64)] = False
    cams = np.flatnonzero(free_cams)
    cap = 4 * state.n_c * state.n_k if max_steps is None else int(max_steps)
    tol = TOL * state.scale
    steps = 0
    while steps < cap and cams.size:
        if deadline is not None and deadline.expired():
            break
        gain = state.gains(cams)
        dcost = state.cost_deltas()
        ok = (gain > tol) & (state.cost + dcost <= state.budget)
        if not ok.any():
            break
        free = ok & (dcost <= 0.0)
        if free.any():
            score = np.where(free, gain, -np.inf)
        else:
            score = np.where(ok, gain / np.where(dcost > 0, dcost, 1.0), -np.inf)
        i, k = np.unravel_index(int(np.argmax(score)), score.shape)
        state.move(i, k)
        steps += 1
    return steps


def best_single_change(state: CoverageState):
    """Best single camera change from the state's selection (objective, cost, i, k).

    Ties: lower cost, then the first (camera, candidate). None when no change keeps
    the budget.
    """
    gain = state.gains()
    dcost = state.cost_deltas()
    cost = state.cost + dcost
    obj = np.where(cost <= state.budget, state.objective + gain, -np.inf)
    top = obj.max()
    if not np.isfinite(top):
        return None
    ties = obj >= top - TOL * state.scale
    c = np.where(ties, cost, np.inf)
    i, k = np.unravel_index(int(np.argmin(c)), c.shape)
    return float(obj[i, k]), float(cost[i, k]), int(i), int(k)


def greedy_selection(instance: Instance, *, reduce: str = "light",
                     deadline: Deadline | None = None, state: CoverageState | None = None):
    """The paper's G: ``(selection, info)``, see the module docstring."""
    st = CoverageState(instance, start_selection(instance), reduce=reduce) if state is None \
        else state
    start = st.copy_selection()
    single = best_single_change(st)
    steps = greedy_search(st, deadline=deadline)
    sel = st.copy_selection()
    info = {"greedy_steps": steps, "greedy_objective": st.objective, "used_single": False}
    if single is not None and better(single[0], single[1], st.objective, st.cost, st.scale):
        st.reset(start)
        st.move(single[2], single[3])
        sel = st.copy_selection()
        info["used_single"] = True
    return sel, info


# -- the warm start of the exact solvers, on a Presolved -----------------------------

#: Largest stack of candidate rows (rows x points) evaluated in one expression.
_ROWS_ELEMS = 1 << 20


class _Rows:
    """Every camera's candidates stacked in one array (rows camera by camera), so that
    the objective of every single-camera change from a selection is one array
    expression (the other cameras held)."""

    def __init__(self, pre: Presolved):
        self.pre = pre
        sizes = [len(c) for c in pre.cost]
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.camera = np.repeat(np.arange(pre.n_cameras), sizes)
        self.a = np.concatenate(pre.a, axis=0) if pre.n_cameras else np.zeros((0, 0))
        self.cost = np.concatenate(pre.cost).astype(float)

    def value(self, s) -> float:
        pre = self.pre
        return float(pre.values(sum(pre.a[i][s[i]] for i in range(pre.n_cameras)))
                     @ pre.weights)

    def moves(self, s):
        """Objective and motion cost of every row (candidate) replacing its camera's
        choice in ``s``: arrays over the rows."""
        pre = self.pre
        rows = self.offset + np.asarray(s, dtype=np.int64)
        chosen = self.a[rows]
        sums = sum(chosen[i] for i in range(pre.n_cameras))
        cost = self.cost[rows]
        base_cost = float(sum(cost[i] for i in range(pre.n_cameras)))
        rest = sums[None, :] - chosen
        if self.a.size <= _ROWS_ELEMS:
            vals = pre.values(rest[self.camera] + self.a) @ pre.weights
        else:  # camera by camera: no temporary of the whole stack
            vals = np.concatenate([pre.values(rest[i][None, :] + pre.a[i]) @ pre.weights
                                   for i in range(pre.n_cameras)])
        return vals, base_cost - cost[self.camera] + self.cost


def greedy_start(pre: Presolved, deadline=None) -> np.ndarray:
    """A fast feasible selection (positions in ``pre.candidates``) for incumbents.

    Cost-effectiveness greedy from every camera's cheapest candidate (ties of the
    gain per cost go to the larger gain, then to the first camera and candidate),
    kept against the best single change, then improved by single-camera swaps
    (:func:`improve`) until none gains. Every step raises the objective by more than
    the tie tolerance and at most ``4 N_C K`` steps are taken, so it ends; with a
    ``deadline`` (:class:`~solvers.base.Deadline`) it stops there with the best
    selection so far (the cheapest one at the latest).

    Examples
    --------
    >>> from solvers.presolve import presolve
    >>> from solvers.testing import random_instance
    >>> pre = presolve(random_instance(4, 5, 40, seed=3))
    >>> greedy_start(pre).shape
    (4,)
    """
    budget = pre.budget_limit
    tie = pre.tie_tol
    sel = np.array([int(np.argmin(c)) for c in pre.cost], dtype=np.int64)
    if pre.n_points == 0:
        return sel
    rows = _Rows(pre)
    start = sel.copy()
    cur_obj = rows.value(sel)
    cur_cost = float(sum(pre.cost[i][sel[i]] for i in range(pre.n_cameras)))
    best_single = (cur_obj, cur_cost, sel.copy())
    first = True
    for _ in range(4 * pre.n_cameras * max(len(c) for c in pre.cost)):
        if deadline is not None and deadline.expired():
            break
        vals, costs = rows.moves(sel)
        ok = (costs <= budget) & (vals > cur_obj + tie)
        ok[rows.offset + sel] = False
        if not ok.any():
            break
        gain, extra = vals - cur_obj, costs - cur_cost
        with np.errstate(divide="ignore", invalid="ignore"):
            score = np.where(extra > 0.0, gain / np.where(extra > 0.0, extra, 1.0), np.inf)
        top = score[ok].max()
        r = int(np.argmax(np.where(ok & (score == top), gain, -np.inf)))
        if first:
            # the best single change from the start, a row replacing the best so far
            # only when it gains more than the tie tolerance over it
            for q in np.flatnonzero(ok):
                if vals[q] > best_single[0] + tie:
                    s1 = start.copy()
                    s1[rows.camera[q]] = q - rows.offset[rows.camera[q]]
                    best_single = (vals[q], costs[q], s1)
            first = False
        i = int(rows.camera[r])
        sel[i] = r - rows.offset[i]
        cur_obj, cur_cost = float(vals[r]), float(costs[r])
    if best_single[0] > cur_obj + tie:
        sel = best_single[2].copy()
    return improve(pre, sel, deadline=deadline, rows=rows)


def improve(pre: Presolved, local, deadline=None, *, rows: _Rows | None = None) -> np.ndarray:
    """The local search: single-camera swaps (the best one each time, within the
    budget; ties to the first camera and candidate) until none gains more than the
    tie tolerance, at most ``4 N_C K`` of them, or ``deadline``.

    Examples
    --------
    >>> from solvers.presolve import presolve
    >>> from solvers.testing import random_instance
    >>> pre = presolve(random_instance(4, 5, 40, seed=3))
    >>> cheapest = [int(np.argmin(c)) for c in pre.cost]
    >>> def value(s):
    ...     return float(pre.values(sum(pre.a[i][s[i]] for i in range(4))) @ pre.weights)
    >>> value(improve(pre, cheapest)) >= value(cheapest)
    True
    """
    sel = np.array(local, dtype=np.int64)
    if pre.n_points == 0:
        return sel
    rows = _Rows(pre) if rows is None else rows
    budget = pre.budget_limit
    tie = pre.tie_tol
    cur_obj = rows.value(sel)
    for _ in range(4 * pre.n_cameras * max(len(c) for c in pre.cost)):
        if deadline is not None and deadline.expired():
            break
        vals, costs = rows.moves(sel)
        ok = (costs <= budget) & (vals > cur_obj + tie)
        if not ok.any():
            break
        r = int(np.argmax(np.where(ok, vals, -np.inf)))
        i = int(rows.camera[r])
        sel[i] = r - rows.offset[i]
        cur_obj = float(vals[r])
    return sel


class GreedySolver(Solver):
    """The paper's G: cost-effective single changes from all-stay.

    Parameters
    ----------
    reduce : {"light", "full", "none"}
        Point reduction before the search (``"light"``: drop points no selection
        covers and fold points every selection covers into a constant; ``"full"``
        also merges identical columns, which costs more than it saves here).

    Notes
    -----
    Approximate: no bound is given. With ``soft`` semantics the objective is
    submodular and greedy compared with the best single change has a constant-factor
    guarantee; with ``binary`` semantics it has none.

    Examples
    --------
    >>> from solvers.testing import random_instance
    >>> sol = GreedySolver().solve(random_instance(4, 5, 40, seed=0))
    >>> sol.status.value
    'feasible'
    """

    name = "greedy"
    exact = False
    provides_bound = False

    def __init__(self, reduce: str = "light"):
        presolve_reductions(reduce)
        self.reduce = reduce

    @property
    def reductions(self):
        return presolve_reductions(self.reduce)

    def solve_presolved(self, pre: Presolved, deadline: Deadline, seed):
        st = CoverageState(pre, start_selection(pre.instance))
        sel, info = greedy_selection(pre.instance, state=st, deadline=deadline)
        status = SolveStatus.TIME_LIMIT if deadline.expired() else SolveStatus.FEASIBLE
        return sel, status, None, info

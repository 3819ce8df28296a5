"""Settling what a MILP back-end cannot tell apart: coverage sums a hair from the
threshold.

A MILP back-end accepts a row within its own feasibility tolerance (HiGHS: 1e-7), so
a point whose coverage sum lies just below the threshold may count as covered in its
model, and a sum that rounds to either side of the threshold may land on the wrong
side. Its bound then still holds for the model, but its selection can fall short of
the optimum, and (where rounding decided) its bound can fall below it. Such a point
is *tied*: some selection puts its sum in
``[THRESHOLD - BACKEND_SUM_TOL, THRESHOLD + SUM_ROUND_TOL)``
(:mod:`coverage_opt.tolerance`).

:func:`settle` finds the tied points of a binary instance small enough to enumerate
(:data:`SETTLE_ELEMS`) and, when there are any, replaces the back-end's answer by the
optimum over every selection, each scored exactly as
:func:`~coverage_opt.model.evaluate` scores it (the cameras summed in its order), so
the status is ``optimal`` and the bound is the optimum itself. Larger instances and
instances with no tied point keep the back-end's answer. The chain of
:class:`solvers.base.Solver` calls it for the solvers that declare ``settles``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coverage_opt import tolerance
from coverage_opt.model import Instance, SolveStatus

__all__ = ["SETTLE_ELEMS", "tied_points", "settle"]

#: Selections times points of the largest instance settled by enumeration.
SETTLE_ELEMS = 4_000_000


def _sums(instance: Instance) -> np.ndarray:
    """Coverage sums of every selection ``(n_selections, N_P)``, the first camera
    varying slowest, each summed camera by camera from the first as ``evaluate``
    sums them."""
    a = instance.coverage
    sums = a[0]
    for i in range(1, instance.n_cameras):
        sums = (sums[:, None, :] + a[i][None, :, :]).reshape(-1, a.shape[2])
    return np.asarray(sums)


def _small(instance: Instance) -> bool:
    return instance.n_selections * max(1, instance.n_points) <= SETTLE_ELEMS


def tied_points(instance: Instance) -> np.ndarray | None:
    """The points some selection puts a hair from the threshold (binary semantics).

    Parameters
    ----------
    instance : Instance
        A binary instance.

    Returns
    -------
    ndarray of bool (N_P,) or None
        Whether each point is tied (module docstring); None for an instance too
        large to enumerate (:data:`SETTLE_ELEMS`).

    Examples
    --------
    >>> import numpy as np
    >>> a = np.array([[[1.0, 1.0]], [[1.0 - 1e-8, 1.0]]])   # 2 cameras, 1 candidate, 2 points
    >>> tied_points(Instance(a, np.ones(2), np.zeros((2, 1)))).tolist()
    [True, False]
    """
    if not _small(instance):
        return None
    return _tied(_sums(instance))


def _tied(s: np.ndarray) -> np.ndarray:
    """Points whose sum in some row of ``s`` lies a hair from the threshold."""
    lo = tolerance.THRESHOLD - tolerance.BACKEND_SUM_TOL
    hi = tolerance.THRESHOLD + tolerance.SUM_ROUND_TOL
    return np.asarray(((s >= lo) & (s < hi)).any(axis=0))


def _best(instance: Instance, sums: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The optimum over every selection by the paper's B (the highest objective, ties
    within the tie tolerance to the lowest cost, then the first), or None when no
    selection keeps the budget and the conflicts (``sums``: :func:`_sums`)."""
    shape = (instance.n_candidates,) * instance.n_cameras
    covered = tolerance.covered(sums)
    obj = covered @ instance.weights
    idx = np.indices(shape).reshape(instance.n_cameras, -1)            # (N_C, n_sel)
    cost = instance.motion_cost[np.arange(instance.n_cameras)[:, None], idx].sum(axis=0)
    ok = cost <= tolerance.budget_limit(instance)
    if instance.conflicts is not None:
        for i, k, i2, k2 in instance.conflicts:
            ok &= ~((idx[i] == k) & (idx[i2] == k2))
    if not ok.any():
        return None
    obj = np.where(ok, obj, -np.inf)
    top = float(obj.max())
    near = obj >= top - tolerance.tie_tol(instance)
    t = int(np.argmin(np.where(near, cost, np.inf)))
    return idx[:, t].astype(np.int64), float(obj[t])


def settle(instance: Instance, selection: Any, status: SolveStatus, bound: float | None,
           stats: dict[str, Any]) -> tuple[Any, SolveStatus, float | None, dict[str, Any]]:
    """A back-end's answer, or the enumerated optimum where the instance has tied
    points (module docstring).

    Parameters
    ----------
    instance : Instance
        The original instance.
    selection : array_like of int or None
        The back-end's selection (original candidate indices).
    status : SolveStatus
        Its status.
    bound : float or None
        Its bound.
    stats : dict
        Its figures (a copy comes back, with ``settled``, ``tied_points`` and the
        back-end's ``backend_status`` and ``backend_bound`` when settled).

    Returns
    -------
    tuple
        ``(selection, status, bound, stats)``.
    """
    stats = dict(stats)
    if instance.semantics != "binary" or not instance.n_points:
        return selection, status, bound, stats
    if not _small(instance):
        return selection, status, bound, stats
    sums = _sums(instance)          # every selection's sums, once for both steps
    tied = _tied(sums)
    if not tied.any():
        return selection, status, bound, stats
    best = _best(instance, sums)
    if best is None:
        return selection, status, bound, stats
    stats.pop("stopped_by", None)        # the enumeration ran to the end
    stats.update(settled="enumeration", tied_points=int(tied.sum()),
                 backend_status=SolveStatus(status).value, backend_bound=bound)
    return best[0], SolveStatus.OPTIMAL, best[1], stats

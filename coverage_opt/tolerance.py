"""The one tolerance policy of coverage-opt.

Every floating-point comparison that decides a coverage threshold, whether a budget
holds, whether two objectives tie, a solve's status or whether a bound is valid goes
through the constants and functions here; `evaluate`, the presolve, every solver and
the shared solver contract use them, so they all decide alike.

- **Coverage threshold** (binary semantics): a point counts when the selected
  cameras' values sum to at least ``2 - COVERAGE_TOL``. Coverage values lie in
  [0, 1] whatever the units of the instance, so this tolerance is absolute.
- **Budget**: a selection keeps the budget when its motion cost is at most
  ``budget + cost_tol(instance)``, ``COST_RTOL`` times the instance's cost scale
  (the larger of the budget and the dearest selection's cost). Multiplying every
  cost and the budget by a factor multiplies the tolerance by it.
- **Objective ties**: two objectives closer than ``tie_tol(instance)``,
  ``TIE_RTOL`` times the objective scale (the sum of the weights, the most any
  selection can score), are equal; solvers then prefer the lower motion cost. This
  is just above the round-off of summing the weights in different orders.
- **Geometry**: positions (mm) and angles (rad) are compared with the absolute
  ``GEOMETRY_ATOL``: a camera within it of the x, y bound is inside, a coordinate
  within it of 0 is 0, a normal whose z component is within it of 0 is horizontal.
  A stored normal counts as a unit vector when its length is within
  ``UNIT_NORM_TOL`` of 1; a vector shorter than ``ZERO_LENGTH`` has no direction;
  unit vectors whose cross product is shorter than ``PARALLEL_TOL`` are parallel.
- **Status and bounds**: a solve is ``optimal`` only when its verified objective is
  within ``opt_tol(instance)`` (``OPT_RTOL`` times the objective scale) of a proven
  bound; a bound below the verified objective by more than that is a solver defect
  (status ``error``). Back-ends with floating-point tolerances of their own (HiGHS,
  Clarabel) work on objectives divided by the objective scale, their answers are
  verified against the true data, and their bounds are widened by
  ``BACKEND_RTOL`` times the objective scale (on weights spread over 24 decades
  HiGHS's dual bound was seen up to 6e-7 of the scale below the true optimum: its
  integrality and feasibility tolerances are 1e-6 and 1e-7, and tighter ones made
  it report wrong optima). The exact combinatorial solvers (``bnb``,
  ``exhaustive``) prune only on ties, so they are exact to ``TIE_RTOL``.

Because the objective tolerances are relative to the sum of the weights, multiplying
every weight by any positive factor gives the same decisions (up to the round-off of
the multiplication). Weights whose sum overflows are refused when the instance is
built.

Examples
--------
>>> import numpy as np
>>> from coverage_opt.model import Instance
>>> inst = Instance(np.ones((2, 1, 3)), [1e-6, 2e-6, 1e-6], np.zeros((2, 1)))
>>> objective_scale(inst)
4e-06
>>> tie_tol(inst) == TIE_RTOL * 4e-06
True
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["COVERAGE_TOL", "COST_RTOL", "TIE_RTOL", "OPT_RTOL", "BACKEND_RTOL", "THRESHOLD",
           "ONE_HOT_TOL", "BACKEND_SUM_TOL", "SUM_ROUND_TOL", "CLARABEL_TOL", "CLARABEL_KKT_TOL", "objective_scale", "cost_scale", "cost_tol", "tie_tol", "opt_tol",
           "budget_limit", "covered", "backend_slack"]

#: Binary semantics: a point counts when its coverage sum is >= ``2 - COVERAGE_TOL``.
COVERAGE_TOL = 1e-9
#: The coverage sum at which a point counts (binary semantics).
THRESHOLD = 2.0 - COVERAGE_TOL
#: Budget tolerance, relative to the instance's cost scale.
COST_RTOL = 1e-9
#: Objective ties, relative to the objective scale (the sum of the weights).
TIE_RTOL = 1e-12
#: A MILP back-end may count a coverage sum this far below the threshold as reaching
#: it (HiGHS's feasibility tolerance is 1e-7 on rows of about unit scale); a point
#: some selection puts there is settled exactly (:mod:`solvers.core.settle`).
BACKEND_SUM_TOL = 1e-6
#: Coverage sums this close above the threshold may round to either side of it,
#: depending on the order of the additions.
SUM_ROUND_TOL = 1e-12
#: Optimality and bound checks, relative to the objective scale.
OPT_RTOL = 1e-6
#: Widening of the bounds of back-ends with tolerances of their own (HiGHS,
#: Clarabel), relative to the objective scale.
BACKEND_RTOL = 0.5 * OPT_RTOL
#: A MILP back-end's candidate values count as a one-hot choice when each camera's
#: sum is within this of 1 (looser than HiGHS's integrality tolerance, 1e-6; the
#: selection is verified on the real data anyway).
ONE_HOT_TOL = 1e-4
#: Accuracy asked of Clarabel's interior point (gap and feasibility; KKT ratio), tighter
#: than its defaults; its bound is widened by :func:`backend_slack` like HiGHS's.
CLARABEL_TOL, CLARABEL_KKT_TOL = 1e-10, 1e-8


class SizedInstance(Protocol):
    """What the policy reads of an instance (:class:`coverage_opt.model.Instance` has
    it; this module sits below the model and does not import it)."""

    @property
    def weights(self) -> Any: ...  # numpydoc ignore=GL08

    @property
    def motion_cost(self) -> Any: ...  # numpydoc ignore=GL08

    @property
    def budget(self) -> float | None: ...  # numpydoc ignore=GL08


def objective_scale(instance: SizedInstance) -> float:
    """The sum of the weights: no selection scores more.

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    return float(np.sum(instance.weights))


def cost_scale(instance: SizedInstance) -> float:
    """The larger of the budget and the dearest selection's motion cost.

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    m = np.asarray(instance.motion_cost, dtype=float)
    dearest = float(m.max(axis=1).sum()) if m.size else 0.0
    return max(dearest, 0.0 if instance.budget is None else float(instance.budget))


def cost_tol(instance: SizedInstance) -> float:
    """Budget tolerance of ``instance`` (0 for an instance whose costs are all 0).

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    return COST_RTOL * cost_scale(instance)


def budget_limit(instance: SizedInstance) -> float:
    """The largest motion cost that keeps the budget (``inf`` without a budget).

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    if instance.budget is None:
        return float("inf")
    return float(instance.budget) + cost_tol(instance)


def tie_tol(instance: SizedInstance) -> float:
    """Objectives closer than this are equal.

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    return TIE_RTOL * objective_scale(instance)


def opt_tol(instance: SizedInstance) -> float:
    """Largest shortfall of a verified objective below a bound for ``optimal``.

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    return OPT_RTOL * objective_scale(instance)


def backend_slack(instance: SizedInstance) -> float:
    """How far the bound of a back-end with tolerances of its own is widened.

    Parameters
    ----------
    instance : Instance
        Any object with the instance's ``weights``, ``motion_cost`` and ``budget``.

    Returns
    -------
    float
    """
    return BACKEND_RTOL * objective_scale(instance)


def covered(sums: ArrayLike) -> np.ndarray:
    """Binary semantics: whether coverage sums reach the threshold.

    Parameters
    ----------
    sums : array_like
        Coverage sums of points.

    Returns
    -------
    numpy.ndarray of bool
        Same shape: ``sums >= THRESHOLD``.
    """
    return np.asarray(sums) >= THRESHOLD


def gain_tol(value: float) -> float:
    """What a local move must gain over ``value`` to count as an improvement.

    ``TIE_RTOL`` relative to the value itself (at least 1): used where no instance
    is at hand (the goal iterations, the grid moves, the conflict repairs).

    Parameters
    ----------
    value : float
        The objective to improve on.

    Returns
    -------
    float
    """
    return TIE_RTOL * max(1.0, abs(float(value)))


def relative_slack(limit: float) -> float:
    """The slack ``COST_RTOL * max(1, |limit|)`` added to a cost limit where a larger
    limit can only weaken a derived constraint (the MILP's budget cuts).

    Parameters
    ----------
    limit : float
        The cost limit.

    Returns
    -------
    float
    """
    return COST_RTOL * max(1.0, abs(float(limit)))


# -- geometry and files -------------------------------------------------------------

__all__ += ["GEOMETRY_ATOL", "UNIT_NORM_TOL", "ZERO_LENGTH", "PARALLEL_TOL", "POSE_FILE_ATOL",
            "gain_tol", "relative_slack", "ROUND_DOWN_RTOL", "HIGHS_ABS_GAP_CLOSED",
            "HIGHS_ABS_GAP", "HIGHS_GAP_ZERO", "KERNEL_RTOL", "KERNEL_ATOL"]

#: Absolute tolerance of positions (mm) and angles (rad).
GEOMETRY_ATOL = 1e-9
#: How far the length of a unit vector (a normal) may be from 1.
UNIT_NORM_TOL = 1e-6
#: Vectors shorter than this have no direction.
ZERO_LENGTH = 1e-12
#: Two unit vectors whose cross product is shorter than this are parallel.
PARALLEL_TOL = 1e-6
#: How far the position and rotation written beside a pose in a pose file may be
#: from the ones the pose gives (they are rounded when written).
POSE_FILE_ATOL = 1e-6

# -- back-ends and derived coefficients ----------------------------------------------

#: Integer coefficients derived by division are rounded down after shrinking them by
#: this (a smaller coefficient keeps a cut valid whatever the round-off).
ROUND_DOWN_RTOL = 1e-12
#: HiGHS's absolute MIP gap on the scaled objective (the sum of the weights is 1) when
#: the gap is to be closed, and otherwise.
HIGHS_ABS_GAP_CLOSED, HIGHS_ABS_GAP = 1e-10, 1e-6
#: A relative MIP gap HiGHS reports below this counts as closed.
HIGHS_GAP_ZERO = 1e-9
#: How far the incremental scorers of the interpolation may be from the coverage
#: kernel (they sum in another order): relative, and absolute near 0.
KERNEL_RTOL, KERNEL_ATOL = 1e-9, 1e-12

"""The solver protocol shared by every back-end.

A solver is a class with a ``name``, capability flags, :meth:`Solver.available`
(which must not import heavy back-ends), the presolve reductions it wants and one
back-end method, :meth:`Solver.solve_presolved`; :meth:`Solver.solve` is the chain
around it, the same for every solver. :func:`finish` builds
:class:`~coverage_opt.model.Solution` objects whose objective and cost come from the
independent :func:`~coverage_opt.model.evaluate`.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from coverage_opt import tolerance
from coverage_opt.errors import InvalidParameterError, UnsupportedInstanceError
from coverage_opt.model import Instance, Solution, SolveStatus, evaluate
from solvers.core.deadline import Deadline, check_time_limit, check_work_limit
from solvers.core.presolve import Presolved, presolve_for
from solvers.core.settle import settle

__all__ = ["Solver", "finish", "infeasible_solution", "module_available"]

def module_available(*modules: str) -> tuple[bool, str]:
    """Whether every module can be imported, without importing it.

    Parameters
    ----------
    *modules : str
        Names of the modules a back-end needs (``"highspy"``, ``"ortools"``, ...).

    Returns
    -------
    tuple of (bool, str)
        ``(True, "")``, or ``(False, why)`` naming the first module that is missing.
    """
    for mod in modules:
        if importlib.util.find_spec(mod) is None:
            return False, f"needs the Python package {mod!r} (not installed)"
    return True, ""


class Solver:
    """Base class of coverage solvers: the solving chain.

    :meth:`solve` runs, in this order and all under one :class:`Deadline` (presolve
    included): the checks of the arguments and of the instance against the solver's
    capabilities (:attr:`semantics`, :attr:`supports_conflicts`, then
    :meth:`check_instance`); the answer ``infeasible`` when no selection keeps the
    budget; the presolve of :mod:`solvers.core.presolve` with the reductions the solver
    declares in :attr:`reductions`; the back-end, :meth:`solve_presolved`, on the
    :class:`~solvers.core.presolve.Presolved` result; the map of its selection back to the
    original candidate indices; and :func:`finish`, which verifies the selection with
    :func:`~coverage_opt.model.evaluate` and applies the status rules.

    A new solver sets :attr:`name` and its capability flags, implements
    :meth:`solve_presolved`, and is registered by one entry point in the group
    ``coverage_opt.solvers`` (see :mod:`solvers.registry`).

    Examples
    --------
    >>> import numpy as np
    >>> from solvers.core.presolve import FULL
    >>> class Cheapest(Solver):
    ...     name = "cheapest"
    ...     reductions = FULL
    ...     def solve_presolved(self, pre, deadline, seed):
    ...         return [int(np.argmin(c)) for c in pre.cost], "feasible", None, {}
    >>> from solvers.testing import random_instance
    >>> Cheapest().solve(random_instance(3, 4, 20, seed=1)).status.value
    'feasible'
    """

    name: ClassVar[str] = ""
    exact: ClassVar[bool] = False
    provides_bound: ClassVar[bool] = False
    #: Largest number of selections ``N_K ** N_C`` the solver accepts (None: no limit;
    #: a solver may set its own per instance).
    max_selections: int | None = None
    #: Semantics the solver supports.
    semantics: ClassVar[tuple[str, ...]] = ("binary", "soft")
    #: Whether the solver honours ``Instance.conflicts`` (others refuse such instances).
    supports_conflicts: ClassVar[bool] = False
    #: Reductions of :func:`solvers.core.presolve.presolve` run before the back-end, a
    #: subset of :data:`solvers.core.presolve.REDUCTIONS` (``FULL``: all of them). Empty:
    #: the back-end sees the instance as it is, through the identity map. A solver
    #: whose reductions depend on its options makes this a property.
    reductions: ClassVar[frozenset[str]] = frozenset()
    #: The unit of the solver's ``work_limit`` (``"nodes"``, ``"deterministic
    #: seconds"``), or None for a solver that takes none: a search stopped by its
    #: work limit gives the same answer on any machine and load.
    work_unit: ClassVar[str | None] = None
    #: Whether the back-end's rows carry tolerances of their own (a MILP back-end):
    #: then a small binary instance with coverage sums a hair from the threshold is
    #: settled exactly by enumeration after it (:mod:`solvers.core.settle`).
    settles: ClassVar[bool] = False

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """``(True, "")`` or ``(False, why)``; never imports a heavy back-end.

        Returns
        -------
        tuple of (bool, str)
            Whether the solver can run here, and why not.
        """
        return True, ""

    def get_params(self) -> dict[str, Any]:
        """The solver's options: its public instance attributes, by name.

        Returns
        -------
        dict
            Attribute name to value, for every attribute without a leading
            underscore (what :meth:`__repr__` shows).
        """
        return {k: v for k, v in vars(self).items() if not k.startswith("_")}

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"

    def solve(self, instance: Instance, *, time_limit: float | None = None,
              seed: int | np.random.Generator | None = None,
              work_limit: int | None = None) -> Solution:
        """Solve ``instance`` and return a :class:`~coverage_opt.model.Solution`.

        Parameters
        ----------
        instance : Instance
            The instance to solve (left unchanged).
        time_limit : float, optional
            Seconds for the whole chain (presolve included); on expiry the best
            selection found is returned with status ``time_limit`` (or no selection,
            if none was found).
        seed : int or numpy.random.Generator, optional
            For solvers that use randomness; the same seed gives the same answer.
        work_limit : int, optional
            The work the search may do, in the solver's :attr:`work_unit`; past it
            the best selection comes back with status ``time_limit`` and
            ``stats["stopped_by"] == "work"``, the same on any machine and load. The
            time limit stays a guard (``stopped_by == "time"`` when it ended the
            search). Refused by a solver without a work unit.

        Returns
        -------
        Solution
            The verified answer (:func:`finish`), or status ``infeasible`` when no
            selection keeps the budget.
        """
        if not isinstance(instance, Instance):
            raise InvalidParameterError(
                f"solve() needs an Instance, got {type(instance).__name__}"
            )
        tl = check_time_limit(time_limit)
        wl = check_work_limit(work_limit)
        if wl is not None and self.work_unit is None:
            raise InvalidParameterError(
                f"solver {self.name!r} takes no work limit (bnb, milp-highs and cpsat do)")
        if instance.semantics not in self.semantics:
            raise InvalidParameterError(
                f"solver {self.name!r} supports semantics {self.semantics}, "
                f"not {instance.semantics!r}"
            )
        if instance.has_conflicts and not self.supports_conflicts:
            raise UnsupportedInstanceError(
                f"solver {self.name!r} does not handle pairwise conflicts; use one of the "
                "exact solvers that do (bnb, milp-highs, cpsat, exhaustive)")
        deadline = Deadline(tl, wl)
        if not instance.is_feasible:
            return infeasible_solution(self.name, instance, deadline.elapsed())
        self.check_instance(instance)
        pre = presolve_for(instance, self.reductions, deadline=deadline)
        sel, status, bound, stats = self.solve_presolved(pre, deadline, seed)
        sel = None if sel is None else pre.to_original(sel)
        stats = dict(stats or {})
        if self.settles:
            sel, status, bound, stats = settle(instance, sel, SolveStatus(status), bound,
                                               stats)
        if SolveStatus(status) == SolveStatus.TIME_LIMIT:
            stats.setdefault("stopped_by", "time")
        return finish(self.name, instance, sel, status, bound, deadline.elapsed(),
                      {**pre.stats, **(stats or {})})

    def check_instance(self, instance: Instance) -> None:
        """Refuse, with a :class:`~coverage_opt.errors.CoverageOptError`, a feasible
        instance the back-end cannot take (too large, say); by default none.

        Parameters
        ----------
        instance : Instance
            The instance :meth:`solve` was given, already known to be feasible.
        """

    def solve_presolved(  # pragma: no cover
        self, pre: Presolved, deadline: Deadline, seed: int | np.random.Generator | None,
    ) -> tuple[Sequence[int] | np.ndarray | None, SolveStatus | str, float | None,
               dict[str, Any] | None]:
        """The back-end: solve the reduced instance ``pre``.

        Parameters
        ----------
        pre : solvers.core.presolve.Presolved
            The instance after the declared :attr:`reductions` (``pre.instance`` is
            the original one).
        deadline : Deadline
            What is left of the time limit; the back-end stops by it.
        seed : int or numpy.random.Generator or None
            The ``seed`` given to :meth:`solve`, for back-ends that use randomness.

        Returns
        -------
        selection : sequence of int or None
            Positions in ``pre.candidates`` (one per camera), or None when none was
            found; the chain maps it back and verifies it.
        status : SolveStatus or str
            What the back-end claims (:func:`finish` may lower it).
        bound : float or None
            An upper bound on the optimum of the original instance.
        stats : dict or None
            Back-end figures, merged over the presolve's ``pre.stats``.
        """
        raise NotImplementedError(f"solver {self.name!r} has no back-end")


def infeasible_solution(name: str, instance: Instance, wall_time: float) -> Solution:
    """The answer to an instance whose cheapest selection breaks the budget.

    Parameters
    ----------
    name : str
        The solver's name.
    instance : Instance
        The infeasible instance.
    wall_time : float
        Seconds spent so far.

    Returns
    -------
    Solution
        Status ``infeasible``, no selection, and the reason in ``stats["reason"]``.
    """
    return Solution(
        solver=name, status=SolveStatus.INFEASIBLE, selection=None, objective=None, bound=None,
        motion_cost=None, wall_time_s=wall_time,
        stats={"reason": f"cheapest selection costs {instance.min_motion_cost:.6g} "
                         f"> budget {instance.budget:.6g}"},
    )


def finish(name: str, instance: Instance, selection: ArrayLike | None,
           status: SolveStatus | str, bound: float | None, wall_time: float,
           stats: dict[str, Any] | None = None) -> Solution:
    """Build a Solution whose objective and cost come from :func:`evaluate`.

    The status rules (:mod:`coverage_opt.tolerance`): a bound below the verified
    objective by more than :func:`~coverage_opt.tolerance.opt_tol` turns the status
    into ``error`` with the reason in ``stats["reason"]`` (the bound is kept as
    reported, never lifted); ``optimal`` with a bound that the verified objective
    misses by more than that tolerance becomes ``feasible``.

    Parameters
    ----------
    name : str
        The solver's name.
    instance : Instance
        The original instance.
    selection : array_like of int or None
        Original candidate indices (one per camera), or None when none was found.
    status : SolveStatus or str
        The status the back-end claims.
    bound : float or None
        The back-end's upper bound on the optimum (``inf`` is dropped).
    wall_time : float
        Seconds of the whole solve.
    stats : dict, optional
        Back-end figures (copied, never modified).

    Returns
    -------
    Solution
        With the verified objective and motion cost, and the status after the rules.

    Raises
    ------
    RuntimeError
        When the selection breaks the budget or a conflict (a solver defect).
    """
    stats = dict(stats or {})
    status = SolveStatus(status)
    if selection is None:
        return Solution(name, status, None, None, bound, None, wall_time, stats)
    ev = evaluate(instance, selection)
    if ev.conflicts:
        raise RuntimeError(f"solver {name!r} returned a selection that breaks "
                           f"{ev.conflicts} conflict(s)")
    if not ev.feasible:
        # A solver must never hand back a selection that breaks the budget.
        raise RuntimeError(
            f"solver {name!r} returned a selection that breaks the budget "
            f"({ev.motion_cost:.6g} > {instance.budget:.6g})"
        )
    if bound is not None:
        bound = float(bound)
        # a bound below the verified objective is never lifted or hidden: beyond the
        # tolerance it is a solver defect, reported as such
        tol = tolerance.opt_tol(instance)
        if bound == np.inf:
            bound = None
        elif not ev.objective - bound <= tol:   # NaN included
            stats["reason"] = (
                f"solver {name!r} reported bound {bound!r} below its verified objective "
                f"{ev.objective!r} (by {ev.objective - bound:.3g}, tolerance {tol:.3g})")
            status = SolveStatus.ERROR
        elif status == SolveStatus.OPTIMAL and ev.objective < bound - tol:
            # the status rule: optimal only when the verified objective meets the bound
            stats["reason"] = (f"verified objective {ev.objective!r} is below the bound "
                               f"{bound!r} by more than {tol:.3g}")
            status = SolveStatus.FEASIBLE
    return Solution(name, status, np.asarray(selection, dtype=np.int64), ev.objective, bound,
                    ev.motion_cost, wall_time, stats)

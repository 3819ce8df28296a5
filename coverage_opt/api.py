"""One-stop functions for the common path: build or load an instance, solve it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.model import Instance, Solution

if TYPE_CHECKING:
    from solvers.base import Solver

__all__ = ["solve"]


def solve(instance: Instance, solver: str | Solver = "bnb", *,
          time_limit: float | None = None, seed: int | np.random.Generator | None = None,
          work_limit: int | None = None, **options: Any) -> Solution:
    """Solve ``instance`` with a solver given by name or as an object.

    Parameters
    ----------
    instance : Instance
        The instance to solve.
    solver : str or Solver
        A registry name (``coverage-opt solvers`` lists them; default ``"bnb"``, the
        fastest exact solver) or a :class:`~solvers.base.Solver` object.
    time_limit : float, optional
        Seconds for the whole solve (presolve, back-end, verification); None: no limit.
    seed : int or numpy.random.Generator, optional
        Seeds the solver's random choices (for solvers that make any).
    work_limit : int, optional
        The work the search may do, in the solver's unit (``bnb`` and ``milp-highs``:
        nodes; ``cpsat``: deterministic seconds): a search stopped by it gives the
        same answer on any machine and load, and says so in
        ``stats["stopped_by"] == "work"``; ``time_limit`` then stays a guard.
    **options
        Passed to the solver's constructor; only with a name (an object is already
        built).

    Returns
    -------
    Solution
        The selection the solver found, its objective, status, bound and gap.

    Raises
    ------
    InvalidParameterError
        For options given with a solver object, or a solver that is neither.
    UnknownNameError
        For a name no solver is registered under.

    Examples
    --------
    >>> import coverage_opt
    >>> scene = coverage_opt.make_scene(frames=1, points=300)
    >>> inst = coverage_opt.build_instance(scene, 0, coverage_opt.initial_poses())
    >>> sol = coverage_opt.solve(inst)
    >>> sol.status.value
    'optimal'
    >>> abs(coverage_opt.evaluate(inst, sol.selection).objective - sol.objective) < 1e-9
    True
    >>> coverage_opt.solve(inst, coverage_opt.make_solver("greedy")).status.value
    'feasible'
    """
    from solvers.base import Solver
    from solvers.registry import make_solver

    if isinstance(solver, Solver):
        if options:
            raise InvalidParameterError(
                f"solver options {sorted(options)} go with a solver name; the solver object "
                f"{solver.name!r} is already built")
        slv = solver
    elif isinstance(solver, str):
        slv = make_solver(solver, **options)
    else:
        raise InvalidParameterError(
            f"solver must be a registered name or a Solver object, got {solver!r}")
    return slv.solve(instance, time_limit=time_limit, seed=seed, work_limit=work_limit)

"""Solvers of the coverage problem, found through the ``coverage_opt.solvers`` group.

>>> from solvers import make_solver
>>> make_solver("exhaustive").name
'exhaustive'
"""

from solvers.base import Solver
from solvers.registry import get_solver_class, make_solver, solver_info, solver_names

__all__ = ["Solver", "get_solver_class", "make_solver", "solver_info", "solver_names"]

"""Solver registry over the entry-point group ``coverage_opt.solvers``.

Built-in solvers are registered through the same entry points as third-party
plugins (see ``pyproject.toml``), so the plugin path is always exercised. Classes
load lazily: listing names imports nothing.
"""

from __future__ import annotations

from functools import cache
from importlib.metadata import EntryPoint, entry_points

from coverage_opt.errors import CoverageOptError, SolverUnavailableError, UnknownNameError

__all__ = ["GROUP", "solver_names", "get_solver_class", "make_solver", "solver_info",
           "DuplicateNameError", "load_group", "load_class"]

GROUP = "coverage_opt.solvers"


class DuplicateNameError(CoverageOptError, RuntimeError):
    """Two distributions register the same name in one entry-point group."""


@cache
def load_group(group: str) -> dict[str, EntryPoint]:
    """Entry points of ``group`` by name; refuses a duplicate name."""
    found: dict[str, EntryPoint] = {}
    for ep in entry_points(group=group):
        if ep.name in found and found[ep.name].value != ep.value:
            raise DuplicateNameError(
                f"two plugins register {ep.name!r} in {group}: {found[ep.name].value} "
                f"and {ep.value}"
            )
        found[ep.name] = ep
    return found


def load_class(group: str, name: str, what: str, plural: str):
    """Load the class registered as ``name`` in ``group``; ``what`` names it in errors.

    Shared by the solver and interpolator registries.
    """
    eps = load_group(group)
    if name not in eps:
        raise UnknownNameError(
            f"unknown {what} {name!r}; known {plural}: {', '.join(sorted(eps))}"
        )
    try:
        cls = eps[name].load()
    except ImportError as exc:
        raise SolverUnavailableError(f"{what} {name!r} is unavailable: {exc}") from exc
    if getattr(cls, "name", None) != name:
        raise CoverageOptError(
            f"entry point {name!r} loads {cls!r}, whose name is {getattr(cls, 'name', None)!r}"
        )
    return cls


def solver_names() -> list[str]:
    """Names of all registered solvers, sorted."""
    return sorted(load_group(GROUP))


def get_solver_class(name: str):
    """The solver class registered as ``name``.

    Raises
    ------
    UnknownNameError
        No solver has that name.
    SolverUnavailableError
        The module cannot be imported (a missing optional back-end).
    """
    return load_class(GROUP, name, "solver", "solvers")


def make_solver(name: str, **options):
    """Instantiate the solver ``name`` with keyword options, checking availability."""
    cls = get_solver_class(name)
    ok, why = cls.available()
    if not ok:
        raise SolverUnavailableError(f"solver {name!r} is unavailable: {why}")
    return cls(**options)


def solver_info() -> list[dict]:
    """One row per registered solver: name, exact, bound, available and why not."""
    rows = []
    for name in solver_names():
        try:
            cls = get_solver_class(name)
            ok, why = cls.available()
            rows.append({"name": name, "exact": bool(cls.exact),
                         "provides_bound": bool(cls.provides_bound),
                         "available": bool(ok), "why": why})
        except CoverageOptError as exc:
            rows.append({"name": name, "exact": None, "provides_bound": None,
                         "available": False, "why": str(exc)})
    return rows

"""Every registered solver passes the shared contract (check_solver)."""

import pytest

from solvers.registry import get_solver_class, solver_names
from solvers.testing import check_solver


@pytest.mark.parametrize("name", solver_names())
def test_registered_solver_keeps_the_contract(name):
    cls = get_solver_class(name)
    ok, why = cls.available()
    if not ok:
        pytest.skip(f"{name} needs an optional back-end here: {why}")
    check_solver(cls)


def test_registry_refuses_duplicate_names(monkeypatch):
    from importlib.metadata import EntryPoint

    from solvers import registry

    eps = [EntryPoint("x", "solvers.exhaustive:ExhaustiveSolver", registry.GROUP),
           EntryPoint("x", "other.module:Other", registry.GROUP)]
    monkeypatch.setattr(registry, "entry_points", lambda group: eps)
    registry.load_group.cache_clear()
    try:
        with pytest.raises(registry.DuplicateNameError, match="two plugins"):
            registry.load_group(registry.GROUP)
    finally:
        monkeypatch.undo()
        registry.load_group.cache_clear()


def test_unknown_solver_message():
    from coverage_opt.errors import UnknownNameError
    from solvers import make_solver

    with pytest.raises(UnknownNameError, match="known solvers: .*exhaustive"):
        make_solver("does-not-exist")

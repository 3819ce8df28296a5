"""The top-level API: one name per task, the same argument types everywhere."""

from __future__ import annotations

import subprocess
import sys

import pytest

import coverage_opt
from coverage_opt.errors import InvalidParameterError, UnknownNameError
from solvers.testing import random_instance

pytestmark = pytest.mark.fast


def test_every_top_level_name_resolves():
    missing = []
    for name in coverage_opt.__all__:
        try:
            getattr(coverage_opt, name)
        except AttributeError as exc:
            missing.append(f"{name}: {exc}")
    assert missing == []


def test_every_name_the_package_docstring_lists_is_a_top_level_name():
    import re

    listed = set(re.findall(r":(?:func|class):`(\w+)`", coverage_opt.__doc__))
    assert listed and listed <= set(coverage_opt.__all__), sorted(listed - set(coverage_opt.__all__))


def test_subpackages_are_attributes_after_a_plain_import():
    # a fresh interpreter: nothing imported before but the package itself
    code = ("import coverage_opt\n"
            "assert callable(coverage_opt.goal.find_goal_poses)\n"
            "assert callable(coverage_opt.sweep.solve_many)\n"
            "assert callable(coverage_opt.model.compare_selections)\n"
            "assert callable(coverage_opt.interpolation.run_interpolation)\n"
            "assert callable(coverage_opt.io.save_poses)\n"
            "assert 'goal' in dir(coverage_opt)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        coverage_opt.nothing  # noqa: B018


def test_solve_takes_a_name_or_a_solver_object():
    inst = random_instance(3, 4, 20, seed=3)
    by_name = coverage_opt.solve(inst, "exhaustive")
    by_object = coverage_opt.solve(inst, coverage_opt.make_solver("exhaustive"))
    default = coverage_opt.solve(inst)
    assert by_name.selection.tolist() == by_object.selection.tolist() \
        == default.selection.tolist()
    assert default.solver == "bnb"
    assert coverage_opt.solve(inst, "hybrid", depth=1).solver == "hybrid"
    with pytest.raises(InvalidParameterError, match="go with a solver name"):
        coverage_opt.solve(inst, coverage_opt.make_solver("greedy"), depth=1)
    with pytest.raises(InvalidParameterError, match="a registered name or a Solver"):
        coverage_opt.solve(inst, 3)
    with pytest.raises(UnknownNameError):
        coverage_opt.solve(inst, "nope")


def test_the_table1_goal_is_named_as_such():
    from problems.table1 import goal_poses

    assert (coverage_opt.table1_goal_poses() == goal_poses()).all()
    assert not hasattr(coverage_opt, "goal_poses")


def test_the_three_uses_from_the_top_level(tmp_path):
    """Solve, compare exact against approximate solvers, and export goal poses as JSON,
    with nothing but top-level names."""
    co = coverage_opt
    scene = co.make_scene(frames=3, points=300)
    inst = co.build_instance(scene, 2, co.initial_poses(scene.wall))
    sol = co.solve(inst, "bnb")
    assert sol.status == co.SolveStatus.OPTIMAL and sol.gap is not None
    table = co.compare_solvers(inst, "bnb,greedy,lp-relax")
    assert [r.solver for r in table] == ["bnb", "greedy", "lp-relax"]
    assert table["bnb"].objective == pytest.approx(sol.objective)
    assert table.best_bound is not None and "bnb" in repr(table)
    same = co.compare_solvers(inst, ["bnb", co.make_solver("greedy"), "lp-relax"])
    assert [r.selection for r in same] == [r.selection for r in table]
    goal = co.find_goal_poses(scene, 2, solver="greedy", max_iter=5)
    goal.save(tmp_path / "goal.json")
    back = co.load_goal(tmp_path / "goal.json")
    assert (back.poses == goal.poses).all() and back.objective_goal == goal.objective_goal
    run = co.interpolate(scene, "st", goal=goal)
    run.save(tmp_path / "run.json")
    assert co.load_run(tmp_path / "run.json").vr.tolist() == run.vr.tolist()

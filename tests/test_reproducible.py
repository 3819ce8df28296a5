"""Results that do not depend on the clock: work limits on the solvers and on every
stage of the global goal, checked while other processes load the CPUs."""

import subprocess
import sys

import numpy as np
import pytest

from coverage_opt import solve
from coverage_opt.errors import InvalidParameterError
from coverage_opt.goal.global_goal import GLOBAL_WORK_LIMITS, find_global_goal
from coverage_opt.goal.grid_moves import GridMoves
from problems import make_scene
from problems.global_instance import GlobalConfig, build_global_instance
from problems.table1 import initial_poses
from solvers import make_solver
from solvers.testing import random_instance

COARSE = GlobalConfig(position_step=100.0)


@pytest.fixture()
def burner():
    """Two processes that keep every core of this machine busy while the test runs."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


@pytest.fixture(scope="module")
def scene():
    return make_scene(seed=0, points=400)


def _fingerprint(sol):
    return (None if sol.selection is None else sol.selection.tolist(), sol.status.value,
            sol.objective, sol.bound, sol.stats.get("stopped_by"))


@pytest.mark.fast
@pytest.mark.parametrize("name, limit", [("bnb", 2), ("milp-highs", 5), ("cpsat", 1)])
def test_work_limit_stops_the_search_at_the_same_point_under_load(name, limit, burner):
    inst = random_instance(5, 8, 300, density=0.5, seed=11)
    if not make_solver(name).available()[0]:
        pytest.skip(f"{name} is not installed")
    one = solve(inst, name, work_limit=limit, time_limit=120)
    two = solve(inst, name, work_limit=limit, time_limit=120)
    assert _fingerprint(one) == _fingerprint(two)
    if one.status.value == "time_limit":
        assert one.stats["stopped_by"] == "work"


def test_bnb_work_limit_counts_nodes_and_a_clock_stop_says_so(scene):
    inst = build_global_instance(scene, scene.n_frames - 1, initial_poses(scene.wall), COARSE)
    sol = solve(inst, "bnb", work_limit=1)
    assert sol.status.value == "time_limit"
    assert sol.stats["stopped_by"] == "work"
    assert sol.stats["nodes"] == 2          # the node past the limit stops the search
    assert sol.bound is not None and sol.bound >= sol.objective
    # a guard that ends the search first is named as such
    guard = solve(inst, "bnb", time_limit=1e-3, work_limit=10**9)
    assert guard.status.value == "time_limit"
    assert guard.stats["stopped_by"] == "time"


def test_work_limit_is_checked_and_refused_where_there_is_none():
    inst = random_instance(3, 4, 20, seed=0)
    for bad in (0, -1, 1.5, True, "10"):
        with pytest.raises(InvalidParameterError, match="work_limit"):
            solve(inst, "bnb", work_limit=bad)
    with pytest.raises(InvalidParameterError, match="takes no work limit"):
        solve(inst, "greedy", work_limit=10)
    assert make_solver("bnb").work_unit == "nodes"
    assert make_solver("greedy").work_unit is None


def test_grid_moves_rounds_are_counted(scene):
    inst = build_global_instance(scene, scene.n_frames - 1, initial_poses(scene.wall), COARSE)
    moves = GridMoves(inst)
    start = moves.construct(np.random.default_rng(3))
    one = moves.improve(start, time_limit=None, max_rounds=1)
    assert moves.rounds == 1 and moves.stopped_by in ("rounds", "converged")
    full = moves.improve(start, time_limit=None)
    assert moves.stopped_by == "converged"
    assert moves.objective(full) >= moves.objective(one) - 1e-9
    assert moves.improve(start, time_limit=None, max_rounds=0).tolist() == start.tolist()


def _global(scene, **kw):
    args = dict(global_config=COARSE, solver="bnb", restarts=2, keep=2, refine=1, fine=1,
                seed=5, global_work_limit=3, pair_rounds=3)
    args.update(kw)
    return find_global_goal(scene, scene.n_frames - 1, **args)


def test_global_goal_is_the_same_under_load_and_records_its_limits(scene, burner):
    quiet = _global(scene, global_time_limit=600, pair_time=600)
    assert quiet.search["stages"]["reproducible"] is True
    stages = quiet.search["stages"]
    assert stages["global"]["stopped_by"] in ("work", "done")
    assert stages["global"]["work_limit"] == 3 and stages["global"]["work_unit"] == "nodes"
    assert stages["moves"] and all(s["stopped_by"] in ("rounds", "converged")
                                   for s in stages["moves"] + stages["refine"])
    assert all(s["rounds"] <= 3 for s in stages["moves"] + stages["refine"])
    # the same call with the guards as they come, on a loaded machine
    loaded = _global(scene)
    assert np.array_equal(quiet.poses, loaded.poses)
    assert quiet.objective_goal == loaded.objective_goal
    assert quiet.search["kept"] == loaded.search["kept"]
    assert loaded.search["stages"]["reproducible"] is True


def test_global_goal_work_limit_auto_and_none(scene):
    assert GLOBAL_WORK_LIMITS["nodes"] >= 1
    res = _global(scene, global_work_limit="auto", restarts=0, keep=1, refine=0, fine=0,
                  polish=False)
    assert res.search["stages"]["global"]["work_limit"] == GLOBAL_WORK_LIMITS["nodes"]
    clock = _global(scene, global_work_limit=None, global_time_limit=1e-3, restarts=0,
                    keep=1, refine=0, fine=0, polish=False)
    assert clock.search["stages"]["global"]["stopped_by"] == "time"
    assert clock.search["stages"]["reproducible"] is False
    with pytest.raises(InvalidParameterError, match="global_work_limit"):
        _global(scene, global_work_limit="many")
    with pytest.raises(InvalidParameterError, match="pair_rounds"):
        _global(scene, pair_rounds=-1)

"""Global goal poses: the grid instance, its exact stage, the polish, files, the command."""

import json

import numpy as np
import pytest

from coverage_opt.cli import main
from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.goal.dispatch import find_goal_poses
from coverage_opt.goal.global_goal import (
    best_distinct,
    find_global_goal,
    local_search_block,
    pose_objective,
    random_start_poses,
)
from coverage_opt.goal.grid_moves import GridMoves, pair_moves
from coverage_opt.interpolation.base import Steps, run_interpolation, steps_to_goal
from coverage_opt.interpolation.registry import interpolator_names, make_interpolator
from coverage_opt.io import goal_search, load_poses, poses_from_dict, poses_to_dict, read_json
from coverage_opt.model import Instance, evaluate
from problems import initial_poses, make_scene
from problems.global_instance import (
    GlobalConfig,
    build_global_instance,
    lattice_reachable,
    refined_instance,
    unit_steps,
)
from problems.scenes import save_scene
from solvers import make_solver

COARSE = GlobalConfig(position_step=100.0)


@pytest.fixture(scope="module")
def scene():
    return make_scene(seed=0, points=400)


@pytest.fixture(scope="module")
def result(scene):
    return find_global_goal(scene, scene.n_frames - 1, global_config=COARSE,
                            global_time_limit=1.0, solver="greedy")


def test_defaults_give_at_least_200_reachable_candidates(scene):
    inst = build_global_instance(scene, scene.n_frames - 1, initial_poses(scene.wall))
    assert min(inst.metadata["candidates_per_camera"]) >= 200
    assert inst.has_conflicts
    assert inst.budget == scene.n_frames - GlobalConfig().reserve
    # every candidate is reachable alone: its steps fit the budget
    assert inst.motion_cost.max() <= inst.budget


def test_costs_are_interpolation_steps_and_conflicts_cover_collisions(scene):
    frame = scene.n_frames - 1
    inst = build_global_instance(scene, frame, initial_poses(scene.wall), COARSE)
    cand = np.array(inst.metadata["candidates"])
    start = np.array(inst.metadata["poses"])
    steps = Steps.for_scene(scene)
    for k in (0, 5, inst.n_candidates - 1):
        goal = cand[:, k]
        assert np.array_equal(np.abs(steps_to_goal(start, goal, steps)).sum(axis=1),
                              inst.motion_cost[:, k])
    assert np.array_equal(unit_steps(start, cand, steps.trans), inst.motion_cost)
    # the step lattice can end within half a step of every candidate, inside the bounds
    assert lattice_reachable(start, cand, steps.trans, scene.wall).all()
    # any two candidates closer than d_col conflict
    d_col = COARSE.camera.d_col
    for i, i2 in ((0, 1), (2, 5)):
        d = np.linalg.norm(cand[i][:, None, :3] - cand[i2][None, :, :3], axis=2)
        assert np.all(inst.conflict_matrix(i, i2)[d < d_col])
    # the coverage is the kernel's at the candidate poses
    from problems import build_instance
    k = 7
    direct = build_instance(scene, frame, cand[:, k])
    assert np.allclose(inst.coverage[:, k], direct.coverage[:, 0])


def test_exchange_conflicts_keep_the_optimum():
    tiny = make_scene(seed=3, frames=120, points=150)
    start = initial_poses(tiny.wall)[:3]
    cfg = GlobalConfig(position_step=100.0, n_rot=1, reserve=20, symmetry=True)
    full = build_global_instance(tiny, 119, start, cfg)
    plain = build_global_instance(tiny, 119, start, GlobalConfig(
        position_step=100.0, n_rot=1, reserve=20, symmetry=False))
    assert len(full.conflicts) > len(plain.conflicts)
    ex = make_solver("exhaustive")
    assert ex.solve(full).objective == pytest.approx(ex.solve(plain).objective, abs=1e-12)
    # and a tight budget, where the exchange's cost matters
    tight = [Instance(x.coverage, x.weights, x.motion_cost, budget=60.0,
                      conflicts=x.conflicts) for x in (full, plain)]
    assert ex.solve(tight[0]).objective == pytest.approx(ex.solve(tight[1]).objective,
                                                         abs=1e-12)


def test_global_goal_stages_and_search_block(scene, result):
    frame = scene.n_frames - 1
    s = result.search
    assert s["method"] == "global" and s["solver"] == "bnb"
    assert s["densities"] == COARSE.densities() and s["reserve"] == COARSE.reserve
    assert s["proven_optimal"] == (s["global_status"] == "optimal")
    obj = s["objectives"]
    assert obj["global"] == pytest.approx(pose_objective(scene, frame, result.global_poses))
    assert obj["polished"] == pytest.approx(pose_objective(scene, frame, result.poses))
    assert obj["polished"] >= obj["global"] - 1e-9 and obj["global"] >= obj["start"]
    # every kept grid selection and the start were polished; the best polished won
    kept = s["kept"]
    assert [k["seed"] for k in kept].count("start") == 1 and kept[0]["seed"] == "grid"
    assert kept[0]["global"] == pytest.approx(obj["global"])
    assert obj["polished"] == pytest.approx(max(k["polished"] for k in kept))
    assert s["chosen"] in ("grid", "start")
    assert all(k["polished"] >= k["global"] - 1e-9 for k in kept)
    # the goal stays reachable: steps within the budget, no two goals collide
    assert s["total_steps"] <= s["budget_steps"]
    assert np.array_equal(unit_steps(result.start_poses, result.poses[:, None], scene.d_m / 100)[:, 0],
                          s["steps"])
    d = np.linalg.norm(result.poses[:, None, :3] - result.poses[None, :, :3], axis=2)
    assert d[~np.eye(len(d), dtype=bool)].min() >= COARSE.camera.d_col


def test_global_goal_without_polish_is_the_exact_stage(scene):
    res = find_goal_poses(scene, scene.n_frames - 1, method="global", solver="greedy",
                          global_config=COARSE, global_time_limit=0.5, polish=False)
    assert np.array_equal(res.poses, res.global_poses)
    assert res.search["objectives"]["polished"] is None and res.history == []


def test_bad_global_options_are_refused(scene):
    with pytest.raises(InvalidParameterError, match="does not handle conflicts"):
        find_global_goal(scene, 10, global_solver="greedy")
    with pytest.raises(InvalidParameterError, match="method"):
        find_goal_poses(scene, 10, method="nearest")
    with pytest.raises(InvalidParameterError, match="only to method='global'"):
        find_goal_poses(scene, 10, polish=False)
    with pytest.raises(InvalidParameterError, match="restarts"):
        find_global_goal(scene, 10, restarts=-1)
    with pytest.raises(InvalidParameterError, match="keep"):
        find_global_goal(scene, 10, keep=0)
    with pytest.raises(InvalidParameterError, match="reserve"):
        GlobalConfig(reserve=-1)
    with pytest.raises(InvalidParameterError, match="exceeds the horizon"):
        build_global_instance(scene, 10, initial_poses(), GlobalConfig(reserve=10_000))


# every registered interpolator (the learned one is slow to run, so it is in the slow set)
@pytest.mark.parametrize("method", [pytest.param(n, marks=pytest.mark.slow) if n == "rl"
                                    else n for n in interpolator_names()])
def test_every_interpolator_reaches_the_global_goal(scene, result, method):
    run = run_interpolation(make_interpolator(method), scene, result.start_poses, result.poses)
    assert run["summary"]["goal_reached"], method
    assert run["summary"]["goal_frame"] < scene.n_frames


def test_goal_files_carry_the_search_block(result, tmp_path):
    data = poses_to_dict(result.poses, frame=result.frame, solver=result.solver,
                         objective=result.objective_goal, extra=result.summary())
    back = json.loads(json.dumps(data))
    assert np.allclose(poses_from_dict(back), result.poses)
    assert goal_search(back)["method"] == "global"
    old = poses_to_dict(result.poses, frame=1)       # a file written before the block
    assert goal_search(old) is None and poses_from_dict(old).shape == result.poses.shape
    with pytest.raises(InvalidFileError, match="g.json.*search"):
        poses_from_dict(dict(data, search={"method": "nearest"}), "g.json")


def test_local_goal_file_search_block(scene):
    res = find_goal_poses(scene, 10, solver="greedy", max_iter=3)
    block = local_search_block(res)
    assert block["method"] == "local" and block["objectives"]["local"] == res.objective_goal


@pytest.mark.fast
def test_random_start_poses_are_seeded_and_apart(scene):
    a, b = random_start_poses(scene, 6, seed=4), random_start_poses(scene, 6, seed=4)
    assert np.array_equal(a, b)
    d = np.linalg.norm(a[:, None, :2] - a[None, :, :2], axis=2)
    assert d[~np.eye(6, dtype=bool)].min() >= 22.5


def test_goal_global_command(tmp_path, capsys):
    scene_path = tmp_path / "scene.npz"
    save_scene(make_scene(seed=1, frames=200, points=300), scene_path)
    out = tmp_path / "goal.json"
    rc = main(["goal", "--scene", str(scene_path), "--frame", "199", "--solver", "greedy",
               "--global", "--position-step", "100", "--n-rot", "2", "--reserve", "30",
               "--global-time-limit", "0.5", "--fine", "1", "--quiet", "-o", str(out)])
    assert rc == 0
    data = read_json(out)
    assert data["search"]["method"] == "global" and data["search"]["reserve"] == 30
    assert data["search"]["fine_levels"] == 1
    assert all(k["polished"] >= k["settled"] for k in data["search"]["kept"])
    assert data["search"]["densities"]["n_rot"] == 2
    assert load_poses(out).shape == (6, 5)
    assert "global" in capsys.readouterr().out
    local = tmp_path / "local.json"
    assert main(["goal", "--scene", str(scene_path), "--frame", "199", "--solver", "greedy",
                 "--max-iter", "2", "--quiet", "-o", str(local)]) == 0
    assert read_json(local)["search"]["method"] == "local"
    bad = tmp_path / "bad.json"
    rc = main(["goal", "--scene", str(scene_path), "--frame", "199", "--solver", "greedy",
               "--global", "--global-solver", "greedy", "--quiet", "-o", str(bad)])
    assert rc == 1 and not bad.exists()
    assert "conflicts" in capsys.readouterr().err


@pytest.mark.slow
def test_global_goal_beats_the_local_goals_on_the_built_in_scene():
    full = make_scene(seed=0)
    res = find_global_goal(full, 561, global_time_limit=60.0)
    local = find_goal_poses(full, 561, solver="bnb").objective_goal
    assert res.objective_goal >= 1.05 * local
    for seed in range(10):
        start = random_start_poses(full, 6, seed=seed)
        assert res.objective_goal >= find_goal_poses(full, 561, start, solver="bnb").objective_goal



def test_pair_moves_never_lose_and_keep_the_constraints(scene):
    inst = build_global_instance(scene, scene.n_frames - 1, initial_poses(scene.wall), COARSE)
    start = np.zeros(inst.n_cameras, dtype=np.int64)
    sel = pair_moves(inst, start, time_limit=5.0)
    before, after = evaluate(inst, start), evaluate(inst, sel)
    assert after.feasible and after.conflicts == 0
    assert after.objective >= before.objective


@pytest.mark.fast
def test_grid_moves_restarts_are_seeded_feasible_and_never_lose(scene):
    inst = build_global_instance(scene, scene.n_frames - 1, initial_poses(scene.wall), COARSE)
    moves = GridMoves(inst)
    a = moves.construct(np.random.default_rng(3))
    b = moves.construct(np.random.default_rng(3))
    assert a is not None and np.array_equal(a, b)
    ev = evaluate(inst, a)
    assert ev.feasible and ev.conflicts == 0
    better = moves.improve(a, time_limit=5.0)
    after = evaluate(inst, better)
    assert after.feasible and after.conflicts == 0 and after.objective >= ev.objective
    assert moves.objective(better) == pytest.approx(after.objective)
    # a tight budget: every construction keeps it (or there is none)
    tight = Instance(inst.coverage, inst.weights, inst.motion_cost, budget=30.0,
                     conflicts=inst.conflicts)
    for seed in range(3):
        sel = GridMoves(tight).construct(np.random.default_rng(seed))
        assert sel is None or evaluate(tight, sel).feasible


@pytest.mark.fast
def test_best_distinct_drops_swaps_and_prefers_fewer_steps():
    p, q, r = [0, 0, 270, 0, 0], [40, 0, 270, 0, 0], [-40, 0, 270, 0, 0]
    cand = [[p, q, r], [q, p, r]]
    a = np.zeros((2, 3, 3))
    a[:, :, 0] = 1.0                       # every pair covers point 0
    a[0, 2, 1] = a[1, 2, 1] = 1.0          # both at r cover point 1 as well
    m = np.array([[0.0, 5.0, 9.0], [0.0, 1.0, 9.0]])
    inst = Instance(a, np.array([1.0, 2.0, 4.0]), m, budget=30.0,
                    metadata={"candidates": cand})
    # [0, 0] and [1, 1] place p and q (a swap); [1, 1] costs 6 steps, [0, 0] none
    ranked = best_distinct(inst, [[1, 1], [0, 0], [2, 2], [0, 2]], 5)
    assert ranked[0] == ((2, 2), 3.0)
    assert [k for k, _ in ranked] == [(2, 2), (0, 0), (0, 2)]
    assert len(best_distinct(inst, [[1, 1], [0, 0], [2, 2], [0, 2]], 1)) == 1
    # infeasible selections are left out
    tight = Instance(a, inst.weights, m, budget=3.0, metadata={"candidates": cand})
    assert [k for k, _ in best_distinct(tight, [[2, 2], [1, 1], [0, 0]], 5)] == [(0, 0)]


def test_fine_polish_never_loses_and_can_be_turned_off(scene):
    frame = scene.n_frames - 1
    kw = dict(global_config=COARSE, global_time_limit=0.5, solver="greedy", pair_time=1.0,
              restarts=1, keep=1, refine=0, seed=3)
    res = find_global_goal(scene, frame, fine=2, **kw)
    assert res.search["fine_levels"] == 2
    for k in res.search["kept"]:
        assert k["polished"] >= k["settled"] - 1e-12 * abs(k["settled"])
    assert res.objective_goal == pytest.approx(pose_objective(scene, frame, res.poses), abs=1e-9)
    assert res.search["total_steps"] <= res.search["budget_steps"]
    off = find_global_goal(scene, frame, fine=0, **kw)
    assert off.search["fine_levels"] == 0
    assert all(k["polished"] == k["settled"] for k in off.search["kept"])
    with pytest.raises(InvalidParameterError, match="fine"):
        find_global_goal(scene, frame, fine=-1, **kw)


def test_fine_levels_move_the_settled_poses_by_finer_steps(scene):
    from dataclasses import replace

    from coverage_opt.goal.global_goal import _polish
    from problems.instances import InstanceConfig

    frame = scene.n_frames - 1
    res = find_global_goal(scene, frame, global_config=COARSE, global_time_limit=1.0,
                           solver="greedy", pair_time=1.0, restarts=1, keep=1, refine=0,
                           seed=3, fine=0)
    cfg = replace(InstanceConfig(), avoid_collisions=True)
    poses, obj, _, _, _, settled = _polish(
        scene, frame, res.start_poses, res.poses, res.search["budget_steps"],
        make_solver("greedy"), cfg, 200, None, 3, None, fine=2)
    # the poses had settled at the 10 mm lattice: only the 5 and 2.5 mm levels move them
    assert settled == pytest.approx(res.objective_goal, abs=1e-12)
    assert obj > settled
    d = (poses[:, :2] - res.poses[:, :2]).ravel()
    assert np.allclose(d / 2.5, np.rint(d / 2.5), atol=1e-9)
    assert np.any(~np.isclose(d / 10.0, np.rint(d / 10.0), atol=1e-9))
    assert obj == pytest.approx(pose_objective(scene, frame, poses), abs=1e-9)


def test_global_goal_is_seeded(scene):
    kw = dict(global_config=COARSE, global_time_limit=30, solver="greedy", pair_time=30,
              restarts=2, keep=2, polish_start=False, seed=5)
    one = find_global_goal(scene, scene.n_frames - 1, **kw)
    # every stage stops on its work (nodes, rounds), not on the clock: the same seed
    # gives the same poses whatever the machine's load (tests/test_reproducible.py)
    two = find_global_goal(scene, scene.n_frames - 1, **kw)
    assert np.array_equal(one.poses, two.poses)
    assert one.search["stages"]["reproducible"] is True
    assert [k["seed"] for k in one.search["kept"]] == ["grid"] * len(one.search["kept"])


def test_refined_instance_around_poses(scene, result):
    frame = scene.n_frames - 1
    inst = refined_instance(scene, frame, result.start_poses, result.global_poses, 10.0, 0.05,
                            COARSE)
    cand = np.array(inst.metadata["candidates"])
    start = np.array(inst.metadata["poses"])
    assert inst.n_candidates == 81
    assert np.allclose(cand[:, 0, [0, 1, 3, 4]], result.global_poses[:, [0, 1, 3, 4]])
    trans = scene.d_m / 100
    assert np.array_equal(unit_steps(start, cand, trans), inst.motion_cost)
    assert lattice_reachable(start, cand, trans, scene.wall).all()
    assert inst.motion_cost.max() <= inst.budget
    d = np.linalg.norm(cand[0][:, None, :3] - cand[1][None, :, :3], axis=2)
    assert np.array_equal(inst.conflict_matrix(0, 1), d < COARSE.camera.d_col)
    # the poses themselves are a feasible selection with the global poses' objective
    ev = evaluate(inst, np.zeros(inst.n_cameras, dtype=np.int64))
    assert ev.feasible
    assert ev.objective == pytest.approx(pose_objective(scene, frame, result.global_poses))

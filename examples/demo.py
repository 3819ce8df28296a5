"""The main job of coverage-opt, end to end (``make demo``).

1. Build the default scene (deforming-abdomen-v0, seed 0: 562 frames x 3200 points).
2. Solve the frame-0 instance at the paper's Table 1 initial poses with the
   approximate solvers and an exact one, and pick between them with the paper's B.
3. Derive goal poses for the last frame (561) from the Table 1 initial poses by
   iterated solve-and-move with ``hybrid``, write them to ``out/goal_poses.json``
   (coverage-opt/goal-poses@1) and print a start-versus-goal table shaped like the
   paper's Table 1, with the objective at start and at goal.
4. Derive the global goal of the same frame (every camera chooses among a grid of
   wall poses it can reach within the horizon, solved by ``bnb`` within its work
   limit (300 nodes; ``--global-time-limit`` is a guard); the best grid selections of ``--restarts`` seeded
   restarts and the start then polished by the local iteration), write it to
   ``out/global_goal_poses.json`` and show it in the table beside the local goal.

Run: ``python examples/demo.py [--out-dir out] [--solver hybrid]`` (a few minutes on
2 cores, most of it the global goal's search).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from coverage_opt.goal.dispatch import find_goal_poses
from coverage_opt.io import load_poses, save_poses
from coverage_opt.model import compare_selections, evaluate
from problems import build_instance, initial_poses, make_scene
from solvers.registry import make_solver, solver_info


def exact_solver_name() -> str:
    avail = {r["name"] for r in solver_info() if r["available"]}
    for name in ("bnb", "exhaustive"):
        if name in avail:
            return name
    return "exhaustive"


def pose_table(start: np.ndarray, goal: np.ndarray, global_goal=None) -> str:
    head = f"{'Pose':<8} {'Cam':>3} {'P_X':>8} {'P_Y':>8} {'P_Z':>8} {'Q_X':>7} {'Q_Y':>7}"
    lines = [head, "-" * len(head)]
    rows = [("Initial", start), ("Goal", goal)]
    if global_goal is not None:
        rows.append(("Global", global_goal))
    for label, poses in rows:
        for i, p in enumerate(poses):
            lines.append(f"{label if i == 0 else '':<8} {i + 1:>3} {p[0]:>8.2f} {p[1]:>8.2f} "
                         f"{p[2]:>8.2f} {p[3]:>7.3f} {p[4]:>7.3f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default="out", help="folder for goal_poses.json (created)")
    ap.add_argument("--solver", default="hybrid", help="solver of the goal iteration")
    ap.add_argument("--max-iter", type=int, default=200)
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--restarts", type=int, default=2,
                    help="seeded restarts of the global grid search (default 2)")
    ap.add_argument("--keep", type=int, default=2,
                    help="grid selections polished (default 2)")
    ap.add_argument("--global-time-limit", type=float, default=60.0,
                    help="guard in seconds on the exact stage of the global goal, which "
                         "stops after 300 nodes (default 60)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    scene = make_scene()
    start = initial_poses(scene.wall)
    print(f"scene {scene.name}: {scene.n_frames} frames x {scene.n_points} points, "
          f"d_M {scene.d_m:.1f} mm (built in {time.perf_counter() - t0:.1f} s)")

    # -- frame 0 at the Table 1 initial poses ------------------------------------
    inst = build_instance(scene, 0, start)
    print(f"\nframe 0 instance: {inst.n_cameras} cameras x {inst.n_candidates} candidates "
          f"x {inst.n_points} points, {inst.semantics} semantics, budget {inst.budget:g}")
    sols = {}
    for name in ("greedy", "hybrid", exact_solver_name()):
        sols[name] = make_solver(name).solve(inst, time_limit=60)
    print(f"  {'solver':<11} {'status':<10} {'objective':>10} {'motion':>7} {'time ms':>9}  "
          "selection")
    for name, s in sols.items():
        print(f"  {name:<11} {s.status.value:<10} {s.objective:>10.4f} {s.motion_cost:>7.2f} "
              f"{s.wall_time_s * 1e3:>9.1f}  {s.selection.tolist()}")
    winner = compare_selections(inst, sols["greedy"], sols["hybrid"])
    stay = evaluate(inst, np.zeros(inst.n_cameras, dtype=int))
    print(f"  all-stay scores {stay.objective:.4f}; compare (B) of greedy and hybrid picks "
          f"{winner.solver}")

    # -- goal poses of the last frame --------------------------------------------
    frame = scene.n_frames - 1
    print(f"\ngoal poses for frame {frame} from the Table 1 initial poses with "
          f"{args.solver}:")
    res = find_goal_poses(scene, frame, start, solver=args.solver, max_iter=args.max_iter,
                          progress=not args.no_progress)
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "goal_poses.json"
    from coverage_opt.goal.global_goal import local_search_block

    save_poses(res.poses, path, frame=res.frame, solver=res.solver,
               objective=res.objective_goal,
               extra=dict(res.summary(), search=local_search_block(res)))
    assert np.array_equal(load_poses(path), res.poses)  # the file round-trips exactly
    moves = sum(len(h.moved) for h in res.history)
    state = "every camera chose stay" if res.converged else "iteration limit reached"
    print(f"  {res.iterations} iterations ({state}), {moves} camera moves, "
          f"{res.wall_time_s:.1f} s -> {path}")
    # -- the global goal of the same frame ------------------------------------------
    from coverage_opt.goal.global_goal import find_global_goal

    glob = find_global_goal(scene, frame, start, global_time_limit=args.global_time_limit,
                            solver=args.solver, max_iter=args.max_iter,
                            restarts=args.restarts, keep=args.keep, seed=0)
    gpath = out_dir / "global_goal_poses.json"
    save_poses(glob.poses, gpath, frame=glob.frame, solver=glob.solver,
               objective=glob.objective_goal, extra=glob.summary())
    srch = glob.search
    state = "proven optimal" if srch["proven_optimal"] else (
        f"gap {srch['global_gap']:.1%} at the time limit" if srch["global_gap"] is not None
        else srch["global_status"])
    print(f"\nglobal goal for frame {frame}: {srch['candidates_per_camera']} candidates per "
          f"camera, {srch['solver']} {state}, polished with {glob.solver}; "
          f"{srch['total_steps']} of {srch['budget_steps']:g} steps, "
          f"{glob.wall_time_s:.1f} s -> {gpath}")
    print()
    print(pose_table(res.start_poses, res.poses, glob.poses))
    print()
    gain = res.objective_goal / res.objective_start - 1 if res.objective_start else float("nan")
    print(f"objective on frame {frame}: start {res.objective_start:.4f}, goal "
          f"{res.objective_goal:.4f} ({gain:+.1%})")
    obj = srch["objectives"]
    print(f"global goal: exact stage {obj['global_solver']:.4f}, best grid selection "
          f"{obj['global']:.4f}, polished {obj['polished']:.4f} (from the {srch['chosen']} "
          f"seed; {obj['polished'] / res.objective_goal - 1:+.1%} over the local goal)")
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

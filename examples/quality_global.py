"""Global goal against local goals: the quality table.

    python examples/quality_global.py                    # scene seeds 0, 100, 101, 102
    python examples/quality_global.py --seeds 0 --random-starts 10 --global-time-limit 60

For each scene seed, on its last frame: the local goal iteration (``bnb``) from the
Table 1 initial poses and from ``--random-starts`` seeded random starts
(:func:`coverage_opt.global_goal.random_start_poses`, seeds 0, 1, ...), and the global
goal from the Table 1 start (exact stage with ``bnb`` under ``--global-time-limit``,
then polished). Seeds 100 to 104 are the held-out scenes of the RL evaluation. Every
figure is measured in this run.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from coverage_opt.global_goal import find_global_goal, random_start_poses
from coverage_opt.goal import find_goal_poses
from problems import make_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,100,101,102")
    ap.add_argument("--random-starts", type=int, default=10)
    ap.add_argument("--global-time-limit", type=float, default=60.0)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = []
    print(f"{'scene':>5} {'start':>7} {'local T1':>9} {'best local':>10} {'global':>8} "
          f"{'polished':>9} {'vs T1':>7} {'vs best':>8} {'proven':>6} {'gap':>7} {'s':>5}")
    for seed in [int(s) for s in args.seeds.split(",")]:
        scene = make_scene(seed=seed)
        frame = scene.n_frames - 1
        t0 = time.perf_counter()
        local = find_goal_poses(scene, frame, solver="bnb")
        randoms = [find_goal_poses(scene, frame, random_start_poses(scene, 6, seed=r),
                                   solver="bnb").objective_goal
                   for r in range(args.random_starts)]
        best_local = max([local.objective_goal] + randoms)
        res = find_global_goal(scene, frame, global_time_limit=args.global_time_limit)
        s = res.search
        row = {"scene_seed": seed, "frame": frame, "start": local.objective_start,
               "local_table1": local.objective_goal, "local_random": randoms,
               "best_local": best_local, "global": s["objectives"]["global"],
               "polished": s["objectives"]["polished"], "proven": s["proven_optimal"],
               "gap": s["global_gap"], "total_steps": s["total_steps"],
               "budget_steps": s["budget_steps"], "time_s": time.perf_counter() - t0,
               "load": os.getloadavg()[0]}
        rows.append(row)
        gap = "-" if row["gap"] is None else f"{row['gap']:.1%}"
        print(f"{seed:>5} {row['start']:>7.3f} {row['local_table1']:>9.3f} {best_local:>10.3f} "
              f"{row['global']:>8.3f} {row['polished']:>9.3f} "
              f"{row['polished'] / row['local_table1'] - 1:>+7.1%} "
              f"{row['polished'] / best_local - 1:>+8.1%} {str(row['proven']):>6} {gap:>7} "
              f"{row['time_s']:>5.0f}", flush=True)
    worst = min(r["polished"] / r["best_local"] - 1 for r in rows)
    mean = sum(r["polished"] / r["best_local"] - 1 for r in rows) / len(rows)
    print(f"polished against the best local goal: mean {mean:+.1%}, worst {worst:+.1%} "
          f"(load {os.getloadavg()[0]:.2f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()

"""Fingerprint of the library's results, to show that a refactor changed none of them.

Writes one JSON line per result: the selection, objective, status and bound of each
solver on the benchmark frames (built-in scene, seed 0, Table 1 initial poses), the
local goal of the last frame, and the per-frame VR and summary of the classical
interpolators over the first 80 frames. Timings are left out, so two fingerprints of
the same code are identical on any machine and under any load. ``--global-goal`` adds
the global goal of frame 561 at its defaults (about 20 s; its stages stop on counted
work since the release after 0.1.0, so it too is the same under any load).

Usage:

    python examples/fingerprint.py -o before.jsonl          # on the old code
    python examples/fingerprint.py -o after.jsonl           # on the new code
    python examples/fingerprint.py --compare before.jsonl after.jsonl

``--frames A:B:STEP`` picks the frames (default 0:562:20, 29 frames); ``--quick``
takes 0:562:140 and the fast solvers only. Prints the counts; exits 1 when the two
files differ.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

SOLVERS = ["exhaustive", "bnb", "greedy", "hybrid", "milp-highs", "lp-relax", "cpsat"]
METHODS = ["st", "sd", "sv", "rh", "graph"]


def _round(x, digits=9):
    return None if x is None else round(float(x), digits)


def fingerprint(frames, solvers, methods, global_goal=False):
    from coverage_opt.goal import find_goal_poses
    from coverage_opt.interpolation import make_interpolator, run_interpolation
    from problems import build_instance, goal_poses, initial_poses, make_scene
    from solvers import make_solver
    from solvers.registry import solver_info

    usable = {row["name"] for row in solver_info() if row["available"]}
    scene = make_scene(seed=0)
    for f in frames:
        inst = build_instance(scene, f, initial_poses())
        for name in solvers:
            if name not in usable:
                continue
            sol = make_solver(name).solve(inst, seed=0)
            yield {"frame": f, "solver": name, "sel": [int(k) for k in sol.selection],
                   "obj": _round(sol.objective), "status": str(sol.status),
                   "bound": _round(sol.bound, 6)}
    goal = find_goal_poses(scene, frames[-1], solver="hybrid", seed=0)
    yield {"goal_frame": frames[-1], "poses": np.round(goal.poses, 9).tolist(),
           "obj": _round(goal.objective_goal)}
    short = make_scene(seed=0, frames=80)
    for m in methods:
        run = run_interpolation(make_interpolator(m), short, initial_poses(), goal_poses(),
                                seed=0)
        summary = {k: v for k, v in run["summary"].items() if not k.endswith("_time_s")}
        yield {"method": m, "vr": np.round(run["vr"], 9).tolist(),
               "summary": json.loads(json.dumps(summary, default=str))}
    if global_goal:
        from coverage_opt.goal.global_goal import find_global_goal

        res = find_global_goal(scene, 561, seed=0)
        yield {"global_goal_frame": 561, "poses": np.round(res.poses, 9).tolist(),
               "obj": _round(res.objective_goal),
               "kept": [{k: _round(v) if isinstance(v, float) else v for k, v in row.items()}
                        for row in res.search["kept"]]}


def compare(path_a, path_b) -> int:
    a = [json.loads(line) for line in open(path_a)]
    b = [json.loads(line) for line in open(path_b)]
    differ = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
    if len(a) != len(b):
        differ.append(min(len(a), len(b)))
    print(f"{len(a)} and {len(b)} records; {len(differ)} differ"
          + (f" (first: line {differ[0] + 1})" if differ else ""))
    return 1 if differ else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", help="write the fingerprint here (default stdout)")
    ap.add_argument("--frames", default="0:562:20", help="A:B:STEP (default 0:562:20)")
    ap.add_argument("--quick", action="store_true", help="frames 0:562:140, fast solvers")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two files")
    ap.add_argument("--global-goal", action="store_true",
                    help="add the global goal of frame 561 (about 20 s)")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    a, b, step = (int(x) for x in ("0:562:140" if args.quick else args.frames).split(":"))
    solvers = ["exhaustive", "bnb", "greedy", "hybrid"] if args.quick else SOLVERS
    out = open(args.output, "w") if args.output else sys.stdout
    n = 0
    for record in fingerprint(list(range(a, b, step)), solvers, METHODS, args.global_goal):
        out.write(json.dumps(record, sort_keys=True) + "\n")
        n += 1
    if args.output:
        out.close()
        print(f"{n} records -> {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

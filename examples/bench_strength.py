"""Exact strength and reproducibility, against CP-SAT and (``--baseline DIR``) another
checkout of the project, all measured in one run.

Sections (``--sections``, default all):

- ``dense``: random instances (4 to 6 cameras, 6 to 20 candidates, 500 to 3,200
  points, 10 to 60 % of the coverage entries non-zero, binary and soft): the time of
  ``milp-highs``, ``cpsat`` and ``bnb`` to a proven optimum, or their status at the
  cap; the target is ``milp-highs`` within the larger of 1 s and 3 x CP-SAT;
- ``tied``: tiny binary instances whose coverage sums lie a hair (0 to 2e-9) from 2:
  how many each MILP solver fails to prove, and how many of its bounds fall below
  the optimum (brute force by ``exhaustive``);
- ``hard``: 6 x 17 x 3,200 instances (steps 8 and 20 mm, rotations 0.08 and 0.2 rad,
  half-FOV 25 degrees) of scene seeds and random start poses the solvers were never
  tuned on, in both scene families: the fastest exact solver against CP-SAT (target
  at most 0.05 x CP-SAT and 0.1 s);
- ``paper``: paper-scale frames (6 x 9 x 3,200, every 40th frame): ``milp-highs``
  and ``bnb`` (target ``milp-highs`` at most 1 s);
- ``global``: the global goal instance (built-in scene, frame 561, Table 1 start):
  the root bound and the gap of ``bnb``, ``milp-highs`` and ``cpsat`` at the cap
  (target: a root bound below the total weight, a gap of at most 1 %);
- ``goal``: ``find_global_goal`` with its defaults, twice, the second time beside
  two processes that keep both cores busy: time, objective, whether the poses agree.

Times are medians of ``--repeats`` runs; the machine's load (1-minute average) is
printed with each section. With ``--baseline DIR`` the same sections run again in a
subprocess on the code in ``DIR`` (a checkout of an earlier commit, say
``git worktree add /tmp/base 3c8a3b5``), and both tables are printed.

Run::

    python examples/bench_strength.py --quick
    python examples/bench_strength.py --baseline /tmp/base --sections tied,paper,goal
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

SECTIONS = ("dense", "tied", "hard", "paper", "global", "goal")


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _solve(inst, name, cap, **kw):
    from coverage_opt import solve

    t = time.perf_counter()
    try:
        sol = solve(inst, name, time_limit=cap, **kw)
    except TypeError:                     # an earlier release without the keyword
        sol = solve(inst, name, time_limit=cap)
    return sol, time.perf_counter() - t


def _timed(inst, name, cap, repeats):
    times, sol = [], None
    for _ in range(repeats):
        sol, dt = _solve(inst, name, cap)
        times.append(dt)
        if sol.status.value != "optimal":
            break
    return sol, statistics.median(times)


def random_instance(n_c, n_k, n_p, density, seed, semantics):
    """The random family of ``solvers.testing.random_instance``, built here so that an
    earlier checkout gets the same instances."""
    from coverage_opt.model import Instance

    rng = np.random.default_rng(seed)
    a = rng.uniform(0.0, 1.0, (n_c, n_k, n_p))
    a[rng.random(a.shape) < 0.5] = 1.0
    a[rng.random(a.shape) >= density] = 0.0
    w = rng.uniform(0.1, 1.0, n_p)
    m = rng.uniform(1.0, 10.0, (n_c, n_k))
    m[:, 0] = 0.0
    lo, hi = float(m.min(axis=1).sum()), float(m.max(axis=1).sum())
    budget = lo + rng.uniform(0.3, 0.7) * (hi - lo)
    return Instance(a, w, m, budget=budget, semantics=semantics)


DENSE = [(4, 6, 500, 0.1), (4, 6, 500, 0.4), (4, 10, 1000, 0.6), (5, 10, 1000, 0.3),
         (6, 8, 800, 0.6), (6, 12, 2000, 0.2), (6, 20, 3200, 0.1)]


def section_dense(args):
    rows = []
    sizes = DENSE[:3] if args.quick else DENSE
    for n_c, n_k, n_p, dens in sizes:
        for sem in ("binary", "soft"):
            inst = random_instance(n_c, n_k, n_p, dens, 1, sem)
            row = {"instance": f"{n_c}x{n_k}x{n_p} {dens:.0%} {sem}"}
            for name in ("milp-highs", "cpsat", "bnb"):
                sol, dt = _timed(inst, name, args.cap, args.repeats)
                row[name] = (sol.status.value, round(dt, 3))
            cp = row["cpsat"][1] if row["cpsat"][0] == "optimal" else args.cap
            row["target"] = bool(row["milp-highs"][0] == "optimal"
                                 and row["milp-highs"][1] <= max(1.0, 3 * cp))
            rows.append(row)
    return rows


def hair_instance(rng):
    from coverage_opt.model import Instance

    n_c, n_k, n_p = int(rng.integers(2, 5)), int(rng.integers(2, 4)), int(rng.integers(1, 8))
    hair = np.array([0.0, 1e-10, 3e-10, 5e-10, 9e-10, 1e-9, 1.1e-9, 2e-9])
    r = rng.random((n_c, n_k, n_p))
    a = np.where(r < 0.4, 1.0 - rng.choice(hair, r.shape), 0.0)
    a = np.where((r >= 0.4) & (r < 0.6), 0.5 + rng.choice(np.append(hair, -1e-10), r.shape), a)
    a = np.where((r >= 0.6) & (r < 0.7), rng.uniform(0.0, 1.0, r.shape), a)
    m = rng.uniform(0.5, 5.0, (n_c, n_k))
    m[:, 0] = 0.0
    budget = float(rng.uniform(0.2, 0.9) * m.max(axis=1).sum()) if rng.random() < 0.7 else None
    w = rng.uniform(0.1, 1.0, n_p) * 10.0 ** float(rng.integers(-3, 4))
    return Instance(np.clip(a, 0.0, 1.0), w, m, budget=budget, semantics="binary")


def section_tied(args):
    from coverage_opt import solve

    n = 100 if args.quick else 300
    rng = np.random.default_rng(777)
    insts = [hair_instance(rng) for _ in range(n)]
    opts = [solve(i, "exhaustive").objective for i in insts]
    rows = []
    for name in ("milp-highs", "milp-cvxpy", "cpsat", "bnb"):
        unproven = below = settled = 0
        for inst, opt in zip(insts, opts, strict=True):
            sol = solve(inst, name, seed=0)
            tol = 1e-6 * float(inst.weights.sum())
            unproven += sol.status.value != "optimal" or sol.objective < opt - tol
            below += sol.bound is not None and sol.bound < opt - tol
            settled += sol.stats.get("settled") == "enumeration"
        rows.append({"solver": name, "instances": n, "not proven optimal": unproven,
                     "bound below optimum": below, "settled": settled})
    return rows


def section_hard(args):
    from coverage_opt.geometry import CameraModel
    from coverage_opt.goal.global_goal import random_start_poses
    from problems.instances import InstanceConfig, build_instance
    from problems.scenes import make_scene

    cfg = InstanceConfig(step=4.0, rot_step=0.04, scales=(2, 5),
                         camera=CameraModel(fov_half=float(np.deg2rad(25.0))))
    rows = []
    seeds = (11,) if args.quick else (11, 12)
    for name in ("bowel-loops-v0", "deforming-abdomen-v0"):
        for seed in seeds:
            scene = make_scene(name, seed=seed)
            for ps, frame in enumerate((0, 280, 561)):
                inst = build_instance(scene, frame, random_start_poses(scene, seed=ps),
                                      config=cfg)
                row = {"instance": f"{name} s{seed} f{frame}"}
                for s in ("bnb", "milp-highs", "cpsat"):
                    sol, dt = _timed(inst, s, args.cap, args.repeats)
                    row[s] = (sol.status.value, round(dt, 4))
                best = min(row[s][1] for s in ("bnb", "milp-highs") if row[s][0] == "optimal")
                row["fastest/cpsat"] = round(best / row["cpsat"][1], 4)
                row["target"] = bool(row["fastest/cpsat"] <= 0.05 and best <= 0.1)
                rows.append(row)
    return rows


def section_paper(args):
    from problems.instances import build_instance
    from problems.scenes import make_scene
    from problems.table1 import initial_poses

    scene = make_scene()
    frames = range(0, 562, 140 if args.quick else 40)
    times: dict[str, list] = {"milp-highs": [], "bnb": []}
    for frame in frames:
        inst = build_instance(scene, frame, initial_poses(scene.wall))
        for s in times:
            sol, dt = _timed(inst, s, args.cap, 1)
            times[s].append(dt if sol.status.value == "optimal" else float("inf"))
    return [{"solver": s, "frames": len(t), "median_s": round(statistics.median(t), 3),
             "max_s": round(max(t), 3), "target (<= 1 s)": bool(max(t) <= 1.0)}
            for s, t in times.items()]


def section_global(args):
    from problems.global_instance import GlobalConfig, build_global_instance
    from problems.scenes import make_scene
    from problems.table1 import initial_poses

    scene = make_scene()
    inst = build_global_instance(scene, 561, initial_poses(scene.wall), GlobalConfig())
    total = float(inst.weights.sum())
    rows = []
    for s in ("bnb", "milp-highs", "cpsat"):
        sol, dt = _solve(inst, s, args.global_cap)
        root = sol.stats.get("root_bound")
        rows.append({"solver": s, "status": sol.status.value,
                     "objective": round(float(sol.objective), 4),
                     "bound": None if sol.bound is None else round(float(sol.bound), 4),
                     "root_bound": None if root is None else round(float(root), 4),
                     "total_weight": round(total, 4),
                     "gap": None if sol.gap is None else round(float(sol.gap), 4),
                     "time_s": round(dt, 1)})
    return rows


def _burn(n=2):
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def section_goal(args):
    from coverage_opt.goal.global_goal import find_global_goal
    from problems.scenes import make_scene

    scene = make_scene()
    rows, poses = [], []
    for label in ("as the machine is", "two more busy processes beside it"):
        procs = _burn() if label != "as the machine is" else []
        try:
            t = time.perf_counter()
            res = find_global_goal(scene, 561, seed=0)
            dt = time.perf_counter() - t
        finally:
            for p in procs:
                p.kill()
                p.wait()
        poses.append(np.asarray(res.poses))
        rows.append({"run": label, "time_s": round(dt, 1),
                     "objective": round(float(res.objective_goal), 4),
                     "reproducible": res.search.get("stages", {}).get("reproducible"),
                     "load": _load()})
    rows.append({"same poses": bool(np.array_equal(poses[0], poses[1]))})
    return rows


def run(args) -> dict:
    out = {}
    for name in args.sections.split(","):
        if name not in SECTIONS:
            raise SystemExit(f"unknown section {name!r}; choose from {', '.join(SECTIONS)}")
        load = _load()
        out[name] = {"load": load, "rows": globals()[f"section_{name}"](args)}
    return out


def _print(label: str, results: dict) -> None:
    print(f"\n=== {label} ===")
    for name, sec in results.items():
        print(f"-- {name} (load {sec['load']})")
        for row in sec["rows"]:
            print("   " + "  ".join(f"{k}={v}" for k, v in row.items()))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default=",".join(SECTIONS))
    ap.add_argument("--quick", action="store_true", help="fewer instances and frames")
    ap.add_argument("--cap", type=float, default=20.0, help="seconds per solve (default 20)")
    ap.add_argument("--global-cap", type=float, default=60.0,
                    help="seconds per solve of the global instance (default 60)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", metavar="DIR", help="another checkout to measure too")
    ap.add_argument("--baseline-sections", metavar="LIST",
                    help="sections measured on the baseline (default: --sections)")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    here = run(args)
    if args.json:
        print(json.dumps(here))
        return
    _print("this checkout", here)
    if args.baseline:
        cmd = [sys.executable, os.path.abspath(__file__), "--json",
               "--sections", args.baseline_sections or args.sections,
               "--cap", str(args.cap), "--global-cap", str(args.global_cap),
               "--repeats", str(args.repeats)] + (["--quick"] if args.quick else [])
        env = dict(os.environ, PYTHONPATH=os.path.abspath(args.baseline))
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        _print(f"baseline {args.baseline}", json.loads(proc.stdout.strip().splitlines()[-1]))


if __name__ == "__main__":
    main()

"""Quality and speed of the approximate solvers against an exact optimum.

Seeded instances of two kinds, both semantics:

* random ones (``solvers.testing.random_instance``, 5 or 6 cameras, 7 or 9
  candidates, 100 to 400 points, budgets that bind);
* geometric ones from the default scene (6 cameras x 9 candidates x 3200 points) at
  frames across the scene, at the Table 1 initial and goal poses, their midpoint and
  seeded perturbations, some with previous-step motion terms so stay is not free.

For ``greedy`` and ``hybrid`` it prints the mean and worst ratio of the objective to
the exact optimum and the median solve time; the reference is ``bnb`` where it is
installed and available, else ``exhaustive`` (``--reference`` picks one). Then it
times both at paper scale, Table 1 initial poses on several frames.

Run: ``python examples/bench_approx.py`` (about 30 s on 2 cores with ``bnb`` as the
reference, 3 minutes with ``exhaustive``; ``--quick`` for a smaller run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from problems import InstanceConfig, build_instance, goal_poses, initial_poses, make_scene
from solvers.registry import make_solver, solver_info
from solvers.testing import random_instance

APPROX = ("greedy", "hybrid")


def pick_reference(name: str | None) -> str:
    if name:
        return name
    info = {r["name"]: r for r in solver_info()}
    for cand in ("bnb", "exhaustive"):
        if cand in info and info[cand]["available"]:
            return cand
    return "exhaustive"


def random_instances(count: int, seed: int = 2024):
    rng = np.random.default_rng(seed)
    out = []
    for t in range(count):
        n_c = int(rng.choice([5, 6]))
        n_k = int(rng.choice([7, 9]))
        n_p = int(rng.integers(100, 401))
        sem = ("binary", "soft")[t % 2]
        inst = random_instance(n_c, n_k, n_p, semantics=sem,
                               density=float(rng.uniform(0.15, 0.6)), seed=rng)
        out.append((f"random-{t}-{sem}-{n_c}x{n_k}x{n_p}", inst))
    return out


def geometric_instances(count: int, scene, seed: int = 7):
    rng = np.random.default_rng(seed)
    start, goal = initial_poses(scene.wall), goal_poses(scene.wall)
    pose_sets = {
        "initial": start,
        "goal": goal,
        "mid": 0.5 * (start + goal),
    }
    frames = np.linspace(0, scene.n_frames - 1, max(2, count // 2)).round().astype(int)
    out = []
    for t in range(count):
        frame = int(frames[(t // 2) % len(frames)])
        sem = ("binary", "soft")[t % 2]
        kind = ("initial", "goal", "mid", "perturbed")[(t // 2) % 4]
        if kind == "perturbed":
            p = start.copy()
            p[:, :2] += rng.uniform(-40, 40, (p.shape[0], 2))
            p[:, 3:] += rng.uniform(-0.15, 0.15, (p.shape[0], 2))
            p[:, :2] = np.clip(p[:, :2], -195, 195)
        else:
            p = pose_sets[kind]
        prev_m1 = prev_m2 = None
        if t % 3 == 2:  # a previous step: stay costs something, continuing may not
            prev_m1 = rng.normal(0.0, 6.0, (p.shape[0], 3))
            prev_m2 = 1.0 - rng.uniform(0.0, 2e-4, p.shape[0])
        fov = float(np.deg2rad((35.0, 25.0)[(t // 8) % 2]))
        from coverage_opt.geometry import CameraModel

        cfg = InstanceConfig(semantics=sem, camera=CameraModel(fov_half=fov))
        inst = build_instance(scene, frame, p, prev_m1=prev_m1, prev_m2=prev_m2, config=cfg)
        out.append((f"scene-f{frame}-{kind}-{sem}-fov{np.rad2deg(fov):.0f}"
                    f"{'-prev' if prev_m1 is not None else ''}", inst))
    return out


def median_time(solver, inst, repeat: int) -> tuple[float, object]:
    times = []
    sol = None
    for _ in range(repeat):
        sol = solver.solve(inst)
        times.append(sol.wall_time_s)
    return statistics.median(times), sol


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=30, help="random instances (default 30)")
    ap.add_argument("--geometric", type=int, default=24,
                    help="geometric instances (default 24)")
    ap.add_argument("--reference", help="exact solver (default: bnb if available, else "
                                        "exhaustive)")
    ap.add_argument("--repeat", type=int, default=5, help="timed solves per instance")
    ap.add_argument("--quick", action="store_true", help="10 + 8 instances, 3 repeats")
    ap.add_argument("--hybrid", default="", metavar="K=V,...",
                    help="hybrid parameters, e.g. depth=3,max_enum=4096")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per instance")
    args = ap.parse_args(argv)
    if args.quick:
        args.random, args.geometric, args.repeat = 10, 8, 3

    ref_name = pick_reference(args.reference)
    ref = make_solver(ref_name)
    opts = {}
    for item in filter(None, args.hybrid.split(",")):
        key, _, val = item.partition("=")
        opts[key.strip()] = int(val) if val.strip().lstrip("-").isdigit() else val.strip()
    solvers = {"greedy": make_solver("greedy"), "hybrid": make_solver("hybrid", **opts)}
    if opts:
        print(f"hybrid parameters: {opts}")
    scene = make_scene()
    cases = [("random", c) for c in random_instances(args.random)]
    cases += [("geometric", c) for c in geometric_instances(args.geometric, scene)]
    print(f"{len(cases)} instances; exact reference: {ref_name}", flush=True)

    rows = {(g, n): [] for g in ("random", "geometric") for n in APPROX}
    times = {(g, n): [] for g in ("random", "geometric") for n in APPROX}
    ref_times = []
    worst = {n: (np.inf, "") for n in APPROX}
    t_all = time.perf_counter()
    for group, (label, inst) in cases:
        opt = ref.solve(inst)
        ref_times.append(opt.wall_time_s)
        line = [f"{label:<44} opt {opt.objective:10.4f}"]
        for n, s in solvers.items():
            t, sol = median_time(s, inst, args.repeat)
            if not sol.objective <= opt.objective + 1e-7 * max(1.0, abs(opt.objective)):
                print(f"ERROR: {n} on {label} exceeds the optimum", file=sys.stderr)
                return 1
            ratio = 1.0 if opt.objective <= 0 else sol.objective / opt.objective
            rows[(group, n)].append(ratio)
            times[(group, n)].append(t)
            if ratio < worst[n][0]:
                worst[n] = (ratio, label)
            line.append(f"{n} {ratio:.4f} {t * 1e3:6.1f} ms")
        if args.verbose:
            print("  ".join(line), flush=True)

    print()
    print(f"{'group':<10} {'solver':<7} {'n':>3} {'mean ratio':>10} {'worst':>7} "
          f"{'optimal':>7} {'median ms':>9}")
    for group in ("random", "geometric", "all"):
        for n in APPROX:
            if group == "all":
                r = rows[("random", n)] + rows[("geometric", n)]
                tt = times[("random", n)] + times[("geometric", n)]
            else:
                r, tt = rows[(group, n)], times[(group, n)]
            if not r:
                continue
            n_opt = sum(x >= 1 - 1e-9 for x in r)
            print(f"{group:<10} {n:<7} {len(r):>3} {np.mean(r):>10.4f} {min(r):>7.4f} "
                  f"{n_opt:>7} {statistics.median(tt) * 1e3:>9.2f}")
    print("worst instances: " + "; ".join(f"{n} {w[0]:.4f} on {w[1]}"
                                            for n, w in worst.items()))
    print(f"{ref_name}: median {statistics.median(ref_times) * 1e3:.1f} ms per instance; "
          f"total run {time.perf_counter() - t_all:.1f} s")

    # paper scale: Table 1 initial poses, 6 x 9 x 3200, both semantics
    print()
    print("paper scale (6 x 9 x 3200, Table 1 initial poses), median of "
          f"{max(5, args.repeat * 3)} solves")
    for sem in ("binary", "soft"):
        for n, s in solvers.items():
            ts = []
            for frame in (0, 280, scene.n_frames - 1):
                inst = build_instance(scene, frame, initial_poses(scene.wall),
                                      config=InstanceConfig(semantics=sem))
                s.solve(inst)  # warm caches
                ts.append(median_time(s, inst, max(5, args.repeat * 3))[0])
            print(f"  {sem:<6} {n:<7} {statistics.median(ts) * 1e3:7.2f} ms "
                  f"(frames 0, 280, {scene.n_frames - 1}: "
                  + ", ".join(f"{x * 1e3:.2f}" for x in ts) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())

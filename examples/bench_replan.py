"""Exact re-planning (``replan``) against ``rh``, ``rl`` and ``st`` on the RL protocol.

Usage::

    python examples/bench_replan.py            # validation choice, then the 30 test scenarios
    python examples/bench_replan.py --quick    # 1 validation and 2 test scenarios
    python examples/bench_replan.py --test-seeds 200,201,202 --rows rows.jsonl

Settings are chosen on the validation scenarios only (scene seeds 100 to 102, both
families), then every method runs on the test scenarios (seeds 200 to 214) from one
run, and one table is printed:

The period k: ``replan`` with one round of the goal iteration runs with period 1,
and k is the smallest k for which a re-plan fits in real time at 30 Hz: its worst
build + exact solve, in CPU time, within k frame periods (k x 33.3 ms: for k = 1
every step within one frame period; for k > 1 a controller spreads the solve over
the frames until the next one, stepping toward the previous goal meanwhile). CPU
time is what a step costs on an idle core (one thread); wall time, also printed,
grows with the machine's load. Then the rounds per re-plan (``iterations``, of
:data:`GRID`) at that period: among those that fit in real time at k and reach
every goal, the one of best mean VR ratio plus mean points ratio to ``st``.

The table has, per method, the mean and the worst (smallest) ratio to ``st`` of mean
VR and of aggregate reconstructed points, the goals reached, and the median and
worst step time (wall and CPU) over every step of every scenario.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # serial, one thread (set before numpy loads)

import numpy as np  # noqa: E402

FRAME_S = 1.0 / 30.0
GRID = (1, 3)  # rounds of the goal iteration per re-plan tried on the validation split


def _loadavg():
    try:
        return tuple(round(x, 2) for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return None


def _make(method, options):
    from coverage_opt.interpolation.registry import make_interpolator

    return make_interpolator(method, **options)


def run_one(label, method, options, scenario):
    """One run; per-step wall and CPU time and the replan statistics."""
    from coverage_opt.interpolation.base import run_interpolation

    interp = _make(method, options)
    act = interp.act
    cpu = []

    def timed(frame, poses):
        c0 = time.process_time()
        a = act(frame, poses)
        cpu.append(time.process_time() - c0)
        return a

    interp.act = timed
    run = run_interpolation(interp, scenario.scene(), scenario.start, scenario.goal,
                            n_frames=scenario.horizon, seed=0)
    s = run["summary"]
    return {"scenario": scenario.name, "method": label, "mean_vr": s["mean_vr"],
            "aggregate_reconstructed": s["aggregate_reconstructed"],
            "goal_reached": s["goal_reached"], "illegal": s["illegal_actions"],
            "step_times_s": run["step_time_s"], "cpu_s": cpu,
            "replans": len(getattr(interp, "replans", []) or []),
            "solve_times_s": list(getattr(interp, "solve_times_s", []) or [])}


def table(rows, labels):
    """Per label: ratios to st (mean, worst), goals, step times (median, worst)."""
    by = {(r["scenario"], r["method"]): r for r in rows}
    names = sorted({r["scenario"] for r in rows})
    out = {}
    for m in labels:
        vr, pts, goal, wall, cpu, solve, illegal = [], [], [], [], [], [], 0
        for n in names:
            r, st = by.get((n, m)), by.get((n, "st"))
            if r is None or st is None:
                continue
            vr.append(r["mean_vr"] / st["mean_vr"])
            pts.append(r["aggregate_reconstructed"] / st["aggregate_reconstructed"])
            goal.append(bool(r["goal_reached"]))
            wall.extend(r["step_times_s"])
            cpu.extend(r["cpu_s"])
            solve.extend(r["solve_times_s"])
            illegal += r["illegal"]
        if not vr:
            continue
        out[m] = {"scenarios": len(vr), "vr_mean": float(np.mean(vr)),
                  "vr_worst": float(np.min(vr)), "points_mean": float(np.mean(pts)),
                  "points_worst": float(np.min(pts)), "goals": int(np.sum(goal)),
                  "illegal": illegal,
                  "wall_ms": (1e3 * float(np.median(wall)), 1e3 * float(np.max(wall))),
                  "cpu_ms": (1e3 * float(np.median(cpu)), 1e3 * float(np.max(cpu))),
                  "replan_wall_ms": ((1e3 * float(np.median(solve)), 1e3 * float(np.max(solve)))
                                     if solve else None)}
    return out


def format_table(tab):
    lines = ["| method | scenarios | VR / st mean | VR / st worst | points / st mean | "
             "points / st worst | goals reached | illegal | step wall median / worst [ms] | "
             "step CPU median / worst [ms] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for m, t in tab.items():
        lines.append(f"| {m} | {t['scenarios']} | {t['vr_mean']:.3f} | {t['vr_worst']:.3f} | "
                     f"{t['points_mean']:.3f} | {t['points_worst']:.3f} | "
                     f"{t['goals']}/{t['scenarios']} | {t['illegal']} | "
                     f"{t['wall_ms'][0]:.3g} / {t['wall_ms'][1]:.3g} | "
                     f"{t['cpu_ms'][0]:.3g} / {t['cpu_ms'][1]:.3g} |")
    return "\n".join(lines)


def _progress(row, t0):
    print(f"  {row['scenario']:>30} {row['method']:>22}: VR {row['mean_vr']:.4f}, points "
          f"{row['aggregate_reconstructed']:,}, goal {row['goal_reached']} "
          f"({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)


def choose(val_scenarios, t0, verbose, log):
    """Period and rounds per re-plan from the validation scenarios (module notes)."""
    rows = [run_one("st", "st", {}, sc) for sc in val_scenarios]

    def runs(label, options):
        for sc in val_scenarios:
            rows.append(run_one(label, "replan", options, sc))
            log(rows[-1])
            if verbose:
                _progress(rows[-1], t0)

    runs("replan it=1 k=1", {"period": 1, "iterations": 1})
    first = table(rows, ["st", "replan it=1 k=1"])["replan it=1 k=1"]
    period = max(1, int(np.ceil(first["cpu_ms"][1] / 1e3 / FRAME_S - 1e-9)))
    labels = ["st"]
    for it in GRID:
        label = f"replan it={it} k={period}"
        if label not in {r["method"] for r in rows}:
            runs(label, {"period": period, "iterations": it})
        labels.append(label)
    tab = table(rows, sorted({r["method"] for r in rows}, key=lambda m: (m != "st", m)))
    fits = [m for m in labels[1:] if tab[m]["cpu_ms"][1] / 1e3 <= period * FRAME_S
            and tab[m]["goals"] == tab[m]["scenarios"]]
    best = max(fits or labels[1:2],
               key=lambda m: tab[m]["vr_mean"] + tab[m]["points_mean"])
    it = int(best.split("it=")[1].split()[0])
    return {"period": period, "iterations": it}, tab, first["cpu_ms"][1] / 1e3


def _row_logger(path):
    if not path:
        return lambda row: None

    def log(row):
        keep = {k: v for k, v in row.items()
                if k not in ("step_times_s", "cpu_s", "solve_times_s")}
        for k in ("step_times_s", "cpu_s"):
            keep[k + "_median"] = float(np.median(row[k]))
            keep[k + "_max"] = float(np.max(row[k]))
        with open(path, "a") as fh:
            fh.write(json.dumps(keep) + "\n")

    return log


def _seeds(text):
    return None if text is None else [int(x) for x in text.split(",")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="1 validation scenario (seed 100, first family) and 2 test ones "
                         "(seed 200)")
    ap.add_argument("--val-seeds", help="validation scene seeds (default: 100 to 102)")
    ap.add_argument("--test-seeds", help="test scene seeds (default: 200 to 214)")
    ap.add_argument("--rows", metavar="FILE.jsonl", help="append one line per run here")
    ap.add_argument("--verbose", action="store_true", help="one line per run on stderr")
    args = ap.parse_args(argv)

    from coverage_opt.rl.scenarios import FAMILIES, make_scenarios

    t0 = time.time()
    val_seeds, test_seeds = _seeds(args.val_seeds), _seeds(args.test_seeds)
    if args.quick:
        val_seeds, test_seeds = val_seeds or [100], test_seeds or [200]
    val = make_scenarios("validation", seeds=val_seeds,
                         families=FAMILIES[:1] if args.quick else FAMILIES)
    test = make_scenarios("test", seeds=test_seeds)
    log = _row_logger(args.rows)
    print(f"scenarios: {len(val)} validation, {len(test)} test (goals solved or cached in "
          f"{time.time() - t0:.0f} s); load average {_loadavg()}", flush=True)

    chosen, vtab, worst_cpu = choose(val, t0, args.verbose, log)
    print(f"\nvalidation ({len(val)} scenarios; {time.time() - t0:.0f} s, load average "
          f"{_loadavg()}):")
    print(format_table(vtab))
    print(f"worst step of replan k=1 (build + exact solve, CPU) {1e3 * worst_cpu:.1f} ms "
          f"against a frame period of {1e3 * FRAME_S:.1f} ms -> period k = "
          f"{chosen['period']}; chosen iterations = {chosen['iterations']}", flush=True)

    label = f"replan k={chosen['period']} it={chosen['iterations']}"
    methods = [("st", "st", {}), ("rh", "rh", {}), ("rl", "rl", {}),
               (label, "replan", chosen)]
    rows = []
    for sc in test:
        for name, method, options in methods:
            rows.append(run_one(name, method, options, sc))
            log(rows[-1])
            if args.verbose:
                _progress(rows[-1], t0)
    tab = table(rows, [m[0] for m in methods])
    print(f"\ntest ({len(test)} scenarios; {time.time() - t0:.0f} s in all, load average "
          f"{_loadavg()}):")
    print(format_table(tab))
    rp = tab[label]
    if rp["replan_wall_ms"]:
        n = sum(r["replans"] for r in rows if r["method"] == label)
        print(f"{label}: {n} re-plans, build + solve wall median {rp['replan_wall_ms'][0]:.3g} "
              f"ms, worst {rp['replan_wall_ms'][1]:.3g} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())

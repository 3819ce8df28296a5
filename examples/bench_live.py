"""Live planning figures: decision latency, deadline misses, goal updates, and VR and
reconstructed points of live runs against the offline pipeline.

Replays the built-in scene (562 frames) at its frame rate (33 Hz, wall clock)
through :class:`coverage_opt.live.LivePlanner` for each fast method (``st``, ``sv``,
``rh``, ``rl``, ``replan``) at a 30 ms deadline, the goal re-solved every second in
the worker process, and prints per method: decision latency p50 / p95 / max, deadline
misses, goal updates (and the longest gap between two), the largest goal age, mean
VR and aggregate reconstructed points (``rh/2``: ``rh`` scoring every second point).
Then, for ``rh`` and ``rh/2`` (``--compare``): the offline
pipeline (the goal solved for the last frame, which sees the future, then
``coverage-opt interpolate``) and a causal run with the start-time goal (solved on
frame 0, never re-solved). Quote the load (``uptime``) with the figures.

    .venv/bin/python examples/bench_live.py                       # all, about 2.5 min
    .venv/bin/python examples/bench_live.py --methods rh,rh/4 --frames 0:200   # rh/4: every 4th point
    .venv/bin/python examples/bench_live.py --methods replan --deadline-ms 100
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def _row(name: str, run, deadline_ms: float) -> str:
    lat = run.latency_s * 1e3
    p50, p95 = np.percentile(lat, [50, 95])
    ups = [u for u in run.goal_updates if not u["start_up"]]
    frames = [0] + [u["frame"] for u in ups] + [run.n_frames - 1]
    stamps = run.stamps
    gap = max(stamps[b] - stamps[a] for a, b in zip(frames[:-1], frames[1:]))
    age = run.live["max_goal_age_s"]
    return (f"{name:<14} {p50:7.2f} {p95:7.2f} {lat.max():8.2f} {run.deadline_misses:6d} "
            f"{len(ups):6d} {gap:8.2f} {age if age is not None else float('nan'):8.2f} "
            f"{run.summary['mean_vr']:8.4f} {run.summary['aggregate_reconstructed']:>10,}")


def main() -> None:
    """Parse the options, replay each method, print the tables."""
    from coverage_opt.interpolation import interpolate
    from coverage_opt.live import GoalPolicy, replay
    from problems import initial_poses, make_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="st,sv,rh,rl,replan")
    ap.add_argument("--frames", default=None, help="A:B (default: all 562)")
    ap.add_argument("--deadline-ms", type=float, default=30.0)
    ap.add_argument("--goal-every", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=33.0)
    ap.add_argument("--compare", default="rh,rh/2",
                    help="methods whose start-time-goal and offline runs are compared")
    ap.add_argument("--no-compare", action="store_true",
                    help="skip the offline and start-time-goal runs")
    args = ap.parse_args()
    scene = make_scene()
    print(f"load before: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    head = (f"{'run':<14} {'p50 ms':>7} {'p95 ms':>7} {'max ms':>8} {'miss':>6} "
            f"{'goals':>6} {'gap s':>8} {'age s':>8} {'mean VR':>8} {'recon':>10}")
    print(f"deadline {args.deadline_ms:g} ms, goal every {args.goal_every:g} s, "
          f"{args.rate:g} Hz, wall clock")
    print(head)
    runs = {}
    pol = GoalPolicy(every_s=args.goal_every)
    for m in args.methods.split(","):
        t0 = time.perf_counter()
        # "rh/4": rh scoring every 4th point (RecedingHorizon(point_stride=4))
        name, _, stride = m.partition("/")
        opts = {"point_stride": int(stride)} if stride else {}
        run = replay(scene, method=name, goal=pol, deadline_s=args.deadline_ms / 1e3,
                     rate=args.rate, frames=args.frames, **opts)
        runs[m] = run
        print(_row(m, run, args.deadline_ms), f"  ({time.perf_counter() - t0:.0f} s)",
              flush=True)
    for m in [] if args.no_compare else args.compare.split(","):
        name, _, stride = m.partition("/")
        opts = {"point_stride": int(stride)} if stride else {}
        fixed = replay(scene, method=name, goal=GoalPolicy(every_s=None),
                       deadline_s=args.deadline_ms / 1e3, rate=args.rate, frames=args.frames,
                       **opts)
        print(_row(f"{m} start-goal", fixed, args.deadline_ms), flush=True)
        n = fixed.n_frames
        if fixed.live["first_frame"] == 0:
            off = interpolate(scene, name, start=initial_poses(scene.wall), n_frames=n, **opts)
            print(f"{m + ' offline':<14} {'':>7} {'':>7} {'':>8} {'':>6} {'':>6} {'':>8} "
                  f"{'':>8} {off.summary['mean_vr']:8.4f} "
                  f"{off.summary['aggregate_reconstructed']:>10,}  (goal of frame {n - 1})",
                  flush=True)
    print(f"load after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()

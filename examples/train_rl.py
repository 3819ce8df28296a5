"""Evaluate (and optionally train) the rl interpolator on the default scenario.

    python examples/train_rl.py                       # evaluate the shipped policy
    python examples/train_rl.py --policy P.npz        # evaluate another policy
    python examples/train_rl.py --held-out 20         # also random held-out pairs
    python examples/train_rl.py --json OUT.json       # write the figures as JSON
    python examples/train_rl.py --policy coverage_opt/data/rl_policy_random.npz --held-out 20

The shipped policy was trained with ``coverage-opt train --steps 200000 --seed 0``
(see ``coverage_opt/data/rl_policy.json``). Everything printed is measured in this
run: the default scene (562 frames), Table 1 initial to goal poses, ``rl`` against
``st`` and ``sv``; inference time is the median of the per-frame decision times.
``rl_policy_random.npz`` is the generalist trained on random start and goal pairs
over scene seeds 0 to 3; ``--held-out`` draws pairs on scene seeds 100 to 104.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from coverage_opt.interpolation.base import run_interpolation
from coverage_opt.interpolation.registry import make_interpolator
from coverage_opt.rl.interpolator import RLInterpolator
from problems.scene import make_scene
from problems.table1 import goal_poses, initial_poses


def summary(run: dict) -> dict:
    s = run["summary"]
    return {k: s[k] for k in ("mean_vr", "aggregate_reconstructed", "goal_reached",
                              "goal_frame", "median_step_time_s", "illegal_actions")}


def default_scenario(policy) -> dict:
    scene = make_scene()
    start, goal = initial_poses(), goal_poses()
    out = {}
    for name in ("st", "sv", "rl"):
        interp = RLInterpolator(policy) if name == "rl" else make_interpolator(name)
        t0 = time.perf_counter()
        out[name] = summary(run_interpolation(interp, scene, start, goal))
        out[name]["run_time_s"] = time.perf_counter() - t0
    rl, sv, st = out["rl"], out["sv"], out["st"]
    out["ratios"] = {"vr_rl_over_sv": rl["mean_vr"] / sv["mean_vr"],
                     "vr_rl_over_st": rl["mean_vr"] / st["mean_vr"],
                     "recon_rl_over_sv": rl["aggregate_reconstructed"]
                     / sv["aggregate_reconstructed"]}
    return out


def held_out(policy, n: int, seed: int = 12345) -> dict:
    """Random start and goal pairs (and scene seeds) never used in training."""
    from coverage_opt.rl.env import random_pose_pair

    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        scene = make_scene(seed=int(100 + k % 5))
        start, goal = random_pose_pair(rng, 6, scene, scene.n_frames)
        rl = summary(run_interpolation(RLInterpolator(policy), scene, start, goal))
        sv = summary(run_interpolation(make_interpolator("sv"), scene, start, goal))
        rows.append({"rl": rl, "sv": sv})
    return {
        "pairs": n,
        "rl_goal_rate": float(np.mean([r["rl"]["goal_reached"] for r in rows])),
        "sv_goal_rate": float(np.mean([r["sv"]["goal_reached"] for r in rows])),
        "rl_mean_vr": float(np.mean([r["rl"]["mean_vr"] for r in rows])),
        "sv_mean_vr": float(np.mean([r["sv"]["mean_vr"] for r in rows])),
        "rl_vr_ge_sv": float(np.mean([r["rl"]["mean_vr"] >= r["sv"]["mean_vr"] for r in rows])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", help="policy .npz (default: the shipped one)")
    ap.add_argument("--held-out", type=int, default=0, metavar="N",
                    help="also evaluate on N random held-out start/goal pairs")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    res = {"default_scenario": default_scenario(args.policy)}
    for name in ("st", "sv", "rl"):
        r = res["default_scenario"][name]
        print(f"{name:>3}: mean VR {r['mean_vr']:.4f}  reconstructed {r['aggregate_reconstructed']}"
              f"  goal {r['goal_reached']} (frame {r['goal_frame']})"
              f"  median step {1e3 * r['median_step_time_s']:.3f} ms")
    ratios = res["default_scenario"]["ratios"]
    print("ratios: " + ", ".join(f"{k} {v:.3f}" for k, v in ratios.items()))
    if args.held_out:
        res["held_out"] = held_out(args.policy, args.held_out)
        print("held out:", json.dumps(res["held_out"]))
    if args.json:
        from coverage_opt.io import write_json

        write_json(args.json, res)


if __name__ == "__main__":
    main()

"""The pinhole camera against the paper's cone, on the built-in scene.

Prints, for a 1280 x 720 image with fx = fy = 512 (about 51 degrees either side
horizontally) against the default 35-degree cone:

- the (camera, point) pairs each sees at Table 1's initial and goal poses on a frame,
  and how many the cone sees that the image does not;
- the coverage kernel's time on ``--poses`` random wall poses x the frame's points in
  float32: the median of ``--repeat`` runs of each, and their ratio, taken in one run;
- the local goal of the frame with ``bnb`` under each camera.

Usage: python examples/bench_camera.py [--frame F] [--poses N] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from coverage_opt.geometry import CameraModel, PinholeCamera, optical_axis
from coverage_opt.goal import find_goal_poses
from coverage_opt.scoring import point_factors, visibility_terms
from coverage_opt.scoring.coverage import coverage_rows
from problems.instances import InstanceConfig
from problems.scenes import make_scene
from problems.table1 import goal_poses, initial_poses


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frame", type=int, default=561)
    ap.add_argument("--poses", type=int, default=54, help="poses of the kernel timing")
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args()

    scene = make_scene()
    f = scene.check_frame(args.frame)
    hd = PinholeCamera(fx=512.0, fy=512.0, cx=639.5, cy=359.5, width=1280, height=720)
    cone = CameraModel()
    print(f"load {os.getloadavg()[0]:.2f}; frame {f}, {scene.n_points} points; pinhole "
          f"1280 x 720, fx 512 against the 35-degree cone")
    for name, poses in (("Table 1 initial", initial_poses()), ("Table 1 goal", goal_poses())):
        p = scene.wall.place(poses, float(scene.wall_offset[f]))
        c, d = p[:, :3], optical_axis(p[:, 3], p[:, 4])
        vc, _ = visibility_terms(c, d, scene.points[f], scene.normals[f], cone)
        vp, _ = visibility_terms(c, d, scene.points[f], scene.normals[f], hd)
        print(f"{name}: seen pairs cone {vc.sum()}, pinhole {vp.sum()} "
              f"({vp.sum() / max(vc.sum(), 1):.2f}x), cone only {(vc & ~vp).sum()}")
    rng = np.random.default_rng(0)
    n = args.poses
    P = np.column_stack([rng.uniform(-150, 150, (n, 2)), np.zeros(n),
                         rng.uniform(-0.4, 0.4, (n, 2))])
    P = scene.wall.place(P, float(scene.wall_offset[f]))
    c, d = P[:, :3], optical_axis(P[:, 3], P[:, 4])
    pf = point_factors(scene.points[f], scene.normals[f], dtype=np.float32)
    times: dict[str, list[float]] = {"cone": [], "pinhole": []}
    for _ in range(args.repeat):  # alternated, so that load changes hit both alike
        for name, cam in (("cone", cone), ("pinhole", hd)):
            t0 = time.perf_counter()
            coverage_rows(c, d, pf, cam)
            times[name].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"coverage_rows {n} poses x {scene.n_points} points, float32, median of "
          f"{args.repeat}: cone {med['cone'] * 1e3:.3f} ms, pinhole {med['pinhole'] * 1e3:.3f} "
          f"ms, ratio {med['pinhole'] / med['cone']:.2f}")
    for cam in (cone, hd):
        t0 = time.perf_counter()
        g = find_goal_poses(scene, f, solver="bnb", config=InstanceConfig(camera=cam))
        print(f"local goal, bnb, {cam.model}: objective {g.objective_start:.4f} -> "
              f"{g.objective_goal:.4f} in {g.iterations} iterations, "
              f"{time.perf_counter() - t0:.1f} s")
    print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

"""
Interpolation: the VR score on the way to the goal
==================================================

Three interpolators move the six cameras from the Table 1 initial poses toward its
goal poses, one step per frame, on the first 150 frames of the scene: straight lines
(``st``), the best next planned step (``sv``) and the shipped reinforcement-learning
policy (``rl``, numpy inference only). The normalised VR score is measured on every
frame.

The shipped policy was trained for the full 562-frame run. On a 150-frame horizon the
action mask, which only allows moves that still leave time to reach every goal,
leaves it little freedom, so it trails here; ``examples/reproduce_paper.py`` compares
the methods on the whole scene.
"""

import matplotlib.pyplot as plt

from coverage_opt.interpolation import make_interpolator, run_interpolation
from problems import goal_poses, initial_poses, make_scene

scene = make_scene(frames=150, points=800, seed=0)
start, goal = initial_poses(scene.wall), goal_poses(scene.wall)

fig, ax = plt.subplots(figsize=(6.4, 3.6))
for method in ("st", "sv", "rl"):
    run = run_interpolation(make_interpolator(method), scene, start, goal, seed=0)
    s = run["summary"]
    print(f"{method}: mean VR {s['mean_vr']:.4f}, final pose error "
          f"{s['final_pose_error']:.3f}")
    ax.plot(run["vr"], label=f"{method} (mean {s['mean_vr']:.3f})")
ax.set(xlabel="frame", ylabel="normalised VR score", title="VR score per frame")
ax.legend()
plt.show()

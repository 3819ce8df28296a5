"""
Coverage of one frame
=====================

How many of the six cameras of the paper's Table 1 see each tissue point of the
first frame, and which points are reconstructable (coverage values summing to at
least 2).
"""

import matplotlib.pyplot as plt

from coverage_opt.geometry import optical_axis
from coverage_opt.scoring import coverage_matrix
from problems import initial_poses, make_scene

scene = make_scene(frames=1, points=2500, seed=0)
frame = scene.frame(0)
poses = initial_poses(scene.wall, float(frame["wall_offset"]))

# a[i, j]: coverage value of camera i's current pose for point j
a = coverage_matrix(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]),
                    frame["points"], frame["normals"])
seen_by = (a > 0).sum(axis=0)
reconstructable = a.sum(axis=0) >= 2
print(f"{reconstructable.sum()} of {scene.n_points} points reconstructable")

fig, ax = plt.subplots(figsize=(6.4, 5.4))
pts = frame["points"]
sc = ax.scatter(pts[:, 0], pts[:, 1], c=seen_by, cmap="viridis", s=9, vmin=0, vmax=6)
ax.scatter(pts[reconstructable, 0], pts[reconstructable, 1], s=22, facecolors="none",
           edgecolors="red", linewidths=0.5, label="reconstructable")
ax.scatter(poses[:, 0], poses[:, 1], marker="^", s=80, c="black", label="cameras")
tip = frame["tool_tip"]
ax.scatter([tip[0]], [tip[1]], marker="x", s=90, c="orange", label="tool tip")
fig.colorbar(sc, ax=ax, label="cameras that see the point")
ax.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal",
       title="Frame 0, Table 1 initial poses")
ax.legend(loc="lower left", fontsize=8)
plt.show()

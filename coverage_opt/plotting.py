"""Figures of interpolation runs, after the paper's Fig. 4 to 10 and A.1.

Imported only by the ``plot`` command and the examples: it loads matplotlib with
the non-interactive Agg back-end. Every function takes run objects
(``coverage-opt/run@1`` dicts) and writes one PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from coverage_opt.geometry import CameraModel, optical_axis  # noqa: E402
from coverage_opt.scoring import coverage_matrix, tool_weights  # noqa: E402

__all__ = ["plot_runs", "fig_actions", "fig_step_times", "fig_vr", "fig_scores",
           "fig_scene", "fig_weight_vs_ovr", "fig_reconstructed", "fig_trajectories",
           "FIGURES"]

_DPI = 110
_COMPONENTS = ("x [mm]", "y [mm]", "z [mm]", "Q_X [rad]", "Q_Y [rad]")


def _colors(n):
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _save(fig, path):
    from coverage_opt.io import atomic_write

    path = Path(path)
    try:  # atomically, so a failed plot never leaves half a PNG behind
        atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=_DPI,
                                                  bbox_inches="tight"), binary=True)
    finally:
        plt.close(fig)
    return path


def _hbox(ax, data, **kw):
    """Horizontal box plot (``orientation`` since matplotlib 3.10, ``vert`` before)."""
    major, minor = (int(v) for v in matplotlib.__version__.split(".")[:2])
    kw.update({"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False})
    return ax.boxplot(data, **kw)


def _labels(runs):
    return [r["method"] for r in runs]


def fig_actions(runs, path):
    """Fig. 4: the action chosen on every frame, one panel per method.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_actions([run], Path(tmp) / "fig4.png").name
    'fig4.png'
    """
    n_c = int(np.asarray(runs[0]["poses"]).shape[1])
    n_a = n_c * 8
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs) + 1, 6), sharey=True,
                             squeeze=False)
    cmap = plt.get_cmap("turbo", n_a)
    sc = None
    for ax, run in zip(axes[0], runs, strict=True):
        a = np.asarray(run["actions"])
        f = np.arange(len(a))
        moved = a >= 0
        sc = ax.scatter(a[moved], f[moved], c=a[moved], cmap=cmap, vmin=-0.5, vmax=n_a - 0.5,
                        s=6, marker="s", linewidths=0)
        if (~moved).any():
            ax.scatter(np.full((~moved).sum(), -1), f[~moved], c="0.6", s=6, marker="s",
                       linewidths=0, label="no action")
            ax.legend(loc="lower right", fontsize=7)
        ax.set_title(run["method"])
        ax.set_xlabel("action a_ik (camera i, move k)")
        ax.set_xticks(np.arange(0, n_a, 8) + 3.5, [f"cam {i + 1}" for i in range(n_c)],
                      fontsize=7, rotation=90)
        for b in range(0, n_a + 1, 8):
            ax.axvline(b - 0.5, color="0.85", lw=0.6, zorder=0)
        ax.set_xlim(-1.5, n_a - 0.5)
        ax.invert_yaxis()
    axes[0, 0].set_ylabel("frame (iteration)")
    cb = fig.colorbar(sc, ax=axes[0].tolist(), pad=0.01)
    cb.set_label("action index (camera * 8 + move: +x -x +y -y +QX -QX +QY -QY)")
    fig.suptitle("Selected actions per frame (cf. paper Fig. 4)")
    return _save(fig, path)


def fig_step_times(runs, path):
    """Fig. 5: distributions of the per-step time, per method and on one log axis.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_step_times([run], Path(tmp) / "fig5.png").name
    'fig5.png'
    """
    ms = [np.maximum(np.asarray(r["step_time_s"]) * 1e3, 1e-4) for r in runs]
    cols = _colors(len(runs))
    fig = plt.figure(figsize=(3.0 * len(runs) + 1, 6))
    gs = fig.add_gridspec(2, len(runs), height_ratios=[1, 1.2])
    for i, (t, run) in enumerate(zip(ms, runs, strict=True)):
        ax = fig.add_subplot(gs[0, i])
        ax.hist(t, bins=40, color=cols[i], alpha=0.8)
        ax.set_title(f"{run['method']}: median {np.median(t):.3g} ms", fontsize=9)
        ax.set_xlabel("time per step [ms]")
    ax = fig.add_subplot(gs[1, :])
    pos = np.arange(len(runs))
    bp = _hbox(ax, ms, positions=pos, widths=0.5, showfliers=False,
                    patch_artist=True)
    for patch, c in zip(bp["boxes"], cols, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    rng = np.random.default_rng(0)
    for i, t in enumerate(ms):  # the rain: every step, jittered below its box
        ax.scatter(t, i - 0.35 + 0.1 * rng.standard_normal(len(t)), s=2, color=cols[i],
                   alpha=0.3)
    ax.set_yticks(pos, _labels(runs))
    ax.set_xscale("log")
    ax.set_xlabel("time per step [ms], log scale")
    fig.suptitle("Per-step time of the interpolators (cf. paper Fig. 5)")
    fig.tight_layout()
    return _save(fig, path)


def fig_vr(runs, path):
    """Fig. 6: normalised VR score on every frame and its distribution.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_vr([run], Path(tmp) / "fig6.png").stat().st_size > 0
    True
    """
    cols = _colors(len(runs))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2), width_ratios=[3, 1])
    for run, c in zip(runs, cols, strict=True):
        vr = np.asarray(run["vr"])
        ax.plot(vr, color=c, lw=1, label=f"{run['method']} (mean {vr.mean():.3f})")
        gf = run["summary"].get("goal_frame")
        if gf is not None:
            ax.axvline(gf, color=c, ls=":", lw=1)
    ax.set_xlabel("frame")
    ax.set_ylabel("normalised VR score  sum_j O_VR / (N_P N_C)")
    ax.legend(fontsize=8)
    ax.set_title("VR per frame (dotted: all goals reached)")
    bp = _hbox(bx, [np.asarray(r["vr"]) for r in runs], patch_artist=True,
                    showfliers=False)
    for patch, c in zip(bp["boxes"], cols, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    bx.set_yticks(np.arange(1, len(runs) + 1), _labels(runs))
    bx.set_xlabel("normalised VR score")
    bx.set_title("distribution")
    fig.suptitle("Visibility (VR) scores (cf. paper Fig. 6)")
    fig.tight_layout()
    return _save(fig, path)


def fig_scores(runs, path):
    """Fig. 7: the four normalised scores V, R, VR and W per method.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_scores([run], Path(tmp) / "fig7.png").name
    'fig7.png'
    """
    keys = [("v", "V score", "tab:green"), ("r", "R score", "tab:orange"),
            ("vr", "VR score", "tab:blue"), ("w", "W score", "tab:pink")]
    fig, axes = plt.subplots(1, 4, figsize=(14, 0.6 * len(runs) + 2.4), sharey=True)
    for ax, (k, title, c) in zip(axes, keys, strict=True):
        bp = _hbox(ax, [np.asarray(r[k]) for r in runs], patch_artist=True,
                        showfliers=True, flierprops={"markersize": 2})
        for patch in bp["boxes"]:
            patch.set_facecolor(c)
            patch.set_alpha(0.6)
        ax.set_title(f"normalised {title}")
        ax.set_xlabel("score")
    axes[0].set_yticks(np.arange(1, len(runs) + 1), _labels(runs))
    fig.suptitle("Normalised V, R, VR and W scores over all frames (cf. paper Fig. 7)")
    fig.tight_layout()
    return _save(fig, path)


def _cone(ax, pose, color, fov, length=55.0):
    c = np.asarray(pose[:3])
    d = optical_axis(pose[3], pose[4])
    a = np.cross(d, [1.0, 0, 0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(d, [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    r = length * np.tan(fov)
    t = np.linspace(0, 2 * np.pi, 25)
    ring = c + length * d + r * (np.outer(np.cos(t), a) + np.outer(np.sin(t), b))
    ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color=color, lw=1)
    for k in range(0, 24, 6):
        ax.plot(*np.stack([c, ring[k]]).T, color=color, lw=1)
    ax.scatter(*c, color=color, s=12)


def fig_scene(scene, runs, path, frame=0, fov=None):
    """Fig. 8: the scene, the breathing wall and the camera cones (start green, goal
    red).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_scene(scene, [run], Path(tmp) / "fig8.png").name
    'fig8.png'
    """
    if fov is None:
        fov = CameraModel().fov_half
    fig = plt.figure(figsize=(9, 7.5))
    ax = fig.add_subplot(projection="3d")
    p = scene.points[frame][::3]
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=p[:, 2], cmap="copper", s=2, alpha=0.8)
    g = np.linspace(-200, 200, 41)
    X, Y = np.meshgrid(g, g)
    inside = X**2 + Y**2 <= scene.wall.radius**2
    Z = np.full_like(X, np.nan)
    Z[inside] = scene.wall.height(X[inside], Y[inside], float(scene.wall_offset[frame]))
    ax.plot_surface(X, Y, Z, color="tab:green", alpha=0.12, linewidth=0)
    start = scene.wall.place(np.asarray(runs[0]["start"]), float(scene.wall_offset[frame]))
    goal = scene.wall.place(np.asarray(runs[0]["goal"]), float(scene.wall_offset[frame]))
    for i, (s, gl) in enumerate(zip(start, goal, strict=True)):
        _cone(ax, s, "green", fov)
        _cone(ax, gl, "red", fov)
        ax.text(*s[:3] + [0, 0, 12], str(i + 1), color="darkgreen", fontsize=8)
    tip = scene.tool_tip[frame]
    ax.scatter(*tip, color="blue", s=40, marker="*", label="tool tip")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_zlim(0, 300)
    ax.view_init(elev=24, azim=-60)
    ax.legend(loc="upper left")
    ax.set_title(f"Scene frame {frame}: wall (green surface), start cones (green), "
                 "goal cones (red)", fontsize=10)
    return _save(fig, path)


def _point_terms(scene, run, frame, eps=10.0):
    poses = np.asarray(run["poses"][frame])
    A = coverage_matrix(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]),
                        scene.points[frame], scene.normals[frame])
    return A.sum(axis=0), tool_weights(scene.points[frame], scene.tool_tip[frame], eps)


def fig_weight_vs_ovr(scene, runs, path, frame=222):
    """Fig. 9: heat map of point weight W(p_j) against O_VR(p_j) on one frame.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_weight_vs_ovr(scene, [run], Path(tmp) / "fig9.png", frame=5).name
    'fig9.png'
    """
    fig, axes = plt.subplots(1, len(runs), figsize=(3.4 * len(runs) + 1, 3.8), sharey=True,
                             squeeze=False)
    n_c = int(np.asarray(runs[0]["poses"]).shape[1])
    terms = [_point_terms(scene, r, frame) for r in runs]
    wmax = max(float(t[1].max()) for t in terms)
    h = None
    for ax, run, (o, w) in zip(axes[0], runs, terms, strict=True):
        h = ax.hist2d(w, o, bins=[30, 30], range=[[0, wmax], [0, n_c]], cmap="viridis",
                      norm=LogNorm(vmin=1))
        ax.axhline(2.0, color="w", lw=0.8, ls="--")
        ax.set_title(f"{run['method']}", fontsize=10)
        ax.set_xlabel("weight W(p_j) [1/mm]")
    axes[0, 0].set_ylabel("O_VR(p_j) (dashed: reconstructed at 2)")
    fig.colorbar(h[3], ax=axes[0].tolist(), label="points")
    fig.suptitle(f"Weight versus visibility of every point, frame {frame} (cf. paper Fig. 9)",
                 y=1.02)
    return _save(fig, path)


def fig_reconstructed(scene, runs, path, frame=222):
    """Fig. 10: reconstructed points (red) on one frame, and their count per frame.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_reconstructed(scene, [run], Path(tmp) / "fig10.png", frame=5).name
    'fig10.png'
    """
    cols = _colors(len(runs))
    fig = plt.figure(figsize=(3.4 * len(runs) + 1, 7))
    gs = fig.add_gridspec(2, len(runs), height_ratios=[1.3, 1])
    p = scene.points[frame]
    for i, run in enumerate(runs):
        ax = fig.add_subplot(gs[0, i])
        o, _ = _point_terms(scene, run, frame)
        rec = o >= 2.0 - 1e-9
        ax.scatter(p[~rec, 0], p[~rec, 1], s=2, color="0.75")
        ax.scatter(p[rec, 0], p[rec, 1], s=2, color="red")
        ax.set_aspect("equal")
        ax.set_title(f"{run['method']}: {int(rec.sum())} of {len(rec)}", fontsize=9)
        ax.set_xlabel("x [mm]")
        if i == 0:
            ax.set_ylabel("y [mm]")
    ax = fig.add_subplot(gs[1, :])
    for run, c in zip(runs, cols, strict=True):
        ax.plot(run["reconstructed"], color=c, lw=1,
                label=f"{run['method']} (total {run['summary']['aggregate_reconstructed']:,})")
    ax.axvline(frame, color="0.5", ls=":")
    ax.set_xlabel("frame")
    ax.set_ylabel("reconstructed points")
    ax.legend(fontsize=8)
    fig.suptitle(f"Reconstructed points (red, seen by two cameras), frame {frame} "
                 "(cf. paper Fig. 10)")
    fig.tight_layout()
    return _save(fig, path)


def fig_trajectories(runs, path):
    """Fig. A.1: every pose component of every camera over frames, normalised to
    [0, 1] per component; shaded: each method's normalised VR score.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig_trajectories([run], Path(tmp) / "figA1.png").name
    'figA1.png'
    """
    P = [np.asarray(r["poses"]) for r in runs]
    n_c = P[0].shape[1]
    allp = np.concatenate([p.reshape(-1, 5) for p in P])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = np.where(hi - lo > 1e-12, hi - lo, 1.0)
    cols = _colors(len(runs))
    fig, axes = plt.subplots(5, n_c, figsize=(2.6 * n_c, 9), sharex=True, sharey=True,
                             squeeze=False)
    for k in range(5):
        for i in range(n_c):
            ax = axes[k, i]
            for p, run, c in zip(P, runs, cols, strict=True):
                f = np.arange(p.shape[0])
                ax.fill_between(f, 0, run["vr"], color=c, alpha=0.08, lw=0)
                ax.plot(f, (p[:, i, k] - lo[k]) / span[k], color=c, lw=1,
                        label=run["method"])
            if k == 0:
                ax.set_title(f"camera {i + 1}")
            if i == 0:
                ax.set_ylabel(f"{_COMPONENTS[k]}\n[{lo[k]:.3g}, {hi[k]:.3g}]", fontsize=8)
            if k == 4:
                ax.set_xlabel("frame")
    axes[0, 0].set_ylim(0, 1)
    axes[0, -1].legend(fontsize=7, loc="upper right")
    fig.suptitle("Camera trajectories, normalised per component (range at left); "
                 "shaded: VR score (cf. paper Fig. A.1)")
    fig.tight_layout()
    return _save(fig, path)


#: file name of each figure
FIGURES = {
    "fig4": "fig4_actions.png", "fig5": "fig5_step_times.png", "fig6": "fig6_vr.png",
    "fig7": "fig7_scores.png", "fig8": "fig8_scene.png", "fig9": "fig9_weight_vs_ovr.png",
    "fig10": "fig10_reconstructed.png", "figA1": "figA1_trajectories.png",
}


def plot_runs(runs, scene, out_dir, frame: int | None = None,
              progress: bool = False) -> list[Path]:
    """Write every figure for ``runs`` (run@1 dicts) into the folder ``out_dir``.

    Parameters
    ----------
    runs : list of dict
    scene : problems.scene.Scene
        The scene the runs were made on (Fig. 8, 9, 10 need its points).
    out_dir : path-like
        An existing folder.
    frame : int, optional
        Frame of Fig. 9 and 10 (default 222 as in the paper, or the last frame of
        shorter runs).
    progress : bool
        A progress bar over the figures on stderr.

    Returns
    -------
    list of Path

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> from problems import goal_poses, initial_poses, make_scene
    >>> scene = make_scene(frames=12, points=100)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     [p.name for p in plot_runs([run], scene, tmp)][:2]
    ['fig4_actions.png', 'fig5_step_times.png']
    """
    out = Path(out_dir)
    n_f = min(int(r["n_frames"]) for r in runs)
    f = min(222, n_f - 1) if frame is None else int(frame)
    jobs = [
        lambda: fig_actions(runs, out / FIGURES["fig4"]),
        lambda: fig_step_times(runs, out / FIGURES["fig5"]),
        lambda: fig_vr(runs, out / FIGURES["fig6"]),
        lambda: fig_scores(runs, out / FIGURES["fig7"]),
        lambda: fig_scene(scene, runs, out / FIGURES["fig8"]),
        lambda: fig_weight_vs_ovr(scene, runs, out / FIGURES["fig9"], f),
        lambda: fig_reconstructed(scene, runs, out / FIGURES["fig10"], f),
        lambda: fig_trajectories(runs, out / FIGURES["figA1"]),
    ]
    if progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc="plot", unit="figure")
    return [job() for job in jobs]

"""An interactive 3-D viewer of interpolation runs: one self-contained HTML page.

The page shows, on the frames of a run, the tissue cloud coloured by how many cameras
see each point (reconstructable points, ``sum_i A[i, j] >= 2``, drawn large and
opaque, the others small and faint), the wall (the sphere patch over the cameras'
bounds, breathing with the frame), every camera's view cone, the tool tip and the
goal poses; a frame slider with a play button; the VR and reconstructed-points curves
of every run with a marker at the current frame; and a drop-down that switches
between runs. plotly's JavaScript is inlined, so the page makes no network request.

Only this module imports plotly (the ``[plot]`` extra). Everything the page draws is
computed here, in numpy; the page's script only swaps arrays when the frame or the
run changes. To keep the page small, the slider visits every k-th frame (at most
``max_frames`` of them, the last frame always included) and at most ``max_points``
points of the cloud are drawn; the counts and the reconstructable flags are computed
on the whole cloud.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, optical_axis, rotation_matrix

__all__ = ["RunView", "GoalView", "sample_frames", "point_terms", "cone_vertices",
           "view_data", "render_html", "write_view", "MAX_FRAMES", "MAX_POINTS"]

#: Default cap on the frames the slider visits.
MAX_FRAMES = 150
#: Default cap on the cloud points drawn per frame.
MAX_POINTS = 4000
_RIM = 16  # cone rim vertices
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")


@dataclass
class RunView:
    """A run to show: a label, its ``coverage-opt/run@1`` object and where it came
    from (named in errors).

    Examples
    --------
    >>> RunView("st", {"method": "st"}, source="st.json").label
    'st'
    """

    label: str
    run: dict
    source: str | None = None


@dataclass
class GoalView:
    """Goal poses to show beside the runs: a label and poses (N_C, 5).

    Examples
    --------
    >>> from problems.table1 import goal_poses
    >>> GoalView("table 1", goal_poses()).poses.shape
    (6, 5)
    """

    label: str
    poses: np.ndarray = field(repr=False)


def sample_frames(n_frames: int, max_frames: int = MAX_FRAMES) -> tuple[list[int], int]:
    """Every k-th frame, at most ``max_frames`` of them and the last one always.

    Returns the frames and k.

    Examples
    --------
    >>> frames, k = sample_frames(562, 150)
    >>> k, len(frames), frames[:3], frames[-2:]
    (4, 142, [0, 4, 8], [560, 561])
    >>> sample_frames(5, 150)
    ([0, 1, 2, 3, 4], 1)
    """
    if n_frames < 1:
        raise InvalidParameterError(f"need at least one frame, got {n_frames}")
    if max_frames < 2:
        raise InvalidParameterError(f"max_frames must be >= 2, got {max_frames}")
    # k such that range(0, n, k) plus the last frame holds at most max_frames frames
    k = max(1, math.ceil((n_frames - 1) / (max_frames - 1)))
    frames = list(range(0, n_frames, k))
    if frames[-1] != n_frames - 1:
        frames.append(n_frames - 1)
    return frames, k


def point_terms(poses, points, normals, camera: CameraModel = CameraModel()):
    """Per point: how many cameras see it (V) and whether it is reconstructable.

    Reconstructable means ``sum_i R[i, j] V[i, j] >= 2``, the rule of the run files'
    ``reconstructed`` series.

    Examples
    --------
    >>> import numpy as np
    >>> poses = np.array([[-60.0, 0, 280, 0, 0], [60.0, 0, 280, 0, 0]])
    >>> count, recon = point_terms(poses, [[0.0, 0, 0]], [[0.0, 0, 1]])
    >>> count.tolist(), recon.tolist()
    ([2], [True])
    """
    from coverage_opt.scoring import visibility_terms

    poses = np.asarray(poses, dtype=float)
    V, R = visibility_terms(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]),
                            points, normals, camera)
    return V.sum(axis=0).astype(np.int64), (R * V).sum(axis=0) >= 2.0 - 1e-9


def cone_vertices(poses, fov_half: float, length: float = 60.0, rim: int = _RIM):
    """Apex and rim of each camera's view cone, shape (N_C, 1 + rim, 3).

    The rim is the circle at ``length`` mm along the optical axis, of radius
    ``length * tan(fov_half)``, in the camera frame's x-y plane.

    Examples
    --------
    >>> import numpy as np
    >>> v = cone_vertices(np.array([[0.0, 0, 280, 0, 0]]), np.pi / 4, length=10.0, rim=4)
    >>> v.shape, v[0, 0].tolist(), np.round(v[0, 1], 6).tolist()
    ((1, 5, 3), [0.0, 0.0, 280.0], [10.0, 0.0, 270.0])
    """
    p = np.asarray(poses, dtype=float)
    rot = rotation_matrix(p[:, 3], p[:, 4])  # camera to world; the camera looks along -z
    t = np.linspace(0.0, 2.0 * np.pi, rim, endpoint=False)
    r = length * np.tan(fov_half)
    local = np.stack([r * np.cos(t), r * np.sin(t), np.full(rim, -length)], axis=1)
    ring = p[:, None, :3] + np.einsum("cij,kj->cki", rot, local)
    return np.concatenate([p[:, None, :3], ring], axis=1)


def _b64(arr) -> str:
    return base64.b64encode(np.ascontiguousarray(arr).tobytes()).decode("ascii")


def _round(arr, digits: int = 2):
    return np.round(np.asarray(arr, dtype=float), digits).tolist()


def _goal_lines(poses, fov_half, length):
    """Cone outlines of goal poses as one polyline with None breaks: x, y, z lists."""
    v = cone_vertices(poses, fov_half, length)
    xs, ys, zs = [], [], []
    for cone in v:
        apex, ring = cone[0], cone[1:]
        segs = [np.vstack([ring, ring[:1]])]
        segs += [np.stack([apex, ring[k]]) for k in range(0, len(ring), len(ring) // 4)]
        for seg in segs:
            for a, lst in zip(seg.T, (xs, ys, zs)):
                lst.extend(np.round(a, 2).tolist())
                lst.append(None)
    return xs, ys, zs


def view_data(runs, scene, goals=(), *, max_frames: int = MAX_FRAMES,
              max_points: int = MAX_POINTS, camera: CameraModel = CameraModel(),
              cone_length: float = 60.0, progress: bool = False, check: bool = True) -> dict:
    """Everything the page draws, as a JSON-ready dict.

    Parameters
    ----------
    runs : list of RunView
    scene : problems.scene.Scene
        The scene the runs were made on.
    goals : list of GoalView
    max_frames, max_points : int
        Caps on the frames the slider visits and on the cloud points drawn.
    camera : CameraModel
        View cone half-angle and depth range (the runs' camera).
    cone_length : float
        Drawn length of the view cones (mm).
    progress : bool
        A progress bar on stderr.
    check : bool
        Refuse a scene that does not reproduce a run's ``reconstructed`` series on the
        frames shown (the wrong scene would draw a wrong picture).

    Examples
    --------
    >>> from problems.scene import make_scene
    >>> from problems.table1 import goal_poses, initial_poses
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> scene = make_scene(frames=6, points=50)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> data = view_data([RunView("st", run)], scene)
    >>> data["frames"], data["n_points_shown"]
    ([0, 1, 2, 3, 4, 5], 50)
    """
    if not runs:
        raise InvalidParameterError("nothing to view: give at least one run")
    if max_points < 1:
        raise InvalidParameterError(f"max_points must be >= 1, got {max_points}")
    n_f = max(int(r.run["n_frames"]) for r in runs)
    if scene.n_frames < n_f:
        raise InvalidParameterError(f"the scene has {scene.n_frames} frames but run "
                                    f"{runs[0].label!r} has {n_f}")
    frames, k = sample_frames(n_f, max_frames)
    n_p = scene.n_points
    idx = (np.arange(n_p) if n_p <= max_points
           else np.unique(np.linspace(0, n_p - 1, max_points).round().astype(np.int64)))
    pts = scene.points[frames][:, idx, :]
    # positions travel as int16 in units of `quant` mm (0.1 mm on the default scene)
    extent = float(np.max(np.abs(pts))) if pts.size else 1.0
    quant = max(0.1, extent / 32000.0)
    cloud = [_b64(np.rint(pts[i] / quant).astype("<i2").reshape(-1))
             for i in range(len(frames))]

    bound = scene.wall.bound
    g = np.linspace(-bound, bound, 25)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= scene.wall.radius**2
    base = np.full(gx.shape, np.nan)
    base[inside] = scene.wall.height(gx[inside], gy[inside], 0.0)

    steps = [(ri, fi) for ri in range(len(runs)) for fi in range(len(frames))]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(steps), desc="view", unit="frame")
    run_out = []
    try:
        for r in runs:
            poses_all = np.asarray(r.run["poses"], dtype=float)
            n_run = poses_all.shape[0]
            n_c = poses_all.shape[1]
            counts, cams, cones = [], [], []
            recon_full = []
            for f in frames:
                fr = min(f, n_run - 1)  # a shorter run keeps its last poses
                poses = poses_all[fr]
                count, recon = point_terms(poses, scene.points[f], scene.normals[f], camera)
                if check and fr == f:
                    want = int(r.run["reconstructed"][f])
                    got = int(np.count_nonzero(recon))
                    if got != want:
                        msg = (f"the scene does not match the run: frame {f} has {want} "
                               f"reconstructed points in the run file but {got} on this "
                               "scene; pass the run's scene with --scene")
                        raise InvalidParameterError(f"{r.source or r.label}: {msg}")
                recon_full.append(int(np.count_nonzero(recon)))
                # low 7 bits: cameras seeing the point; bit 7: reconstructable
                code = np.minimum(count[idx], 127).astype(np.uint8) | (recon[idx] * 128).astype(
                    np.uint8)
                counts.append(_b64(code))
                cams.append(_round(poses[:, :3]))
                cones.append(_round(cone_vertices(poses, camera.fov_half, cone_length)))
                if bar is not None:
                    bar.update(1)
            goal = scene.wall.place(np.asarray(r.run["goal"], dtype=float),
                                    float(scene.wall_offset[n_run - 1]))
            s = r.run["summary"]
            run_out.append({
                "label": r.label,
                "method": r.run.get("method", "?"),
                "n_frames": n_run,
                "n_cameras": n_c,
                "codes": counts,
                "cams": cams,
                "cones": cones,
                "goal": _goal_lines(goal, camera.fov_half, cone_length),
                "goal_cams": _round(goal[:, :3]),
                "reconstructed_shown": recon_full,
                "vr": _round(r.run["vr"], 5),
                "reconstructed": [int(v) for v in r.run["reconstructed"]],
                "summary": {key: s.get(key) for key in (
                    "mean_vr", "aggregate_reconstructed", "goal_reached", "goal_frame",
                    "final_pose_error")},
            })
    finally:
        if bar is not None:
            bar.close()
    goal_out = []
    for gv in goals:
        p = np.asarray(gv.poses, dtype=float)
        goal_out.append({"label": gv.label, "lines": _goal_lines(p, camera.fov_half,
                                                                 cone_length),
                         "cams": _round(p[:, :3])})
    return {
        "scene": {"name": scene.name, "n_frames": scene.n_frames, "n_points": n_p,
                  "d_m": round(float(scene.d_m), 3)},
        "frames": frames,
        "every": k,
        "n_points_shown": int(len(idx)),
        "quant": quant,
        "cloud": cloud,
        "tool_tip": _round(scene.tool_tip[frames]),
        "wall": {"x": _round(g), "y": _round(g),
                 "base": [[None if np.isnan(v) else round(float(v), 2) for v in row]
                          for row in base],
                 "offset": _round(scene.wall_offset[frames], 3)},
        "max_cameras": max(rr["n_cameras"] for rr in run_out),
        "runs": run_out,
        "goals": goal_out,
        "palette": list(_PALETTE),
    }


def _count_colorscale(n_c: int):
    """A stepped colour scale over the counts 0..n_c (0: grey)."""
    from plotly.colors import sample_colorscale

    colours = ["#c8c8c8"] + sample_colorscale("Viridis", [i / max(n_c - 1, 1)
                                                          for i in range(n_c)])
    scale = []
    for i, c in enumerate(colours):
        scale += [[i / (n_c + 1), c], [(i + 1) / (n_c + 1), c]]
    return scale


def _figures(data: dict):
    """The initial 3-D and curve figures (validated by plotly), as JSON text."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    n_c = data["max_cameras"]
    w = data["wall"]
    scene3d = go.Figure()
    scene3d.add_trace(go.Surface(x=w["x"], y=w["y"], z=w["base"], opacity=0.15,
                                 colorscale=[[0, "#6a9f6a"], [1, "#6a9f6a"]],
                                 showscale=False, name="wall", showlegend=True,
                                 hoverinfo="skip"))
    for name, size, opacity in (("reconstructable", 3.2, 1.0),
                                ("not reconstructable", 1.8, 0.45)):
        scene3d.add_trace(go.Scatter3d(
            x=[], y=[], z=[], mode="markers", name=name, opacity=opacity,
            marker={"size": size, "color": [], "coloraxis": "coloraxis"},
            hovertemplate="x %{x:.1f}<br>y %{y:.1f}<br>z %{z:.1f}<br>"
                          "cameras seeing: %{marker.color}<extra>" + name + "</extra>"))
    scene3d.add_trace(go.Mesh3d(x=[], y=[], z=[], i=[], j=[], k=[], opacity=0.35,
                                name="view cones", showlegend=True, hoverinfo="skip",
                                flatshading=True))
    scene3d.add_trace(go.Scatter3d(x=[], y=[], z=[], mode="markers+text", name="cameras",
                                   text=[], textposition="top center",
                                   marker={"size": 5, "color": [], "symbol": "square"}))
    scene3d.add_trace(go.Scatter3d(x=[], y=[], z=[], mode="markers", name="tool tip",
                                   marker={"size": 7, "color": "red", "symbol": "diamond"}))
    scene3d.add_trace(go.Scatter3d(x=[], y=[], z=[], mode="lines", name="goal of the run",
                                   line={"color": "#d62728", "width": 2, "dash": "dash"},
                                   hoverinfo="skip"))
    for i, gl in enumerate(data["goals"]):
        x, y, z = gl["lines"]
        scene3d.add_trace(go.Scatter3d(x=x, y=y, z=z, mode="lines",
                                       name=f"goal: {gl['label']}", hoverinfo="skip",
                                       line={"color": _PALETTE[(i + 4) % len(_PALETTE)],
                                             "width": 3}))
    scene3d.update_layout(
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        uirevision="keep",
        legend={"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.7)"},
        coloraxis={"colorscale": _count_colorscale(n_c), "cmin": -0.5, "cmax": n_c + 0.5,
                   "colorbar": {"title": {"text": "cameras<br>seeing"},
                                "tickvals": list(range(n_c + 1)), "len": 0.6}},
        scene={"aspectmode": "data",
               "xaxis": {"title": {"text": "x [mm]"}}, "yaxis": {"title": {"text": "y [mm]"}},
               "zaxis": {"title": {"text": "z [mm]"}},
               "camera": {"eye": {"x": 1.35, "y": -1.35, "z": 0.75}}},
    )

    curves = make_subplots(rows=1, cols=2, subplot_titles=("normalised VR score",
                                                           "reconstructed points"))
    for i, r in enumerate(data["runs"]):
        colour = _PALETTE[i % len(_PALETTE)]
        x = list(range(len(r["vr"])))
        curves.add_trace(go.Scatter(x=x, y=r["vr"], mode="lines", name=r["label"],
                                    legendgroup=r["label"], line={"color": colour}), 1, 1)
        curves.add_trace(go.Scatter(x=x, y=r["reconstructed"], mode="lines", name=r["label"],
                                    legendgroup=r["label"], showlegend=False,
                                    line={"color": colour}), 1, 2)
    for col in (1, 2):  # the current-frame markers, one point per run, last in the list
        curves.add_trace(go.Scatter(x=[], y=[], mode="markers", showlegend=False,
                                    name="current frame", hoverinfo="x+y",
                                    marker={"size": 10, "color": [], "symbol": "circle",
                                            "line": {"width": 1.5, "color": "black"}}),
                         1, col)
    curves.update_xaxes(title_text="frame")
    curves.update_layout(margin={"l": 50, "r": 10, "t": 45, "b": 40}, height=300,
                         legend={"orientation": "h", "y": -0.25},
                         shapes=[{"type": "line", "xref": x, "yref": f"{y} domain",
                                  "x0": 0, "x1": 0, "y0": 0, "y1": 1,
                                  "line": {"color": "black", "width": 1, "dash": "dot"}}
                                 for x, y in (("x", "y"), ("x2", "y2"))])
    return scene3d.to_json(), curves.to_json()


def _script_json(obj) -> str:
    # inside <script>: "</" would end the element; "\u2028" and "\u2029" are fine in JSON
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def render_html(data: dict, title: str = "coverage-opt view") -> str:
    """The page for :func:`view_data`'s output, plotly's JavaScript inlined.

    Examples
    --------
    >>> from problems.scene import make_scene
    >>> from problems.table1 import goal_poses, initial_poses
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> scene = make_scene(frames=3, points=40)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> page = render_html(view_data([RunView("st", run)], scene))
    >>> page.startswith("<!DOCTYPE html>"), "<script src=" in page
    (True, False)
    """
    from plotly.offline import get_plotlyjs

    fig3d, figcurves = _figures(data)
    return _PAGE.format(
        title=html.escape(title),
        plotlyjs=get_plotlyjs().replace("</script", "<\\/script"),
        data=_script_json(data), fig3d=fig3d.replace("</", "<\\/"),
        figcurves=figcurves.replace("</", "<\\/"), app=_APP)


def write_view(path, runs, scene, goals=(), *, title: str | None = None, **options) -> dict:
    """Write the page for ``runs`` (atomically); returns facts about it.

    ``options`` go to :func:`view_data`. Returns ``path``, ``bytes``, ``frames``
    (shown), ``every`` (k), ``points`` (drawn of each cloud), ``scene_points`` and
    ``runs``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from problems.scene import make_scene
    >>> from problems.table1 import goal_poses, initial_poses
    >>> from coverage_opt.interpolation import make_interpolator, run_interpolation
    >>> scene = make_scene(frames=20, points=40)
    >>> run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    >>> with tempfile.TemporaryDirectory() as d:
    ...     info = write_view(pathlib.Path(d) / "view.html", [RunView("st", run)], scene,
    ...                       max_frames=8)
    >>> info["frames"], info["every"], info["points"]
    (8, 3, 40)
    """
    from coverage_opt.files import atomic_write

    data = view_data(runs, scene, goals, **options)
    text = render_html(data, title or "coverage-opt view: " + ", ".join(r.label for r in runs))
    raw = text.encode("utf-8")
    atomic_write(Path(path), lambda fh: fh.write(raw), binary=True)
    return {"path": str(path), "bytes": len(raw), "frames": len(data["frames"]),
            "every": data["every"], "points": data["n_points_shown"],
            "scene_points": data["scene"]["n_points"], "runs": len(runs)}


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 0.6em 1em; color: #222; }}
h1 {{ font-size: 1.15em; margin: 0.2em 0; }}
#controls {{ display: flex; align-items: center; gap: 0.8em; margin: 0.4em 0; }}
#frame-slider {{ flex: 1; }}
#scene3d {{ width: 100%; height: 620px; }}
#curves {{ width: 100%; height: 300px; }}
#info, #summary {{ font-size: 0.85em; }}
table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
</style>
<script>{plotlyjs}</script>
</head>
<body>
<h1>{title}</h1>
<div id="info"></div>
<div id="controls">
  <label>run <select id="run-select"></select></label>
  <button id="play" type="button">play</button>
  <input id="frame-slider" type="range" min="0" value="0" step="1">
  <span id="frame-label"></span>
</div>
<div id="scene3d"></div>
<div id="curves"></div>
<div id="summary"></div>
<script id="view-data" type="application/json">{data}</script>
<script id="fig-scene" type="application/json">{fig3d}</script>
<script id="fig-curves" type="application/json">{figcurves}</script>
<script>{app}</script>
</body>
</html>
"""

# The page's script: decode the arrays of the shown frame and run, and restyle.
_APP = r"""
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("view-data").textContent);
  const F3 = JSON.parse(document.getElementById("fig-scene").textContent);
  const FC = JSON.parse(document.getElementById("fig-curves").textContent);
  const slider = document.getElementById("frame-slider");
  const select = document.getElementById("run-select");
  const label = document.getElementById("frame-label");
  const play = document.getElementById("play");
  const scene = document.getElementById("scene3d");
  const curves = document.getElementById("curves");
  const nRuns = D.runs.length;
  const state = { run: 0, index: 0, timer: null };

  function bytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  const cloudCache = new Map();
  function cloud(i) {
    if (!cloudCache.has(i)) {
      const q = new Int16Array(bytes(D.cloud[i]).buffer);
      const xyz = new Float32Array(q.length);
      for (let j = 0; j < q.length; j++) xyz[j] = q[j] * D.quant;
      cloudCache.set(i, xyz);
    }
    return cloudCache.get(i);
  }

  function cloudTraces(r, i) {
    const xyz = cloud(i);
    const code = bytes(D.runs[r].codes[i]);
    const a = { x: [], y: [], z: [], c: [] }, b = { x: [], y: [], z: [], c: [] };
    for (let j = 0; j < code.length; j++) {
      const t = code[j] & 128 ? a : b;
      t.x.push(xyz[3 * j]); t.y.push(xyz[3 * j + 1]); t.z.push(xyz[3 * j + 2]);
      t.c.push(code[j] & 127);
    }
    return [a, b];
  }

  function coneMesh(r, i) {
    const cones = D.runs[r].cones[i];
    const m = { x: [], y: [], z: [], i: [], j: [], k: [], facecolor: [] };
    cones.forEach(function (cone, c) {
      const base = m.x.length, n = cone.length - 1;
      cone.forEach(function (v) { m.x.push(v[0]); m.y.push(v[1]); m.z.push(v[2]); });
      for (let s = 1; s <= n; s++) {
        m.i.push(base); m.j.push(base + s); m.k.push(base + (s % n) + 1);
        m.facecolor.push(D.palette[c % D.palette.length]);
      }
    });
    return m;
  }

  function wallZ(i) {
    const off = D.wall.offset[i];
    return D.wall.base.map(function (row) {
      return row.map(function (v) { return v === null ? null : v + off; });
    });
  }

  function update() {
    const r = state.run, i = state.index, f = D.frames[i], run = D.runs[r];
    const [a, b] = cloudTraces(r, i);
    const m = coneMesh(r, i);
    const cams = run.cams[i];
    const tip = D.tool_tip[i];
    const colours = cams.map(function (_, c) { return D.palette[c % D.palette.length]; });
    const names = cams.map(function (_, c) { return String(c); });  // the pose files' ids
    const g = run.goal;
    const d3 = F3.data.slice();
    function put(n, fields) { d3[n] = Object.assign({}, F3.data[n], fields); }
    put(0, { z: wallZ(i) });
    put(1, { x: a.x, y: a.y, z: a.z,
             marker: Object.assign({}, F3.data[1].marker, { color: a.c }) });
    put(2, { x: b.x, y: b.y, z: b.z,
             marker: Object.assign({}, F3.data[2].marker, { color: b.c }) });
    put(3, m);
    put(4, { x: cams.map(function (p) { return p[0]; }),
             y: cams.map(function (p) { return p[1]; }),
             z: cams.map(function (p) { return p[2]; }), text: names,
             marker: Object.assign({}, F3.data[4].marker, { color: colours }) });
    put(5, { x: [tip[0]], y: [tip[1]], z: [tip[2]] });
    put(6, { x: g[0], y: g[1], z: g[2] });
    const nc = FC.data.length - 2;  // the two current-frame marker traces come last
    const mx = [], vy = [], ry = [], mc = [];
    D.runs.forEach(function (rr, k) {
      const fr = Math.min(f, rr.n_frames - 1);
      mx.push(fr); vy.push(rr.vr[fr]); ry.push(rr.reconstructed[fr]);
      mc.push(D.palette[k % D.palette.length]);
    });
    const dc = FC.data.map(function (t, k) {
      if (k >= nc) return t;
      return Object.assign({}, t, { line: Object.assign({}, t.line, {
        width: Math.floor(k / 2) === r ? 3 : 1.2 }) });
    });
    dc[nc] = Object.assign({}, FC.data[nc], { x: mx, y: vy,
      marker: Object.assign({}, FC.data[nc].marker, { color: mc }) });
    dc[nc + 1] = Object.assign({}, FC.data[nc + 1], { x: mx, y: ry,
      marker: Object.assign({}, FC.data[nc + 1].marker, { color: mc }) });
    const lc = Object.assign({}, FC.layout, { shapes: FC.layout.shapes.map(function (s) {
      return Object.assign({}, s, { x0: f, x1: f }); }) });
    Plotly.react(scene, d3, F3.layout);
    Plotly.react(curves, dc, lc);
    const fr = Math.min(f, run.n_frames - 1);
    label.textContent = "frame " + f + " of " + D.frames[D.frames.length - 1] + ": VR " +
      run.vr[fr].toFixed(4) + ", reconstructed " + run.reconstructed[fr];
    slider.value = String(i);
    select.value = String(r);
    document.body.dataset.frame = String(f);
    document.body.dataset.run = String(r);
  }

  function summary() {
    const t = document.createElement("table");
    const head = ["run", "method", "cameras", "frames", "mean VR",
                  "aggregate reconstructed", "goal reached", "final pose error"];
    const tr = t.insertRow();
    head.forEach(function (h) {
      const th = document.createElement("th"); th.textContent = h; tr.appendChild(th);
    });
    D.runs.forEach(function (r) {
      const s = r.summary, row = t.insertRow();
      [r.label, r.method, r.n_cameras, r.n_frames,
       s.mean_vr == null ? "-" : s.mean_vr.toFixed(4),
       s.aggregate_reconstructed == null ? "-" : s.aggregate_reconstructed,
       s.goal_reached ? "at frame " + s.goal_frame : "no",
       s.final_pose_error == null ? "-" : s.final_pose_error.toPrecision(3)
      ].forEach(function (v) { row.insertCell().textContent = String(v); });
    });
    document.getElementById("summary").appendChild(t);
  }

  D.runs.forEach(function (r, k) {
    const o = document.createElement("option");
    o.value = String(k); o.textContent = r.label + " (" + r.method + ")";
    select.appendChild(o);
  });
  select.disabled = nRuns < 2;
  slider.max = String(D.frames.length - 1);
  document.getElementById("info").textContent =
    "scene " + D.scene.name + ": " + D.scene.n_frames + " frames x " + D.scene.n_points +
    " points; the slider steps " + D.every + (D.every === 1 ? " frame" : " frames") +
    " at a time (" + D.frames.length + " frames, the last one included); " +
    D.n_points_shown + " of " + D.scene.n_points + " points drawn (the counts and " +
    "reconstructability are computed on all of them).";

  function stop() {
    if (state.timer !== null) { clearInterval(state.timer); state.timer = null; }
    play.textContent = "play";
  }
  play.addEventListener("click", function () {
    if (state.timer !== null) { stop(); return; }
    if (state.index >= D.frames.length - 1) state.index = 0;
    play.textContent = "pause";
    state.timer = setInterval(function () {
      if (state.index >= D.frames.length - 1) { stop(); return; }
      state.index += 1; update();
    }, 120);
  });
  slider.addEventListener("input", function () {
    state.index = parseInt(slider.value, 10); update();
  });
  select.addEventListener("change", function () {
    state.run = parseInt(select.value, 10); update();
  });

  window.coverageView = {
    data: D, state: state,
    setFrame: function (i) { state.index = i; update(); },
    setRun: function (r) { state.run = r; update(); },
  };
  const config = { responsive: true, displaylogo: false };
  Promise.all([Plotly.newPlot(scene, F3.data, F3.layout, config),
               Plotly.newPlot(curves, FC.data, FC.layout, config)]).then(function () {
    summary();
    update();
    document.body.dataset.ready = "1";
  });
})();
"""

"""The fixed text of the viewer's page: the HTML template and the page's script.

:data:`PAGE_TEMPLATE` is filled by :func:`~coverage_opt.viewer.page.render_html`
(``str.format`` fields ``title``, ``plotlyjs``, ``data``, ``fig3d``, ``figcurves``,
``app``); :data:`APP_SCRIPT` swaps the figures' arrays when the frame or the run
changes.
"""

__all__ = ["PAGE_TEMPLATE", "APP_SCRIPT"]

PAGE_TEMPLATE = """<!DOCTYPE html>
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
APP_SCRIPT = r"""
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

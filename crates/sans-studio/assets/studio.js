// SANS studio: the page. The run steps in the server; this page draws what the socket
// sends (JSON messages and binary frames, see crates/sans-studio/src/view.rs) and sends
// back what the researcher does ({"op": ...}).
import { View3d } from "./view3d.js";

const $ = (id) => document.getElementById(id);

// ---- state ----------------------------------------------------------------------
let ws = null;
let files = [];
let doc = null;            // the "doc" message last received
let overlay = null;        // the field's lines and features
let field = null;          // { nx, ny, x0, x1, y0, y1, lo, hi, t, values, image }
let frame = null;          // the latest frame
let pendingDrawn = 0;      // frames received and not yet acknowledged
let dirty = true;          // the static layer needs redrawing
let mode = "idle";
let replay = null;         // { samples, t_end_s, path }
let marks = [];            // a mission's marks made so far
let fixedHistory = false;  // the plots hold a replay's whole run
const trails = { max: 100, robots: 0, xs: [], ys: [] };
const history = { t: [], mean: [], goal: [], spread: [], dist: [] };
const paths3d = { robots: 0, xs: [], ys: [] };
const TRAIL_ROBOTS = 200, PATH_ROBOTS = 100, PATH_POINTS = 4000;
let fps = { count: 0, since: performance.now(), value: 0 };
window.sansStudio = { fps: 0, framesDrawn: 0, lastK: null, connected: false };

// ---- socket ---------------------------------------------------------------------
function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    holding = false;
    $("connection").textContent = "connected";
    window.sansStudio.connected = true;
    send({ op: "hello" });
  };
  ws.onclose = () => {
    $("connection").textContent = "disconnected: reconnecting…";
    window.sansStudio.connected = false;
    setTimeout(connect, 1000);
  };
  ws.onmessage = (e) => {
    if (typeof e.data === "string") onJson(JSON.parse(e.data));
    else onBinary(e.data);
  };
}

function send(m) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(m));
}

function onBinary(buf) {
  const kind = new Uint8Array(buf, 0, 1)[0];
  if (kind === 1) onFrame(buf);
  else if (kind === 2) onField(buf);
}

function onJson(m) {
  switch (m.type) {
    case "hello": $("connection").textContent = `connected · SANS ${m.version}`; break;
    case "files": files = m.files; showFiles(); break;
    case "doc": holding = false; onDoc(m); break;
    case "invalid": showError(m.message, m.key); break;
    case "error": showError(m.message, null); break;
    case "overlay":
      overlay = m; dirty = true; view3d.setOverlay(m);
      if (!userView) view = null;
      break;
    case "state": onState(m); break;
    case "metrics": showMetrics(m.metrics); break;
    case "marks": marks = m.points; window.sansStudio.marks = marks.length; needDraw = true; break;
    case "replay": holding = false; onReplay(m); break;
    case "series":
      // A replay's whole run, plotted at once.
      for (const key of Object.keys(history)) history[key] = m[key];
      fixedHistory = true;
      lastPlotUpdate = 0;
      break;
    case "saved": $("saved").textContent = `saved ${m.path}`; break;
    case "sweep_started": onSweepStarted(m); break;
    case "sweep_progress": onSweepProgress(m); break;
    case "sweep_done": onSweepDone(m); break;
    case "sweep_failed": onSweepFailed(m); break;
  }
}

// ---- files ----------------------------------------------------------------------
const KIND_LABEL = { scenario: "Scenarios", sweep: "Sweep files", run: "Run folders", sweep_dir: "Sweep folders" };
function showFiles() {
  const sel = $("files");
  const current = sel.value;
  sel.innerHTML = "";
  for (const kind of Object.keys(KIND_LABEL)) {
    const group = document.createElement("optgroup");
    group.label = KIND_LABEL[kind];
    for (const f of files.filter((f) => f.kind === kind)) {
      const o = document.createElement("option");
      o.value = f.path; o.textContent = f.path;
      group.appendChild(o);
    }
    if (group.children.length) sel.appendChild(group);
  }
  if (current) sel.value = current;
  else if (doc) sel.value = doc.path;
  const sweeps = $("sweep-file");
  const chosen = sweeps.value;
  sweeps.innerHTML = "";
  for (const f of files.filter((f) => f.kind === "sweep")) {
    const o = document.createElement("option");
    o.value = f.path; o.textContent = f.path;
    sweeps.appendChild(o);
  }
  if (chosen) sweeps.value = chosen;
}

// ---- set up ---------------------------------------------------------------------
function onDoc(m) {
  doc = m;
  $("doc-path").textContent = m.path;
  $("toml").value = m.text;
  if ([...$("files").options].some((o) => o.value === m.path)) $("files").value = m.path;
  if (m.sweep) $("sweep-file").value = m.path;
  renderControls(m.controls);
  showError(m.error, m.key);
  $("saved").textContent = "";
}

function renderControls(controls) {
  const form = $("controls");
  // The one error element stays in the page (tests find it by data-testid).
  $("setup").insertBefore($("error"), form);
  form.innerHTML = "";
  const groups = new Map();
  for (const c of controls) {
    if (!groups.has(c.group)) {
      const fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = c.group || "run";
      fs.appendChild(lg);
      form.appendChild(fs);
      groups.set(c.group, fs);
    }
    groups.get(c.group).appendChild(controlRow(c));
  }
}

function controlRow(c) {
  const row = document.createElement("div");
  row.className = "control";
  row.dataset.for = c.key;
  const label = document.createElement("label");
  const leaf = c.key.slice(c.group ? c.group.length + 1 : 0);
  label.textContent = leaf;
  label.title = c.key;
  let input;
  if (c.kind === "choice") {
    input = document.createElement("select");
    const choices = c.choices.includes(c.value) ? c.choices : [c.value, ...c.choices];
    for (const ch of choices) {
      const o = document.createElement("option");
      o.value = ch; o.textContent = ch;
      input.appendChild(o);
    }
    input.value = c.value;
  } else if (c.kind === "bool") {
    input = document.createElement("input");
    input.type = "checkbox";
    input.checked = c.value === "true";
  } else {
    input = document.createElement("input");
    // Text, numbers too: a value the check refuses ("abc") can be typed and is told why.
    input.type = "text";
    input.inputMode = c.kind === "integer" ? "numeric" : c.kind === "number" ? "decimal" : "text";
    input.value = c.value;
    if (c.min !== null) input.setAttribute("min", c.min);
    if (c.max !== null) input.setAttribute("max", c.max);
  }
  input.dataset.key = c.key;
  input.dataset.kind = c.kind;
  input.id = `key-${c.key}`;
  label.htmlFor = input.id;
  const applied = { value: c.kind === "bool" ? String(input.checked) : input.value };
  const apply = () => {
    const value = c.kind === "bool" ? String(input.checked) : input.value;
    if (value === applied.value) return;
    applied.value = value;
    send({ op: "set", key: c.key, value, kind: c.kind });
  };
  input.addEventListener("change", apply);
  input.addEventListener("keydown", (e) => { if (e.key === "Enter") { e.preventDefault(); apply(); } });
  const unit = document.createElement("span");
  unit.className = "unit";
  const range = c.min !== null && c.max !== null ? `${c.min}–${c.max}` : c.min !== null ? `≥ ${c.min}` : c.max !== null ? `≤ ${c.max}` : "";
  unit.textContent = [c.unit || "", range].filter(Boolean).join(" ");
  if (c.is_default) { row.classList.add("default"); label.title = `${c.key} (not in the file: the default)`; }
  row.append(label, input, unit);
  return row;
}

function showError(message, key) {
  const el = $("error");
  for (const r of document.querySelectorAll(".control.bad")) r.classList.remove("bad");
  if (!message) { el.textContent = ""; $("setup").insertBefore(el, $("controls")); return; }
  el.textContent = message;
  const row = key ? document.querySelector(`.control[data-for="${CSS.escape(key)}"]`) : null;
  if (row) { row.classList.add("bad"); row.after(el); } else $("setup").insertBefore(el, $("controls"));
}

// ---- transport ------------------------------------------------------------------
function onState(m) {
  if (!m.playing) holding = false;
  mode = m.mode;
  $("mode").textContent = m.mode === "replay" ? "replay" : m.mode === "live" ? (m.playing ? "playing" : "paused") : "";
  $("play").disabled = m.playing;
  $("pause").disabled = !m.playing;
  $("replay-bar").hidden = m.mode !== "replay";
  if (m.mode === "live") {
    replay = null;
    if (fixedHistory) clearRun();
  }
}

function onReplay(m) {
  replay = m;
  clearRun();
  $("scrubber").max = String(Math.max(0, m.samples - 1));
  $("scrubber").value = "0";
  $("replay-info").textContent = `${m.path}: ${m.samples} samples, ${m.t_end_s.toFixed(2)} s`;
  $("replay-bar").hidden = false;
  $("doc-path").textContent = `${m.path} (replay)`;
}

function clearRun() {
  for (const k of Object.keys(history)) history[k] = [];
  fixedHistory = false;
  trails.xs = []; trails.ys = []; trails.robots = 0;
  paths3d.xs = []; paths3d.ys = []; paths3d.robots = 0;
  lastPlotUpdate = 0;
  $("metrics").innerHTML = '<tbody><tr><td class="muted">when the run ends</td></tr></tbody>';
}

// ---- frames ---------------------------------------------------------------------
function onFrame(buf) {
  if (holding) return;
  const dv = new DataView(buf);
  const n = dv.getUint32(4, true);
  const f = {
    flags: dv.getUint8(1), n,
    k: dv.getFloat64(8, true), t: dv.getFloat64(16, true), phase: dv.getInt32(24, true),
    samples: dv.getUint32(28, true),
    mean: dv.getFloat64(32, true), goal: dv.getFloat64(40, true),
    spread: dv.getFloat64(48, true), dist: dv.getFloat64(56, true),
    x: new Float32Array(buf, 64, n), y: new Float32Array(buf, 64 + 4 * n, n),
    heading: new Float32Array(buf, 64 + 8 * n, n), working: new Uint8Array(buf, 64 + 12 * n, n),
  };
  const back = frame && f.k <= frame.k && !(f.k === frame.k && f.t === frame.t);
  // A replay's jump (the slider): trails start again where it landed.
  if (frame && (f.flags & 2) && seeking) {
    seeking = false;
    trails.xs = []; trails.ys = []; trails.robots = 0;
  }
  if (!frame || back || f.n !== frame.n) {
    if (back || (frame && f.n !== frame.n)) {
      const keepT = f.t;
      if (!fixedHistory) for (const key of Object.keys(history)) history[key] = history[key].slice(0, lowerBound(history.t, keepT));
      trails.xs = []; trails.ys = []; trails.robots = 0;
      paths3d.xs = []; paths3d.ys = []; paths3d.robots = 0;
      if (f.k <= 0) $("metrics").innerHTML = '<tbody><tr><td class="muted">when the run ends</td></tr></tbody>';
    }
  }
  pushHistory(f);
  pushTrails(f);
  frame = f;
  pendingDrawn += 1;
  if (f.flags & 2) $("scrubber").value = String(f.k);
}

function lowerBound(arr, t) {
  let i = 0;
  while (i < arr.length && arr[i] < t) i++;
  return i;
}

const nanToNull = (v) => (Number.isFinite(v) ? v : null);
function pushHistory(f) {
  if (fixedHistory) return;
  const last = history.t.length ? history.t[history.t.length - 1] : -Infinity;
  if (f.t <= last) return;
  history.t.push(f.t);
  history.mean.push(nanToNull(f.mean));
  history.goal.push(nanToNull(f.goal));
  history.spread.push(nanToNull(f.spread));
  history.dist.push(nanToNull(f.dist));
}

function pushTrails(f) {
  const nT = Math.min(f.n, TRAIL_ROBOTS);
  if (trails.robots !== nT) { trails.robots = nT; trails.xs = []; trails.ys = []; }
  trails.xs.push(Float32Array.from(f.x.subarray(0, nT)));
  trails.ys.push(Float32Array.from(f.y.subarray(0, nT)));
  if (trails.xs.length > trails.max) { trails.xs.shift(); trails.ys.shift(); }
  const nP = Math.min(f.n, PATH_ROBOTS);
  if (paths3d.robots !== nP) { paths3d.robots = nP; paths3d.xs = []; paths3d.ys = []; }
  paths3d.xs.push(Float32Array.from(f.x.subarray(0, nP)));
  paths3d.ys.push(Float32Array.from(f.y.subarray(0, nP)));
  if (paths3d.xs.length > PATH_POINTS) {
    // Keep every other point: the whole run, at half the resolution.
    paths3d.xs = paths3d.xs.filter((_, i) => i % 2 === 0);
    paths3d.ys = paths3d.ys.filter((_, i) => i % 2 === 0);
  }
  view3d.markPaths();
}

function onField(buf) {
  const dv = new DataView(buf);
  const nx = dv.getUint32(4, true), ny = dv.getUint32(8, true);
  const [x0, x1, y0, y1, lo, hi, t] = [16, 24, 32, 40, 48, 56, 64].map((o) => dv.getFloat64(o, true));
  const values = new Float32Array(buf, 72, nx * ny);
  const img = document.createElement("canvas");
  img.width = nx; img.height = ny;
  const ctx = img.getContext("2d");
  const data = ctx.createImageData(nx, ny);
  const span = hi - lo || 1;
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const v = values[j * nx + i];
      const [r, g, b] = colormap(Number.isFinite(v) ? (v - lo) / span : 0);
      const o = ((ny - 1 - j) * nx + i) * 4; // rows from the top of the picture: y down
      data.data[o] = r; data.data[o + 1] = g; data.data[o + 2] = b; data.data[o + 3] = 255;
    }
  }
  ctx.putImageData(data, 0, 0);
  field = { nx, ny, x0, x1, y0, y1, lo, hi, t, values, image: img };
  dirty = true;
  view3d.setField(field);
}

// Viridis, by five stops.
const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
export function colormap(u) {
  const x = Math.min(1, Math.max(0, u)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(x));
  const f = x - i;
  return STOPS[i].map((c, k) => Math.round(c + (STOPS[i + 1][k] - c) * f));
}

// ---- the arena ------------------------------------------------------------------
const canvas = $("arena");
const ctx = canvas.getContext("2d");
const staticLayer = document.createElement("canvas");
let view = null; // { cx, cy, scale } metres to pixels, set from the domain, changed by zoom and pan
let userView = false;

function domain() {
  if (overlay) return overlay.domain;
  if (field) return [field.x0, field.x1, field.y0, field.y1];
  return [-10, 10, -10, 10];
}

function fitView() {
  const [x0, x1, y0, y1] = domain();
  const w = canvas.width, h = canvas.height;
  const scale = 0.96 * Math.min(w / (x1 - x0 || 1), h / (y1 - y0 || 1));
  view = { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, scale };
}

const px = (x) => canvas.width / 2 + (x - view.cx) * view.scale;
const py = (y) => canvas.height / 2 - (y - view.cy) * view.scale;

function resize() {
  const r = canvas.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(100, Math.round(r.width * dpr)), h = Math.max(100, Math.round(r.height * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w; canvas.height = h;
    staticLayer.width = w; staticLayer.height = h;
    if (!userView) view = null;
    dirty = true;
  }
}

function drawPolyline(c, pts, closed) {
  if (pts.length < 4) return;
  c.moveTo(px(pts[0]), py(pts[1]));
  for (let i = 2; i < pts.length; i += 2) c.lineTo(px(pts[i]), py(pts[i + 1]));
  if (closed) c.closePath();
}

function drawStatic() {
  const c = staticLayer.getContext("2d");
  c.setTransform(1, 0, 0, 1, 0, 0);
  c.fillStyle = "#111";
  c.fillRect(0, 0, staticLayer.width, staticLayer.height);
  const dpr = window.devicePixelRatio || 1;
  if (field) {
    c.imageSmoothingEnabled = true;
    const xa = px(field.x0), xb = px(field.x1), ya = py(field.y1), yb = py(field.y0);
    c.drawImage(field.image, xa, ya, xb - xa, yb - ya);
  }
  if (overlay) {
    c.lineWidth = 1 * dpr;
    c.strokeStyle = "rgba(255,255,255,0.35)";
    c.beginPath();
    for (const level of overlay.contours) for (const l of level.lines) drawPolyline(c, l.points, l.closed);
    c.stroke();
    const lines = (list, style, width, dash) => {
      if (!list || !list.length) return;
      c.save();
      c.strokeStyle = style; c.lineWidth = width * dpr; c.setLineDash(dash.map((d) => d * dpr));
      c.beginPath();
      for (const l of list) drawPolyline(c, l.points, l.closed);
      c.stroke();
      c.restore();
    };
    lines(overlay.crests, "#ff6b6b", 2, [6, 4]);
    lines(overlay.troughs, "#6bb8ff", 2, [6, 4]);
    lines(overlay.fronts, "#ff5cf0", 2, [2, 3]);
    if (overlay.goal) lines(overlay.goal.lines, "#ffa500", 2.5, []);
    const mark = (p, glyph, color, size) => {
      c.fillStyle = color; c.font = `${size * dpr}px sans-serif`; c.textAlign = "center"; c.textBaseline = "middle";
      c.fillText(glyph, px(p[0]), py(p[1]));
    };
    for (const p of overlay.maxima) mark(p, "▲", "#fff", 11);
    for (const p of overlay.minima) mark(p, "▼", "#ccc", 11);
    for (const p of overlay.saddles) mark(p, "✕", "#ffd166", 12);
    if (overlay.global_max) mark(overlay.global_max, "★", "#ffd700", 16);
    c.fillStyle = "rgba(120,120,120,0.85)";
    c.strokeStyle = "#ddd";
    for (const o of overlay.obstacles) {
      c.beginPath();
      if (o.kind === "circle") c.arc(px(o.center[0]), py(o.center[1]), o.radius_m * view.scale, 0, 2 * Math.PI);
      else drawPolyline(c, o.points.flat(), true);
      c.fill(); c.stroke();
    }
  }
}

const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#ffffff"];

function drawFrame() {
  const started = performance.now();
  drawSwarm();
  window.sansStudio.drawMs = performance.now() - started;
}

function drawSwarm() {
  resize();
  if (!view) fitView();
  if (dirty) { drawStatic(); dirty = false; }
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.drawImage(staticLayer, 0, 0);
  const dpr = window.devicePixelRatio || 1;
  // A mission's marks: a white diamond each.
  if (marks.length) {
    const m = 6 * dpr;
    ctx.fillStyle = "#fff";
    ctx.strokeStyle = "#000";
    ctx.beginPath();
    for (const [mx, my] of marks) {
      const X = px(mx), Y = py(my);
      ctx.moveTo(X, Y - m); ctx.lineTo(X + m, Y); ctx.lineTo(X, Y + m); ctx.lineTo(X - m, Y); ctx.closePath();
    }
    ctx.fill(); ctx.stroke();
  }
  if (!frame) return;
  const { n, x, y, heading, working } = frame;
  // Trails: one path a colour.
  if (trails.xs.length > 1 && trails.robots > 0) {
    ctx.lineWidth = 1 * dpr;
    for (let c = 0; c < PALETTE.length; c++) {
      ctx.strokeStyle = PALETTE[c] + "99";
      ctx.beginPath();
      for (let r = c; r < trails.robots; r += PALETTE.length) {
        ctx.moveTo(px(trails.xs[0][r]), py(trails.ys[0][r]));
        for (let s = 1; s < trails.xs.length; s++) ctx.lineTo(px(trails.xs[s][r]), py(trails.ys[s][r]));
      }
      ctx.stroke();
    }
  }
  if (n <= 2000) {
    // A triangle each, along its heading; one path a colour (failed robots grey).
    const size = 6 * dpr;
    const triangle = (r) => {
      const X = px(x[r]), Y = py(y[r]), h = heading[r];
      const ch = Math.cos(h), sh = -Math.sin(h); // y is down on the canvas
      ctx.moveTo(X + ch * size * 1.4, Y + sh * size * 1.4);
      ctx.lineTo(X - ch * size * 0.8 - sh * size * 0.7, Y - sh * size * 0.8 + ch * size * 0.7);
      ctx.lineTo(X - ch * size * 0.8 + sh * size * 0.7, Y - sh * size * 0.8 - ch * size * 0.7);
      ctx.closePath();
    };
    for (let c = 0; c < PALETTE.length; c++) {
      ctx.beginPath();
      for (let r = c; r < n; r += PALETTE.length) if (working[r]) triangle(r);
      ctx.fillStyle = PALETTE[c];
      ctx.fill();
    }
    ctx.beginPath();
    for (let r = 0; r < n; r++) if (!working[r]) triangle(r);
    ctx.fillStyle = "#888";
    ctx.fill();
  } else {
    // Many robots: a dot each, one fill per colour.
    const s = Math.max(1.5, 2 * dpr);
    ctx.fillStyle = "#ffffff";
    ctx.beginPath();
    for (let r = 0; r < n; r++) if (working[r]) ctx.rect(px(x[r]) - s / 2, py(y[r]) - s / 2, s, s);
    ctx.fill();
    ctx.fillStyle = "#777";
    ctx.beginPath();
    for (let r = 0; r < n; r++) if (!working[r]) ctx.rect(px(x[r]) - s / 2, py(y[r]) - s / 2, s, s);
    ctx.fill();
  }
}

function updateHud() {
  if (!frame) return;
  $("robot-count").textContent = String(frame.n);
  $("step-count").textContent = frame.k < 0 ? "-" : String(frame.k);
  $("time").textContent = frame.t.toFixed(2);
  const names = doc && doc.scenario ? doc.scenario.phases : [];
  $("phase").textContent = frame.phase >= 0 ? `phase ${names[frame.phase] ?? frame.phase}` : "";
  window.sansStudio.lastK = frame.k;
}

// Zoom with the wheel, pan by dragging, double-click to fit.
canvas.addEventListener("wheel", (e) => {
  if (!view) return;
  e.preventDefault();
  const f = Math.exp(-e.deltaY * 0.0015);
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  const mx = (e.clientX - r.left) * dpr, my = (e.clientY - r.top) * dpr;
  const wx = view.cx + (mx - canvas.width / 2) / view.scale, wy = view.cy - (my - canvas.height / 2) / view.scale;
  view.scale *= f;
  view.cx = wx - (mx - canvas.width / 2) / view.scale;
  view.cy = wy + (my - canvas.height / 2) / view.scale;
  userView = true; dirty = true; needDraw = true;
}, { passive: false });
let drag = null;
canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
canvas.addEventListener("pointermove", (e) => {
  if (!drag || !view) return;
  const dpr = window.devicePixelRatio || 1;
  view.cx -= (e.clientX - drag.x) * dpr / view.scale;
  view.cy += (e.clientY - drag.y) * dpr / view.scale;
  drag = { x: e.clientX, y: e.clientY };
  userView = true; dirty = true; needDraw = true;
});
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("dblclick", () => { userView = false; view = null; dirty = true; needDraw = true; });

// ---- plots ----------------------------------------------------------------------
let plots = null;
let lastPlotUpdate = 0;
function makePlots() {
  const box = $("live-plots");
  const width = Math.max(240, box.clientWidth - 10);
  const mk = (title, series) => {
    const wrap = document.createElement("div");
    wrap.setAttribute("data-testid", "plot");
    const h = document.createElement("div");
    h.className = "plot-title"; h.textContent = title;
    wrap.appendChild(h);
    box.appendChild(wrap);
    return new uPlot({
      width, height: 150, legend: { show: true, live: false },
      scales: { x: { time: false } },
      axes: [{ label: "t (s)" }, {}],
      series: [{ label: "t" }, ...series],
    }, [[], ...series.map(() => [])], wrap);
  };
  plots = {
    reading: mk("Mean reading and the goal's value", [
      { label: "mean reading", stroke: "#2563eb", width: 1.5 },
      { label: "goal", stroke: "#f59e0b", dash: [6, 4], width: 1.5 },
    ]),
    spread: mk("Spread about the centroid (m)", [{ label: "spread", stroke: "#16a34a", width: 1.5 }]),
    dist: mk("Distance to the goal (m)", [{ label: "distance", stroke: "#dc2626", width: 1.5 }]),
  };
}

function updatePlots(now) {
  if (!plots || now - lastPlotUpdate < 100) return;
  lastPlotUpdate = now;
  plots.reading.setData([history.t, history.mean, history.goal]);
  plots.spread.setData([history.t, history.spread]);
  plots.dist.setData([history.t, history.dist]);
}

const METRIC_UNITS = { rise_time_s: "s", time_to_contour_s: "s", time_to_feature_s: "s", min_pairwise_distance_m: "m", mean_distance_to_feature_m: "m", distance_along_contour: "m", distance_along_feature: "m", percent_time_in_buffer: "%", percent_time_on_feature: "%" };
function showMetrics(m) {
  const body = document.createElement("tbody");
  for (const [name, v] of Object.entries(m)) {
    const tr = document.createElement("tr");
    const a = document.createElement("td"), b = document.createElement("td");
    a.textContent = name;
    b.textContent = v === null ? "–" : typeof v === "boolean" ? (v ? "yes" : "no") : typeof v === "number" && !Number.isInteger(v) ? `${v.toFixed(4)} ${METRIC_UNITS[name] || ""}` : String(v);
    tr.append(a, b);
    body.appendChild(tr);
  }
  const t = $("metrics");
  t.innerHTML = "";
  t.appendChild(body);
}

// ---- sweep ----------------------------------------------------------------------
let sweepCharts = [];
function setSweepState(state, text, done, total) {
  const el = $("sweep-progress");
  el.dataset.state = state;
  if (total !== undefined) {
    el.dataset.done = done; el.dataset.total = total;
    el.setAttribute("aria-valuenow", String(done)); el.setAttribute("aria-valuemax", String(total));
    $("sweep-bar").max = Math.max(1, total); $("sweep-bar").value = done;
  }
  $("sweep-text").textContent = text;
}
function onSweepStarted(m) {
  for (const c of sweepCharts) c.destroy();
  sweepCharts = [];
  $("sweep-plots").innerHTML = "";
  setSweepState("running", `started ${m.path} → ${m.out}`, 0, 1);
}
function onSweepProgress(m) {
  const eta = m.eta_s === null ? "" : ` · ETA ${m.eta_s.toFixed(0)} s`;
  setSweepState("running", `${m.done}/${m.total} runs done · ${m.elapsed_s.toFixed(1)} s${eta}`, m.done, m.total);
}
function onSweepFailed(m) { setSweepState("failed", `sweep failed: ${m.message}`); }

function onSweepDone(m) {
  const rows = m.runs.rows.length;
  const failed = m.failed ? `, ${m.failed} failed` : "";
  setSweepState("finished", `${rows}/${rows} runs done${failed} · finished: ${m.out}`, rows, rows);
  for (const c of sweepCharts) c.destroy();
  sweepCharts = [];
  const box = $("sweep-plots");
  box.innerHTML = "";
  const H = m.summary.header, R = m.summary.rows;
  const col = (name) => H.indexOf(name);
  const key = m.keys[0];
  const others = m.keys.slice(1);
  const baseCol = col("base");
  // One series per base and value of the other keys.
  const groupOf = (row) => [baseCol >= 0 ? row[baseCol] : "", ...others.map((k) => row[col(k)])].join(" · ");
  const groups = [...new Set(R.map(groupOf))];
  const xsRaw = key ? [...new Set(R.map((r) => r[col(key)]))] : ["all"];
  const numeric = xsRaw.every((v) => v !== "" && Number.isFinite(Number(v)));
  const xs = numeric ? xsRaw.map(Number).sort((a, b) => a - b) : xsRaw.map((_, i) => i);
  const xLabel = (v) => (numeric ? String(v) : xsRaw[v]);
  const stats = [...m.metrics.filter((name) => col(`${name}_mean`) >= 0 && R.some((r) => r[col(`${name}_mean`)] !== "")).map((name) => ({ name, mean: `${name}_mean`, lo: `${name}_ci95_low`, hi: `${name}_ci95_high` }))];
  if (col("success_rate") >= 0) stats.push({ name: "success_rate", mean: "success_rate" });
  const RC = m.runs.header, RR = m.runs.rows;
  for (const s of stats.slice(0, 12)) {
    const data = [xs];
    const series = [{ label: key || "" }];
    groups.forEach((g, gi) => {
      const color = PALETTE[gi % PALETTE.length];
      const at = (name) => xs.map((x, xi) => {
        const row = R.find((r) => groupOf(r) === g && (!key || (numeric ? Number(r[col(key)]) === x : r[col(key)] === xsRaw[xi])));
        const v = row && col(name) >= 0 ? row[col(name)] : "";
        return v === "" || v === undefined ? null : Number(v);
      });
      data.push(at(s.mean));
      series.push({ label: `${g || "mean"}`, stroke: color, width: 1.5, points: { size: 7 } });
      if (s.lo) {
        data.push(at(s.lo), at(s.hi));
        series.push({ label: "95% low", stroke: color + "88", dash: [3, 3], width: 1 }, { label: "95% high", stroke: color + "88", dash: [3, 3], width: 1 });
      }
    });
    const wrap = document.createElement("div");
    wrap.setAttribute("data-testid", "plot");
    const title = document.createElement("div");
    title.className = "plot-title";
    title.textContent = `${s.name} against ${key || "the runs"} (mean and 95% interval)`;
    const hint = document.createElement("div");
    hint.className = "hint";
    hint.textContent = "click a point to replay its recorded run";
    wrap.append(title);
    box.appendChild(wrap);
    const chart = new uPlot({
      width: 380, height: 210, scales: { x: { time: false } }, legend: { show: true, live: false },
      axes: [{ label: key || "", values: (u, vals) => vals.map(xLabel) }, {}],
      series,
    }, data, wrap);
    wrap.appendChild(hint);
    chart.over.addEventListener("click", () => {
      const xi = chart.cursor.idx;
      if (xi === null || xi === undefined) return;
      // The base (and value of the other keys) whose mean is nearest the pointer.
      const yAt = chart.posToVal(chart.cursor.top, "y");
      const per = s.lo ? 3 : 1;
      let gi = 0, best = Infinity;
      groups.forEach((_, g) => {
        const v = chart.data[1 + g * per][xi];
        if (v !== null && Math.abs(v - yAt) < best) { best = Math.abs(v - yAt); gi = g; }
      });
      openPointRun(m, groups[gi], key, numeric ? String(xs[xi]) : xsRaw[xi], numeric, others, baseCol >= 0, RC, RR);
    });
    sweepCharts.push(chart);
  }
}

function openPointRun(m, group, key, xValue, numeric, others, hasBase, RC, RR) {
  const c = (name) => RC.indexOf(name);
  const parts = group ? group.split(" · ") : [];
  const base = hasBase ? parts[0] : null;
  const otherVals = parts.slice(1);
  const match = RR.filter((r) => (base === null || r[c("base")] === base)
    && (!key || (numeric ? Number(r[c(key)]) === Number(xValue) : r[c(key)] === xValue))
    && others.every((k, i) => r[c(k)] === otherVals[i]));
  const recorded = match.map((r) => r[c("run_id")]).find((id) => m.recorded.includes(id));
  if (recorded) send({ op: "replay", path: `${m.out}/runs/${recorded}` });
  else setSweepState("finished", `${$("sweep-text").textContent.split(" · no recording")[0]} · no recording of that point (record = "all" keeps every run)`);
}

// ---- the 3D view ----------------------------------------------------------------
const view3d = new View3d($("view3d"), $("view3d-panel"), () => ({ field, paths: paths3d }), colormap);

// ---- wiring ---------------------------------------------------------------------
$("open").onclick = () => { if ($("files").value) send({ op: "open", path: $("files").value }); };
$("refresh").onclick = () => send({ op: "list" });
$("play").onclick = () => send({ op: "play" });
// Pausing, the page keeps what it shows: frames already on their way are dropped, and
// the server takes the run back to the sample shown (docs/studio.md).
let holding = false;
let drawn = null; // the frame last drawn: what the researcher sees
const shownK = () => (drawn ? drawn.k : -1);
$("pause").onclick = () => {
  holding = true;
  pendingDrawn = 0;
  if (drawn) frame = drawn;
  send({ op: "pause", k: shownK() });
};
$("step").onclick = () => {
  if (mode === "live" || mode === "replay") {
    // Stepping while playing holds as a pause does, until the server's state.
    if ($("play").disabled) { holding = true; pendingDrawn = 0; if (drawn) frame = drawn; }
  }
  send({ op: "step", k: shownK() });
};
$("reset").onclick = () => send({ op: "reset" });
$("speed").onchange = () => send({ op: "speed", value: Number($("speed").value) });
$("draw-every").onchange = () => {
  const v = Number($("draw-every").value);
  if (Number.isInteger(v) && v >= 1) send({ op: "draw_every", value: v });
  else showError(`draw every: expected a whole number of steps, 1 or more, found ${$("draw-every").value}`, null);
};
let seeking = false;
$("scrubber").oninput = () => { seeking = true; send({ op: "seek", index: Number($("scrubber").value) }); };
$("apply-text").onclick = () => send({ op: "text", text: $("toml").value });
$("save").onclick = () => send({ op: "save" });
$("save-as-button").onclick = () => { if ($("save-as").value) send({ op: "save", path: $("save-as").value }); };
$("sweep-start").onclick = () => { if ($("sweep-file").value) send({ op: "sweep", path: $("sweep-file").value }); };
$("sweep-stop").onclick = () => send({ op: "stop_sweep" });

let needDraw = true;
function loop(now) {
  if (pendingDrawn > 0 || needDraw || dirty) {
    drawFrame();
    updateHud();
    drawn = frame;
    if (pendingDrawn > 0) {
      send({ op: "drawn", n: pendingDrawn });
      pendingDrawn = 0;
      fps.count += 1;
      window.sansStudio.framesDrawn += 1;
    }
    needDraw = false;
  }
  if (now - fps.since >= 1000) {
    fps.value = (fps.count * 1000) / (now - fps.since);
    fps.count = 0; fps.since = now;
    $("fps").textContent = fps.value.toFixed(0);
    window.sansStudio.fps = fps.value;
  }
  updatePlots(now);
  view3d.render();
  requestAnimationFrame(loop);
}

window.addEventListener("resize", () => { needDraw = true; });
makePlots();
connect();
requestAnimationFrame(loop);

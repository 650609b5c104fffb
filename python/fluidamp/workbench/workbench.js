// The workbench page: the closed loop is fluidamp-sim's, compiled to
// WebAssembly (pkg/); this file only feeds it the dragged hand position,
// draws what it computes and reads result files.
import init, { Workbench, scenario_json, default_scenario_json } from "./pkg/fluidamp_wasm.js";

const $ = (id) => document.getElementById(id);
const SATURATED = 1; // fluidamp_core::control::status::SATURATED
const SPAN_S = 5; // live charts show the last 5 s
const JUDGE_S = 2; // verdict and ratios over the last 2 s

const state = {
  base: null, // scenario JSON object the session starts from (with its defaults)
  wb: null, // the running Workbench
  cols: [], idx: {},
  live: null, // recent rows per column, for the charts
  rowsRead: 0,
  x_h: 0, dragging: false,
  paused: false, simClock: 0, lastFrame: null, wallRun: 0, simRun: 0,
  recordFrom: null, verdict: null, verdictAt: -1,
  wallAbove: true,
};

function showError(msg) { $("error").textContent = msg ? `error: ${msg}` : ""; }

// ---- scenario and restart -------------------------------------------------

function plantKind(sc) { return sc.plant.kind; }
function isPneumatic(sc) { return plantKind(sc).startsWith("pneumatic"); }
function stroke(sc) { return isPneumatic(sc) ? sc.plant.pneumatic.stroke : sc.plant.cylinder.stroke; }
function valveTable(sc) { return isPneumatic(sc) ? sc.plant.pneumatic.valve : sc.plant.valve; }

function setKey(obj, path, value) {
  const parts = path.split(".");
  let node = obj;
  for (const p of parts.slice(0, -1)) {
    if (node[p] === undefined || node[p] === null || typeof node[p] !== "object") throw new Error(`${path}: no such key`);
    node = node[p];
  }
  const last = parts[parts.length - 1];
  if (!(last in node)) throw new Error(`${path}: no such key`);
  node[last] = value;
}

function parseExtra(text) {
  const out = [];
  for (const line of text.split("\n")) {
    const l = line.trim();
    if (!l || l.startsWith("#")) continue;
    const m = l.match(/^([A-Za-z0-9_.\[\]]+)\s*=\s*(.+)$/);
    if (!m) throw new Error(`other keys: ${JSON.stringify(l)}: expected key = value, e.g. controller.k_f = 200`);
    let v = m[2].trim();
    try { v = JSON.parse(v); } catch { v = v.replace(/^"|"$/g, ""); }
    out.push([m[1], v]);
  }
  return out;
}

// The session's scenario: the base with the controls' values.
function scenarioFromControls() {
  const sc = structuredClone(state.base);
  const kind = $("kind").value;
  if (sc.controller.kind !== kind) {
    // Another kind: its defaults, at the same rate and ρ.
    sc.controller = { kind, rate_hz: sc.controller.rate_hz, rho: sc.controller.rho };
  }
  for (const el of document.querySelectorAll("input[data-key]")) {
    if (el.id === "m_v" && kind !== "coordination") continue;
    if (el.value === "") continue;
    setKey(sc, el.dataset.key, Number(el.value));
  }
  if ($("spool_bandwidth_hz").value !== "") valveTable(sc).spool_bandwidth_hz = Number($("spool_bandwidth_hz").value);
  for (const [k, v] of parseExtra($("extra").value)) setKey(sc, k, v);
  return JSON.parse(scenario_json(JSON.stringify(sc), "workbench controls"));
}

function controlsFromScenario(sc) {
  $("kind").value = sc.controller.kind;
  for (const el of document.querySelectorAll("input[data-key]")) {
    let node = sc;
    for (const p of el.dataset.key.split(".")) node = node === undefined ? undefined : node[p];
    el.value = typeof node === "number" ? node : "";
  }
  $("spool_bandwidth_hz").value = valveTable(sc).spool_bandwidth_hz;
  for (const el of document.querySelectorAll(".coord")) el.classList.toggle("hidden", sc.controller.kind !== "coordination");
  if (sc.payload && sc.payload.length) $("payload").value = sc.payload[0].mass;
  if (sc.wall && sc.wall.length) { $("wall_x").value = sc.wall[0].position; $("wall_k").value = sc.wall[0].stiffness; $("wall_b").value = sc.wall[0].damping; }
  $("scenario-name").textContent = `${sc.name}: ${sc.plant.kind}, ${sc.controller.kind} at ${sc.controller.rate_hz} Hz`;
}

function restart(sc) {
  if (state.wb) state.wb.free();
  state.wb = new Workbench(JSON.stringify(sc));
  state.sc = sc;
  state.cols = state.wb.columns().split(",");
  state.idx = Object.fromEntries(state.cols.map((c, i) => [c, i]));
  state.live = Object.fromEntries(state.cols.map((c) => [c, []]));
  state.rowsRead = 0;
  state.x_h = sc.plant.x0;
  state.simClock = 0; state.wallRun = 0; state.simRun = 0;
  state.recordFrom = null; $("record").textContent = "record"; $("r-rec").textContent = "off";
  state.verdict = null; state.verdictAt = -1;
  showError("");
}

function applyControls() {
  try {
    const sc = scenarioFromControls();
    for (const el of document.querySelectorAll(".coord")) el.classList.toggle("hidden", sc.controller.kind !== "coordination");
    restart(sc);
    controlsFromScenario(sc);
  } catch (e) {
    showError(e.message || String(e));
  }
}

// ---- stepping -------------------------------------------------------------

function wallArgs() {
  if (!$("wall_on").checked) return [NaN, 0, 0, true];
  return [Number($("wall_x").value), Number($("wall_k").value), Number($("wall_b").value), state.wallAbove];
}

// One piece: to tick `tick` with the hand moving to `x_h`.
function step(tick, x_h) {
  const [wx, wk, wb, above] = wallArgs();
  const payload = $("payload_on").checked ? Number($("payload").value) : 0;
  state.wb.advance(tick, x_h, payload, wx, wk, wb, above);
}

function pullRows() {
  const wb = state.wb;
  const n = wb.rows;
  if (n <= state.rowsRead) return;
  const flat = wb.rows_between(state.rowsRead, n);
  const nc = state.cols.length;
  for (let r = 0; r < flat.length / nc; r++) {
    for (let c = 0; c < nc; c++) state.live[state.cols[c]].push(flat[r * nc + c]);
  }
  state.rowsRead = n;
  const t = state.live.t;
  const cut = t.length ? t[t.length - 1] - SPAN_S - 1 : 0;
  let k = 0;
  while (k < t.length && t[k] < cut) k++;
  if (k > 256) for (const c of state.cols) state.live[c].splice(0, k);
}

function frame(now) {
  const wb = state.wb;
  if (wb && !state.paused && !wb.done && state.lastFrame !== null) {
    const dt = Math.min((now - state.lastFrame) / 1000, 0.05);
    state.simClock += dt;
    // Pieces end on controller ticks: the loop at the scenario's rate.
    const every = Math.max(1, Math.round(wb.controller_period / wb.step));
    const tick = Math.floor(state.simClock / wb.controller_period) * every;
    if (tick > wb.tick) {
      const t0 = performance.now(), s0 = wb.time;
      step(tick, state.x_h);
      state.wallRun += (performance.now() - t0) / 1000;
      state.simRun += wb.time - s0;
    }
  }
  state.lastFrame = now;
  try {
    if (wb) { pullRows(); draw(); }
  } finally {
    requestAnimationFrame(frame);
  }
}

// ---- drawing --------------------------------------------------------------

const COLORS = ["#1f77b4", "#ff7f0e", "#555", "#2ca02c", "#d62728", "#9467bd"];

function fitCanvas(cv) {
  const r = cv.getBoundingClientRect();
  const d = window.devicePixelRatio || 1;
  if (cv.width !== Math.round(r.width * d) || cv.height !== Math.round(r.height * d)) { cv.width = Math.round(r.width * d); cv.height = Math.round(r.height * d); }
  const g = cv.getContext("2d");
  g.setTransform(d, 0, 0, d, 0, 0);
  return [g, r.width, r.height];
}

function niceTicks(lo, hi, n) {
  const span = hi - lo || 1;
  const raw = span / n, mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12 * span; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

const fmt = (v) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-2 && v !== 0) ? v.toExponential(1) : String(+v.toPrecision(3)));

// A line chart of series [{label, x: array, y: array, color, dash, points}] over x in view.
function plot(cv, title, series, view, opts = {}) {
  const [g, w, h] = fitCanvas(cv);
  g.clearRect(0, 0, w, h);
  const L = 58, R = 8, T = 16, B = 18;
  let [x0, x1] = view;
  let lo = Infinity, hi = -Infinity;
  for (const s of series) {
    for (let i = 0; i < s.x.length; i++) {
      if (s.x[i] < x0 || s.x[i] > x1) continue;
      const v = s.y[i];
      if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
    }
  }
  if (opts.y) [lo, hi] = opts.y;
  if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
  if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { lo -= 1e-9 + Math.abs(lo) * 0.1; hi += 1e-9 + Math.abs(hi) * 0.1; }
  const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
  const X = (x) => L + ((x - x0) / (x1 - x0)) * (w - L - R);
  const Y = (y) => T + (1 - (y - lo) / (hi - lo)) * (h - T - B);
  g.font = "10px system-ui"; g.fillStyle = "#666"; g.strokeStyle = "#eee"; g.lineWidth = 1;
  for (const v of niceTicks(lo, hi, 4)) { g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(w - R, Y(v)); g.stroke(); g.fillText(fmt(v), 2, Y(v) + 3); }
  for (const v of niceTicks(x0, x1, 6)) { g.fillText(fmt(v), X(v) - 8, h - 5); }
  g.save(); g.beginPath(); g.rect(L, T, w - L - R, h - T - B); g.clip();
  series.forEach((s, k) => {
    g.strokeStyle = g.fillStyle = s.color || COLORS[k % COLORS.length];
    g.setLineDash(s.dash || []);
    g.lineWidth = 1.2;
    if (s.points) {
      for (let i = 0; i < s.x.length; i++) if (Number.isFinite(s.y[i])) { g.fillStyle = s.colors ? s.colors[i] : g.strokeStyle; g.fillRect(X(s.x[i]) - 2, Y(s.y[i]) - 2, 4, 4); }
      return;
    }
    g.beginPath();
    let pen = false;
    const stride = Math.max(1, Math.floor(s.x.length / (4 * w)));
    for (let i = 0; i < s.x.length; i += stride) {
      if (s.x[i] < x0 - (x1 - x0) * 0.01 || s.x[i] > x1 + (x1 - x0) * 0.01 || !Number.isFinite(s.y[i])) { pen = false; continue; }
      if (pen) g.lineTo(X(s.x[i]), Y(s.y[i])); else { g.moveTo(X(s.x[i]), Y(s.y[i])); pen = true; }
    }
    g.stroke();
  });
  g.restore(); g.setLineDash([]);
  g.font = "11px system-ui"; g.fillStyle = "#222"; g.fillText(title, L, 11);
  let lx = L + g.measureText(title).width + 14;
  series.forEach((s, k) => { if (!s.label) return; g.fillStyle = s.color || COLORS[k % COLORS.length]; g.fillText(s.label, lx, 11); lx += g.measureText(s.label).width + 12; });
}

function tail(col, from) { return state.live[col].slice(from); }

function draw() {
  const lv = state.live, t = lv.t;
  if (!t.length) return;
  const tEnd = t[t.length - 1];
  const view = [Math.max(0, tEnd - SPAN_S), Math.max(SPAN_S, tEnd)];
  let from = 0;
  while (from < t.length && t[from] < view[0]) from++;
  const tt = t.slice(from);
  const s = (col, label, color, dash) => ({ label, x: tt, y: tail(col, from), color, dash });
  plot($("c-force"), "force [N]", [s("f_a", "F_a", COLORS[0]), s("rho_f_h", "ρF_h", COLORS[1])], view);
  plot($("c-motion"), "position [m]", [s("x_p", "x_p", COLORS[0]), s("x_v", "x_v", COLORS[2], [4, 3])], view);
  const [w0, tol, smin] = state.wb.passivity();
  const bound = -w0 - tol;
  plot($("c-energy"), "energy [J]", [s("supply_j", "∫P_total", COLORS[3]), s("storage_j", "W − W(0)", COLORS[0]), { label: "bound −W(0) − tol", x: [view[0], view[1]], y: [bound, bound], color: COLORS[4], dash: [5, 4] }], view);
  const sat = tail("status", from).map((b) => ((b & SATURATED) !== 0 ? 1 : NaN));
  plot($("c-valve"), "valve [-]", [s("u", "u (command)", COLORS[0]), s("spool", "spool", COLORS[1]), { label: "saturated", x: tt, y: sat, color: COLORS[4], points: true }], view, { y: [-1, 1] });
  plot($("c-damping"), "virtual damping [N·s/m]", [s("c_v_ctrl", "c_v", COLORS[5])], view);
  drawTrack();
  readout(tEnd);
}

function drawTrack() {
  const cv = $("track");
  const [g, w, h] = fitCanvas(cv);
  const half = stroke(state.sc) / 2;
  const X = (x) => 20 + ((x + half) / (2 * half)) * (w - 40);
  g.clearRect(0, 0, w, h);
  g.fillStyle = "#ddd"; g.fillRect(X(-half), h / 2 - 4, X(half) - X(-half), 8);
  const lv = state.live, n = lv.t.length - 1;
  if ($("wall_on").checked) {
    const wx = Number($("wall_x").value);
    g.fillStyle = "#a55"; g.fillRect(state.wallAbove ? X(wx) : X(wx) - 8, 10, 8, h - 20);
  }
  const mark = (x, color, r, label) => { g.fillStyle = color; g.beginPath(); g.arc(X(x), h / 2, r, 0, 7); g.fill(); g.font = "10px system-ui"; g.fillText(label, X(x) - 8, h / 2 - r - 4); };
  mark(lv.x_v[n], "#999", 7, "x_v");
  mark(lv.x_p[n], COLORS[0], 12, "x_p");
  mark(state.x_h, COLORS[1], 6, "hand");
  if ($("payload_on").checked) { g.fillStyle = "#444"; g.fillRect(X(lv.x_p[n]) - 10, h / 2 + 14, 20, 14); }
  g.fillStyle = "#666"; g.font = "10px system-ui";
  g.fillText(`${fmt(-half)} m`, 4, h - 4); g.fillText(`${fmt(half)} m`, w - 40, h - 4);
}

function readout(tEnd) {
  const wb = state.wb, lv = state.live, t = lv.t;
  $("r-t").textContent = tEnd.toFixed(2) + (wb.done ? (Number.isFinite(wb.diverged_at) ? ` (diverged at ${wb.diverged_at.toFixed(4)} s)` : " (session ended)") : "");
  $("r-rt").textContent = state.wallRun > 0 ? `${(state.simRun / state.wallRun).toFixed(1)}× (stepping only)` : "-";
  if (tEnd - state.verdictAt > 0.5 || wb.done) {
    state.verdict = JSON.parse(wb.verdict(JUDGE_S));
    state.verdictAt = tEnd;
  }
  const v = state.verdict;
  $("r-verdict").textContent = `${v.stability} (A = ${fmt(v.osc_amplitude_n)} N, A* = ${fmt(v.osc_threshold_n)} N)`;
  $("r-verdict").className = v.stability === "stable" ? "good" : v.stability === "oscillating" ? "warn" : "bad";
  const [w0, tol, smin] = wb.passivity();
  const passive = smin >= -w0 - tol && !Number.isFinite(wb.diverged_at);
  $("r-passive").textContent = `${passive ? "passive" : "NOT passive"}: min ∫P = ${fmt(smin)} J ≥ ${fmt(-w0 - tol)} J`;
  $("r-passive").className = passive ? "good" : "bad";
  let from = 0;
  while (from < t.length && t[from] < tEnd - JUDGE_S) from++;
  let e2 = 0, r2 = 0, sat = 0, n = 0;
  for (let i = from; i < t.length; i++) { const e = lv.f_a[i] - lv.rho_f_h[i]; e2 += e * e; r2 += lv.rho_f_h[i] ** 2; sat += lv.status[i] & SATURATED ? 1 : 0; n++; }
  $("r-ratio").textContent = r2 > 0 ? fmt(Math.sqrt(e2 / r2)) : "-";
  $("r-sat").textContent = n ? `${((100 * sat) / n).toFixed(1)} %` : "-";
  $("r-cv").textContent = fmt(lv.c_v_ctrl[t.length - 1]);
}

// ---- recording ------------------------------------------------------------

// CSV in trace.csv's columns; numbers as the shortest text that reads back
// to the same double, NaN as an empty field (as pandas writes it).
function csvOf(cols, flat) {
  const nc = cols.length, lines = [cols.join(",")];
  for (let r = 0; r < flat.length / nc; r++) {
    const row = new Array(nc);
    for (let c = 0; c < nc; c++) { const v = flat[r * nc + c]; row[c] = Number.isFinite(v) ? String(v) : Number.isNaN(v) ? "" : v > 0 ? "inf" : "-inf"; }
    lines.push(row.join(","));
  }
  return lines.join("\n") + "\n";
}

function recordingCsv() {
  const wb = state.wb;
  return csvOf(state.cols, wb.rows_between(state.recordFrom ?? 0, wb.rows));
}

function toggleRecord() {
  if (state.recordFrom === null) {
    state.recordFrom = state.wb.rows;
    $("record").textContent = "stop and save";
    $("r-rec").textContent = `from t = ${state.wb.time.toFixed(3)} s`;
    return;
  }
  const blob = new Blob([recordingCsv()], { type: "text/csv" });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `${state.sc.name}_workbench_trace.csv`;
  document.body.appendChild(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  state.recordFrom = null;
  $("record").textContent = "record"; $("r-rec").textContent = "off";
}

// ---- results viewer -------------------------------------------------------

function parseCsv(text) {
  const lines = text.split(/\r?\n/).filter((l) => l.length);
  const head = lines[0].split(",");
  const cols = Object.fromEntries(head.map((h) => [h, []]));
  for (const l of lines.slice(1)) {
    const f = l.split(",");
    head.forEach((h, i) => { const s = f[i]; const v = s === "" || s === undefined ? NaN : Number(s); cols[h].push(Number.isNaN(v) && s !== "" && s !== undefined && !/^nan$/i.test(s) ? s : v); });
  }
  return { head, cols };
}

// A chart that zooms (wheel) and pans (drag) in x; double-click resets.
function zoomChart(parent, title, seriesFn, full, opts = {}) {
  const cv = document.createElement("canvas");
  parent.appendChild(cv);
  let view = full.slice();
  const redraw = () => plot(cv, title, seriesFn(), view, opts);
  cv.addEventListener("wheel", (e) => {
    e.preventDefault();
    const r = cv.getBoundingClientRect(), f = (e.clientX - r.left - 58) / (r.width - 66);
    const x = view[0] + f * (view[1] - view[0]), k = e.deltaY > 0 ? 1.25 : 0.8;
    view = [x - (x - view[0]) * k, x + (view[1] - x) * k];
    redraw();
  }, { passive: false });
  let drag = null;
  cv.addEventListener("pointerdown", (e) => { drag = [e.clientX, view.slice()]; cv.setPointerCapture(e.pointerId); });
  cv.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const r = cv.getBoundingClientRect(), dx = ((e.clientX - drag[0]) / (r.width - 66)) * (drag[1][1] - drag[1][0]);
    view = [drag[1][0] - dx, drag[1][1] - dx]; redraw();
  });
  cv.addEventListener("pointerup", () => { drag = null; });
  cv.addEventListener("dblclick", () => { view = full.slice(); redraw(); });
  redraw();
  return cv;
}

function showTrace(cols) {
  const box = $("results-charts");
  const t = cols.t, full = [t[0], t[t.length - 1]];
  const s = (c, label, color, dash) => ({ label, x: t, y: cols[c], color, dash });
  const err = cols.f_a.map((v, i) => v - cols.rho_f_h[i]);
  zoomChart(box, "force [N]", () => [s("f_a", "F_a", COLORS[0]), s("rho_f_h", "ρF_h", COLORS[1])], full);
  zoomChart(box, "force error F_a − ρF_h [N]", () => [{ label: "", x: t, y: err, color: COLORS[4] }], full);
  zoomChart(box, "position [m]", () => [s("x_p", "x_p", COLORS[0]), s("x_v", "x_v", COLORS[2], [4, 3])], full);
  zoomChart(box, "valve [-]", () => [s("u", "u", COLORS[0]), s("spool", "spool", COLORS[1])], full, { y: [-1, 1] });
  zoomChart(box, "energy [J]", () => [s("supply_j", "∫P_total", COLORS[3]), s("storage_j", "W − W(0)", COLORS[0]), s("controller_j", "D", COLORS[5]), s("discretisation_j", "E_disc", COLORS[2])], full);
}

function showSweep(csv) {
  const numeric = csv.head.filter((h) => csv.cols[h].some((v) => typeof v === "number" && Number.isFinite(v)));
  const label = ["label", "stability", "class"].find((h) => csv.head.includes(h));
  for (const id of ["sweep-x", "sweep-y"]) $(id).innerHTML = numeric.map((h) => `<option>${h}</option>`).join("");
  $("sweep-y").value = numeric.includes("force_tracking_rms_ratio") ? "force_tracking_rms_ratio" : numeric[Math.min(1, numeric.length - 1)];
  $("sweep-axes").classList.remove("hidden");
  const palette = { stable: "#2ca02c", oscillating: "#ff7f0e", unstable: "#d62728" };
  const render = () => {
    const box = $("results-charts");
    box.innerHTML = "";
    const x = csv.cols[$("sweep-x").value], y = csv.cols[$("sweep-y").value];
    const fin = x.filter(Number.isFinite);
    const full = [Math.min(...fin), Math.max(...fin)];
    if (full[0] === full[1]) { full[0] -= 1; full[1] += 1; }
    const colors = label ? csv.cols[label].map((l) => palette[l] || "#1f77b4") : null;
    zoomChart(box, `${$("sweep-y").value} against ${$("sweep-x").value}${label ? ` (colour: ${label})` : ""}`, () => [{ label: "", x, y, points: true, colors }], full);
  };
  $("sweep-x").onchange = render; $("sweep-y").onchange = render;
  render();
}

async function openResults(files) {
  $("results-charts").innerHTML = ""; $("summary").innerHTML = ""; $("sweep-axes").classList.add("hidden");
  try {
    for (const f of files) {
      const text = await f.text();
      if (f.name.endsWith(".json")) {
        const s = JSON.parse(text);
        const rows = Object.entries(s).filter(([, v]) => typeof v !== "object" || v === null).map(([k, v]) => `<tr><td>${k}</td><td>${typeof v === "number" ? fmt(v) : v}</td></tr>`);
        $("summary").innerHTML = `<table>${rows.join("")}</table>`;
      } else {
        const csv = parseCsv(text);
        if (csv.head.includes("t") && csv.head.includes("f_a") && csv.head.includes("rho_f_h")) showTrace(csv.cols);
        else showSweep(csv);
      }
    }
    showError("");
  } catch (e) {
    showError(`${e.message || e}`);
  }
}

// ---- wiring ---------------------------------------------------------------

function hookTrack() {
  const cv = $("track");
  const toX = (e) => {
    const r = cv.getBoundingClientRect(), half = stroke(state.sc) / 2;
    const x = ((e.clientX - r.left - 20) / (r.width - 40)) * 2 * half - half;
    return Math.max(-1.2 * half, Math.min(1.2 * half, x));
  };
  cv.addEventListener("pointerdown", (e) => { state.dragging = true; cv.setPointerCapture(e.pointerId); state.x_h = toX(e); });
  cv.addEventListener("pointermove", (e) => { if (state.dragging) state.x_h = toX(e); });
  const up = () => { state.dragging = false; };
  cv.addEventListener("pointerup", up); cv.addEventListener("pointercancel", up);
}

async function main() {
  await init();
  let text = null;
  // ?scenario=URL (TOML or JSON; `fluidamp workbench` serves scenario.json), else the default scenario.
  const q = new URLSearchParams(location.search).get("scenario");
  try {
    if (q) {
      const r = await fetch(q);
      if (!r.ok) throw new Error(`${q}: ${r.status} ${r.statusText}`);
      text = await r.text();
    }
    state.base = JSON.parse(text ? scenario_json(text, q) : default_scenario_json());
  } catch (e) {
    showError(e.message || String(e));
    state.base = JSON.parse(default_scenario_json());
  }
  controlsFromScenario(state.base);
  restart(state.base);
  for (const el of document.querySelectorAll("#kind, input[data-key], #spool_bandwidth_hz, #extra")) el.addEventListener("change", applyControls);
  $("wall_on").addEventListener("change", () => { state.wallAbove = Number($("wall_x").value) > state.live.x_p[state.live.x_p.length - 1]; });
  $("reset").onclick = applyControls;
  $("pause").onclick = () => { state.paused = !state.paused; $("pause").textContent = state.paused ? "run" : "pause"; };
  $("record").onclick = toggleRecord;
  $("scenario-file").onchange = async (e) => {
    const f = e.target.files[0];
    if (!f) return;
    try { state.base = JSON.parse(scenario_json(await f.text(), f.name)); $("extra").value = ""; controlsFromScenario(state.base); restart(state.base); } catch (err) { showError(err.message || String(err)); }
  };
  $("results-files").onchange = (e) => openResults([...e.target.files]);
  for (const [tab, show, hide] of [["tab-bench", "bench", "results"], ["tab-results", "results", "bench"]]) {
    $(tab).onclick = () => { $(show).classList.remove("hidden"); $(hide).classList.add("hidden"); document.querySelectorAll("nav button").forEach((b) => b.classList.toggle("on", b.id === tab)); };
  }
  hookTrack();
  requestAnimationFrame(frame);
  window.fluidampWorkbench = api;
  document.body.dataset.ready = "1";
}

// What scripts and tests drive (the controls and the drag go through the page itself).
const api = {
  state,
  scenario: () => state.sc,
  inputs: () => state.wb.inputs_json(),
  recording: recordingCsv,
  pause(on) { state.paused = on; },
  // Closed loop as fast as it goes for `seconds` of simulated time with the
  // hand moving sinusoidally (one piece per controller period): simulated
  // seconds per wall-clock second.
  speed(seconds) {
    const wb = state.wb, h = wb.step, every = Math.max(1, Math.round(wb.controller_period / h));
    const t0 = performance.now(), n0 = wb.tick, x0 = state.sc.plant.x0;
    const n1 = n0 + Math.round(seconds / h);
    for (let n = n0 + every; n <= n1; n += every) step(n, x0 + 0.02 * Math.sin(2 * Math.PI * 0.5 * n * h));
    const wall = (performance.now() - t0) / 1000;
    return { sim_s: (wb.tick - n0) * h, wall_s: wall, realtime_factor: ((wb.tick - n0) * h) / wall, control_rate_hz: 1 / wb.controller_period };
  },
};

main().catch((e) => showError(e.message || String(e)));

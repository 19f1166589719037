// toponav browser app: plain JavaScript, no build step. Talks to the JSON API of `toponav serve`.
"use strict";

const $ = (id) => document.getElementById(id);
const tabId = sessionStorage.getItem("toponav-tab") || Math.random().toString(36).slice(2, 14);
sessionStorage.setItem("toponav-tab", tabId);

const state = {
  worlds: [], methods: [], map: null, mapImage: null, places: {}, order: [], topomap: null,
  run: null, ws: null, frame: null, stats: { frames: 0, first: 0, last: 0 }, trail: [],
  liveMap: null, liveWorld: null,
};
window.toponav = state;

function message(el, text, ok) {
  el.textContent = text || "";
  el.classList.toggle("ok", !!ok);
}

async function api(method, url, body) {
  const opts = { method };
  if (body instanceof FormData) opts.body = body;
  else if (body !== undefined) { opts.body = JSON.stringify(body); opts.headers = { "Content-Type": "application/json" }; }
  const res = await fetch(url, opts);
  const doc = await res.json().catch(() => ({ error: `HTTP ${res.status}` }));
  if (!res.ok) throw new Error(doc.error || `HTTP ${res.status}`);
  return doc;
}

function loadImage(src) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = reject;
    img.src = src;
  });
}

// A map picture fitted into a canvas, with metres <-> canvas pixel conversions.
class MapView {
  constructor(canvas, info, image) {
    this.canvas = canvas; this.info = info; this.image = image;
    this.s = Math.min(canvas.width / info.width, canvas.height / info.height);
  }
  toCanvas(x, y) {
    const i = this.info;
    return [((x - i.origin[0]) / i.resolution) * this.s, (i.height - (y - i.origin[1]) / i.resolution) * this.s];
  }
  toMetres(cx, cy) {
    const i = this.info;
    return [i.origin[0] + (cx / this.s) * i.resolution, i.origin[1] + (i.height - cy / this.s) * i.resolution];
  }
  metres(d) { return (d / this.info.resolution) * this.s; }
  clear() {
    const g = this.canvas.getContext("2d");
    g.fillStyle = "#fff"; g.fillRect(0, 0, this.canvas.width, this.canvas.height);
    g.imageSmoothingEnabled = true;
    g.drawImage(this.image, 0, 0, this.info.width * this.s, this.info.height * this.s);
    return g;
  }
  // Client (page) coordinates of a point in metres: what a mouse must click.
  client(x, y) {
    const r = this.canvas.getBoundingClientRect();
    const [cx, cy] = this.toCanvas(x, y);
    return [r.left + cx * (r.width / this.canvas.width), r.top + cy * (r.height / this.canvas.height)];
  }
}
state.MapView = MapView;

function eventCanvasXY(canvas, ev) {
  const r = canvas.getBoundingClientRect();
  return [(ev.clientX - r.left) * (canvas.width / r.width), (ev.clientY - r.top) * (canvas.height / r.height)];
}

// ---- 1. map sources ------------------------------------------------------------------------
document.querySelectorAll(".tabs button").forEach((b) => b.addEventListener("click", () => {
  document.querySelectorAll(".tabs button").forEach((o) => o.classList.toggle("active", o === b));
  document.querySelectorAll(".source").forEach((s) => s.classList.toggle("hidden", s.id !== `src-${b.dataset.source}`));
}));

async function init() {
  state.worlds = await api("GET", "/api/worlds");
  state.methods = await api("GET", "/api/methods");
  for (const sel of [$("world-select"), ...document.querySelectorAll(".world-choice")]) {
    if (sel.classList.contains("world-choice")) sel.add(new Option("nothing bundled (its own walls)", "own"));
    for (const w of state.worlds) sel.add(new Option(`${w.name}: ${w.description}`, w.name));
  }
  for (const m of state.methods) $("method").add(new Option(`${m.name} (${m.priors.join(", ")})`, m.name));
  initDrawing();
}

async function useMap(info) {
  state.map = info;
  state.mapImage = await loadImage(`${info.image}?${Date.now()}`);
  state.places = {}; state.order = []; state.topomap = null;
  $("map-title").textContent = `· ${info.kind} ${info.name} (${info.width} x ${info.height} px, ${info.resolution.toPrecision(3)} m/px)`;
  $("places-section").classList.remove("hidden");
  $("run-section").classList.remove("hidden");
  $("build-topomap").classList.toggle("hidden", !(info.kind === "plan" || info.kind === "world"));
  $("topomap-stats").textContent = "";
  const dl = $("place-suggestions"); dl.innerHTML = "";
  for (const n of Object.keys(info.world_places || {})) dl.appendChild(new Option(n));
  const rw = $("run-world"); rw.innerHTML = "";
  if (info.kind === "world") rw.add(new Option(info.world, info.world));
  else {
    rw.add(new Option("its own walls", "own"));
    for (const w of state.worlds) rw.add(new Option(w.name, w.name));
    if (info.world) rw.value = info.world;
  }
  $("method").value = info.kind === "sketch" || info.kind === "drawing" ? "sketch" : info.kind === "plan" ? "topometric" : "metric";
  state.view = new MapView($("map-view"), info, state.mapImage);
  drawPlaces(); refreshPlaceList();
  message($("map-message"), `map ready: ${info.name}`, true);
}

$("use-world").addEventListener("click", async () => {
  const fd = new FormData(); fd.append("kind", "world"); fd.append("world", $("world-select").value);
  try { await useMap(await api("POST", "/api/maps", fd)); } catch (e) { message($("map-message"), e.message); }
});

$("plan-file").addEventListener("change", async () => {
  const f = $("plan-file").files[0];
  if (!f) return;
  const img = await loadImage(URL.createObjectURL(f)).catch(() => null);
  const c = $("plan-preview");
  if (!img) { c.classList.add("hidden"); return; }
  c.classList.remove("hidden");
  const s = Math.min(900 / img.width, 600 / img.height, 1);
  c.width = Math.round(img.width * s); c.height = Math.round(img.height * s);
  c.getContext("2d").drawImage(img, 0, 0, c.width, c.height);
  c.dataset.scale = String(s); c.dataset.clicks = "";
});
$("plan-preview").addEventListener("click", (ev) => {
  const c = $("plan-preview"), s = Number(c.dataset.scale);
  const [x, y] = eventCanvasXY(c, ev);
  const pts = (c.dataset.clicks ? c.dataset.clicks.split(",") : []).concat([(x / s).toFixed(1), (y / s).toFixed(1)]).slice(-4);
  c.dataset.clicks = pts.join(",");
  const g = c.getContext("2d"); g.fillStyle = "#d00"; g.beginPath(); g.arc(x, y, 4, 0, 7); g.fill();
  if (pts.length === 4) { $("plan-scale-points").value = `${pts.join(",")},`; $("plan-resolution").value = ""; $("plan-scale-points").focus(); }
});

async function upload(kind, file, fields) {
  const fd = new FormData();
  fd.append("kind", kind);
  fd.append("file", file, file.name || `${kind}.png`);
  for (const [k, v] of Object.entries(fields)) if (v !== "" && v !== undefined && v !== null) fd.append(k, v);
  message($("map-message"), "importing...", true);
  try { await useMap(await api("POST", "/api/maps", fd)); } catch (e) { message($("map-message"), e.message); }
}

$("upload-plan").addEventListener("click", () => {
  const f = $("plan-file").files[0];
  if (!f) return message($("map-message"), "file: choose a plan image first");
  upload("plan", f, { resolution: $("plan-resolution").value.trim(), scale_points: $("plan-scale-points").value.trim() });
});
$("upload-sketch").addEventListener("click", () => {
  const f = $("sketch-file").files[0];
  if (!f) return message($("map-message"), "file: choose a sketch photo first");
  upload("sketch", f, { approx_resolution: $("sketch-resolution").value.trim(), world: $("sketch-world").value });
});

// ---- drawing: pen, eraser, straight lines, undo ---------------------------------------------
function initDrawing() {
  const c = $("draw"), g = c.getContext("2d");
  g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
  const undo = [];
  let tool = "pen", down = null, last = null, before = null;
  const pen = () => { g.lineCap = "round"; g.lineJoin = "round";
    g.strokeStyle = tool === "pen" ? "#000" : "#fff"; g.lineWidth = tool === "pen" ? 4 : 18; };
  const setTool = (t) => { tool = t; $("tool-pen").classList.toggle("active", t === "pen"); $("tool-eraser").classList.toggle("active", t === "eraser"); };
  $("tool-pen").addEventListener("click", () => setTool("pen"));
  $("tool-eraser").addEventListener("click", () => setTool("eraser"));
  $("undo").addEventListener("click", () => { if (undo.length) g.putImageData(undo.pop(), 0, 0); });
  $("clear").addEventListener("click", () => { undo.push(g.getImageData(0, 0, c.width, c.height)); g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height); });
  c.addEventListener("mousedown", (ev) => {
    before = g.getImageData(0, 0, c.width, c.height);
    undo.push(before); if (undo.length > 50) undo.shift();
    down = last = eventCanvasXY(c, ev);
  });
  c.addEventListener("mousemove", (ev) => {
    if (!down) return;
    const p = eventCanvasXY(c, ev);
    pen();
    if ($("tool-line").checked) { g.putImageData(before, 0, 0); g.beginPath(); g.moveTo(...down); g.lineTo(...p); g.stroke(); }
    else { g.beginPath(); g.moveTo(...last); g.lineTo(...p); g.stroke(); last = p; }
  });
  const end = (ev) => {
    if (!down) return;
    const p = ev ? eventCanvasXY(c, ev) : last;
    pen();
    if ($("tool-line").checked) { g.putImageData(before, 0, 0); g.beginPath(); g.moveTo(...down); g.lineTo(...p); g.stroke(); }
    down = null;
  };
  c.addEventListener("mouseup", end);
  c.addEventListener("mouseleave", () => { if (down) end(null); });
  $("use-drawing").addEventListener("click", () => c.toBlob((blob) => {
    upload("drawing", new File([blob], "drawing.png", { type: "image/png" }),
      { approx_resolution: $("draw-resolution").value.trim(), world: $("draw-world").value });
  }, "image/png"));
}

// ---- 2. places -------------------------------------------------------------------------------
let pending = null, dragging = null;

function drawPlaces() {
  const v = state.view; if (!v) return;
  const g = v.clear();
  if (state.topomap) {
    g.strokeStyle = "#e08a00"; g.lineWidth = 1.5;
    for (const e of state.topomap.edges) {
      g.beginPath(); e.path.forEach(([x, y], i) => { const [cx, cy] = v.toCanvas(x, y); i ? g.lineTo(cx, cy) : g.moveTo(cx, cy); }); g.stroke();
    }
    for (const n of state.topomap.nodes) {
      const [cx, cy] = v.toCanvas(...n.xy);
      g.fillStyle = n.kind === "junction" ? "#c0392b" : n.kind === "room" ? "#2e86c1" : "#e08a00";
      g.beginPath(); g.arc(cx, cy, 3.5, 0, 7); g.fill();
    }
  }
  g.font = "13px sans-serif";
  for (const n of state.order) {
    const [cx, cy] = v.toCanvas(...state.places[n]);
    g.fillStyle = "#0a8a3a"; g.beginPath(); g.arc(cx, cy, 6, 0, 7); g.fill();
    g.fillStyle = "#000"; g.fillText(n, cx + 8, cy - 6);
  }
  if (pending) { const [cx, cy] = v.toCanvas(...pending); g.strokeStyle = "#0a8a3a"; g.beginPath(); g.arc(cx, cy, 7, 0, 7); g.stroke(); }
}

function refreshPlaceList() {
  const ul = $("place-list"); ul.innerHTML = "";
  for (const n of state.order) {
    const li = document.createElement("li");
    const [x, y] = state.places[n];
    li.innerHTML = `<span class="pname"></span><small>(${x.toFixed(1)}, ${y.toFixed(1)}) m</small>`;
    li.querySelector(".pname").textContent = n;
    const del = document.createElement("button"); del.textContent = "delete"; del.dataset.place = n;
    del.addEventListener("click", () => { delete state.places[n]; state.order = state.order.filter((o) => o !== n); refreshPlaceList(); drawPlaces(); });
    li.appendChild(del); ul.appendChild(li);
  }
  const st = $("start"), prev = st.value; st.innerHTML = "";
  for (const n of state.order) st.add(new Option(n, n));
  if (state.order.includes(prev)) st.value = prev;
  $("tasks").value = state.order.filter((n) => n !== st.value).join(",");
}
$("start").addEventListener("change", () => { $("tasks").value = state.order.filter((n) => n !== $("start").value).join(","); });

function placeAt(cx, cy) {
  const v = state.view;
  for (const n of state.order) { const [px, py] = v.toCanvas(...state.places[n]); if (Math.hypot(px - cx, py - cy) < 9) return n; }
  return null;
}

$("map-view").addEventListener("mousedown", (ev) => {
  const [cx, cy] = eventCanvasXY($("map-view"), ev);
  const hit = placeAt(cx, cy);
  if (hit) { dragging = { name: hit, moved: false }; return; }
  pending = state.view.toMetres(cx, cy);
  $("name-box").classList.remove("hidden"); $("place-name").value = ""; $("place-name").focus();
  drawPlaces();
});
$("map-view").addEventListener("mousemove", (ev) => {
  if (!dragging) return;
  const [cx, cy] = eventCanvasXY($("map-view"), ev);
  state.places[dragging.name] = state.view.toMetres(cx, cy); dragging.moved = true; drawPlaces();
});
window.addEventListener("mouseup", () => { if (dragging) { dragging = null; refreshPlaceList(); } });

function addPending() {
  const name = $("place-name").value.trim();
  if (!pending || !name) return;
  if (!/^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$/.test(name)) return message($("map-message"), `place name ${JSON.stringify(name)}: letters, digits, - _ . only`);
  if (!state.places[name]) state.order.push(name);
  state.places[name] = pending; pending = null;
  $("name-box").classList.add("hidden"); refreshPlaceList(); drawPlaces();
}
$("place-ok").addEventListener("click", addPending);
$("place-name").addEventListener("keydown", (ev) => { if (ev.key === "Enter") addPending(); if (ev.key === "Escape") $("place-cancel").click(); });
$("place-cancel").addEventListener("click", () => { pending = null; $("name-box").classList.add("hidden"); drawPlaces(); });

$("build-topomap").addEventListener("click", async () => {
  $("topomap-stats").textContent = "building...";
  try {
    state.topomap = await api("POST", `/api/maps/${state.map.id}/topomap`);
    const s = state.topomap.stats;
    $("topomap-stats").textContent = `${s.nodes} nodes (${Object.entries(s.kinds).map(([k, v]) => `${v} ${k}`).join(", ")}), ${s.edges} edges, built in ${s.build_s} s`;
    drawPlaces();
  } catch (e) { $("topomap-stats").textContent = e.message; }
});

// ---- 3. runs ---------------------------------------------------------------------------------
$("run").addEventListener("click", async () => {
  message($("run-message"), "");
  const body = {
    map: state.map.id, method: $("method").value, world: $("run-world").value, tab: tabId,
    places: Object.fromEntries(state.order.map((n) => [n, state.places[n]])), start: $("start").value,
    tasks: $("tasks").value.split(",").map((s) => s.trim()).filter(Boolean),
    seed: Number($("seed").value), speed: Number($("speed").value),
  };
  try {
    const run = await api("POST", "/api/runs", body);
    startLive(run);
  } catch (e) { message($("run-message"), e.message); }
});
$("stop").addEventListener("click", () => { if (state.ws) state.ws.send(JSON.stringify({ stop: true })); });
$("speed").addEventListener("change", () => { if (state.ws && state.ws.readyState === 1) state.ws.send(JSON.stringify({ speed: Number($("speed").value) })); });

async function startLive(run) {
  state.run = run; state.frame = null; state.trail = []; state.stats = { frames: 0, first: 0, last: 0 };
  $("results-section").classList.add("hidden");
  $("run").disabled = true; $("stop").disabled = false;
  const [mi, wi] = await Promise.all([loadImage(run.prior_map.image), loadImage(run.world_map.image)]);
  state.liveMap = new MapView($("live-map"), run.prior_map, mi);
  state.liveWorld = new MapView($("live-world"), run.world_map, wi);
  state.liveMap.clear(); state.liveWorld.clear();
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${run.websocket}`);
  state.ws = ws;
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") {
      const now = performance.now();
      for (const k of ["scan", "particles", "path"]) if (m[k]) m[k] = pairs(m[k]);
      if (!state.stats.frames) state.stats.first = now;
      state.stats.frames += 1; state.stats.last = now;
      state.prev = state.frame; state.prevAt = state.frameAt;
      state.frame = m; state.frameAt = now; state.trail.push(m.truth);
      if (!state.drawing) { state.drawing = true; requestAnimationFrame(drawLive); }
    } else if (m.type === "end") { endLive(m); } else if (m.type === "error") { message($("run-message"), m.error); }
  };
  ws.onclose = () => { $("run").disabled = false; $("stop").disabled = true; };
}

function pose(g, v, p, color) {
  const [cx, cy] = v.toCanvas(p[0], p[1]), r = Math.max(v.metres(0.3), 4);
  g.fillStyle = color; g.beginPath(); g.arc(cx, cy, r, 0, 7); g.fill();
  g.strokeStyle = color; g.lineWidth = 2; g.beginPath(); g.moveTo(cx, cy);
  g.lineTo(cx + 2.2 * r * Math.cos(p[2]), cy - 2.2 * r * Math.sin(p[2])); g.stroke();
}

// Flat whole centimetres [x0, y0, x1, y1, ...] -> [[x, y], ...] in metres.
function pairs(flat) {
  const out = new Array(flat.length >> 1);
  for (let i = 0; i < out.length; i++) out[i] = [flat[2 * i] / 100, flat[2 * i + 1] / 100];
  return out;
}

// The pose between the last two frames: at 1x the simulation yields 10 states a second, and the
// view is redrawn at the display's rate, moving the robot smoothly from the one to the other.
function between(a, b, u) {
  if (!a || !b) return b;
  let d = b[2] - a[2]; d = Math.atan2(Math.sin(d), Math.cos(d));
  return [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2] + u * d];
}

function drawLive() {
  const f0 = state.frame; if (!f0) { state.drawing = false; return; }
  const now = performance.now(), p = state.prev;
  const span = p ? Math.max(state.frameAt - state.prevAt, 1) : 1, u = p ? Math.min((now - state.frameAt) / span, 1) : 1;
  const f = { ...f0, truth: between(p && p.truth, f0.truth, u), estimate: between(p && p.estimate, f0.estimate, u) };
  state.draws = (state.draws || 0) + 1;
  const running = state.ws && state.ws.readyState === 1 && u < 1;
  if (running) requestAnimationFrame(drawLive); else state.drawing = false;
  const m = state.liveMap, w = state.liveWorld;
  let g = m.clear();
  g.fillStyle = "#0a8a3a"; g.font = "11px sans-serif";
  for (const n of state.order) { const [cx, cy] = m.toCanvas(...state.places[n]); g.beginPath(); g.arc(cx, cy, 4, 0, 7); g.fill(); g.fillText(n, cx + 5, cy - 4); }
  if (f.path) { g.strokeStyle = "#8e44ad"; g.lineWidth = 2; g.beginPath(); f.path.forEach(([x, y], i) => { const [cx, cy] = m.toCanvas(x, y); i ? g.lineTo(cx, cy) : g.moveTo(cx, cy); }); g.stroke(); }
  if (f.particles) { g.fillStyle = "#2e86c1aa"; for (const [x, y] of f.particles) { const [cx, cy] = m.toCanvas(x, y); g.fillRect(cx - 1, cy - 1, 2.5, 2.5); } }
  if (f.estimate) pose(g, m, f.estimate, "#1f5fbf");
  g = w.clear();
  g.strokeStyle = "#777"; g.lineWidth = 1.5; g.beginPath();
  state.trail.forEach((p, i) => { const [cx, cy] = w.toCanvas(p[0], p[1]); i ? g.lineTo(cx, cy) : g.moveTo(cx, cy); }); g.stroke();
  if (f.scan) { g.fillStyle = "#d62728"; for (const [x, y] of f.scan) { const [cx, cy] = w.toCanvas(x, y); g.fillRect(cx - 1, cy - 1, 2.5, 2.5); } }
  pose(g, w, f.truth, "#111");
  const st = state.stats, rate = st.frames > 1 ? (1000 * (st.frames - 1)) / (st.last - st.first) : 0;
  $("live-status").textContent = `t ${f.t.toFixed(1)} s · task ${f.task_index + 1}: to ${f.task} · v ${f.command[0].toFixed(2)} m/s · speed ${f.speed ? f.speed + "x" : "max"} · ${rate.toFixed(0)} updates/s`;
}

function endLive(run) {
  state.run = run;
  $("run").disabled = false; $("stop").disabled = true;
  message($("run-message"), run.state === "done" ? "run finished" : run.state === "stopped" ? "run stopped" : run.error, run.state !== "failed");
  const tb = $("results").querySelector("tbody"); tb.innerHTML = "";
  for (const r of run.records) {
    const tr = document.createElement("tr");
    const cells = [r.task + 1, r.from, r.goal, r.success ? "reached" : `failed: ${r.reason}`, r.time_s.toFixed(1), r.path_length_m.toFixed(1), r.collisions];
    for (const c of cells) { const td = document.createElement("td"); td.textContent = String(c); tr.appendChild(td); }
    tb.appendChild(tr);
  }
  const s = run.summary;
  $("summary").textContent = s ? `${s.succeeded} of ${s.tasks} tasks reached · success ${(100 * s.success_rate).toFixed(0)} %` : "";
  if (run.trajectory) $("trajectory").src = `${run.trajectory}?${Date.now()}`;
  $("dl-yaml").href = `/api/runs/${run.id}/scenario.yaml`;
  $("dl-zip").href = `/api/runs/${run.id}/scenario.zip`;
  $("results-section").classList.remove("hidden");
}

init().catch((e) => message($("map-message"), e.message));

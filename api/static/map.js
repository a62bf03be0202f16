// The operator map: plans, their uploads and the vehicle's live track, from the gcs API.
// Offline by design: no tiles, a bundled Natural Earth coastline and a graticule.
// Every API call carries the token pasted into the page (sessionStorage: this tab only).
// Event streams are read with fetch, since EventSource cannot send an Authorization header.
"use strict";

const $ = (id) => document.getElementById(id);
const R_EARTH = 6371008.8;
const COLORS = { path: "#1f6feb", target: "#e8590c", airspace: "#c62828", ignored: "#9e9e9e", exit: "#2e7d32", track: "#d6336c" };

// --- the API ------------------------------------------------------------------------
function token() { return sessionStorage.getItem("gcs-token") || ""; }

async function api(path, options = {}) {
  const headers = { ...(options.headers || {}) };
  if (token()) headers.Authorization = `Bearer ${token()}`;
  const r = await fetch(path, { ...options, headers });
  if (!r.ok) {
    let doc = {};
    try { doc = await r.json(); } catch (e) { /* not JSON */ }
    const issues = (doc.issues || []).map((i) => `${i.loc || "body"}: ${i.msg}`).join("\n");
    const err = new Error(`${r.status} ${doc.detail || r.statusText}${issues ? "\n" + issues : ""}`);
    err.status = r.status;
    throw err;
  }
  return r;
}
const getJSON = async (path) => (await api(path)).json();

function say(text, error = false) {
  const m = $("message");
  m.textContent = text;
  m.className = error ? "error" : "";
}

// DOM built with textContent only: plan names and errors come from users.
function el(tag, text, cls) {
  const e = document.createElement(tag);
  if (text !== undefined) e.textContent = text;
  if (cls) e.className = cls;
  return e;
}

const km = (m) => `${(m / 1000).toFixed(m < 10000 ? 2 : 1)} km`;
const clock = (s) => `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
const when = (t) => new Date(t * 1000).toLocaleString([], { dateStyle: "short", timeStyle: "short" });

// --- the map ------------------------------------------------------------------------
const map = L.map("map", { zoomSnap: 0.25, worldCopyJump: true, preferCanvas: false }).setView([20, 0], 2);
L.control.scale({ metric: true, imperial: false, maxWidth: 160 }).addTo(map);
const land = L.layerGroup().addTo(map);
const graticule = L.layerGroup().addTo(map);
const planLayer = L.featureGroup().addTo(map);
const trackLayer = L.layerGroup().addTo(map);

fetch("/static/vendor/natural-earth/land-110m.geojson").then((r) => r.json()).then((doc) => {
  L.geoJSON(doc, { interactive: false, style: { color: "#a3a08f", weight: 0.8, fillColor: "#f1efe4", fillOpacity: 1 } })
    .addTo(land);
});

function drawGraticule() {
  graticule.clearLayers();
  const b = map.getBounds();
  const span = Math.max(b.getNorth() - b.getSouth(), 1e-6);
  const step = [30, 10, 5, 2, 1, 0.5, 0.25, 0.1, 0.05].find((s) => span / s >= 3) || 0.05;
  const style = { color: "#7f95a8", weight: 0.6, opacity: 0.55, interactive: false };
  const w = Math.max(b.getWest(), -540), e = Math.min(b.getEast(), 540);
  const s = Math.max(b.getSouth(), -85), n = Math.min(b.getNorth(), 85);
  const digits = step < 1 ? 2 : 0;
  for (let lat = Math.ceil(s / step) * step; lat <= n; lat += step) {
    L.polyline([[lat, w], [lat, e]], style).addTo(graticule);
    L.marker([lat, w], { interactive: false, icon: L.divIcon({ className: "gcs-label", html: "", iconSize: null }) })
      .addTo(graticule).getElement().textContent = `${Math.abs(lat).toFixed(digits)}°${lat >= 0 ? "N" : "S"}`;
  }
  const labelLat = n - (n - s) * 0.004; // along the top edge (the scale bar has the bottom)
  for (let lon = Math.ceil(w / step) * step; lon <= e; lon += step) {
    L.polyline([[s, lon], [n, lon]], style).addTo(graticule);
    const l = ((lon + 540) % 360) - 180;
    L.marker([labelLat, lon], { interactive: false, icon: L.divIcon({ className: "gcs-label", html: "", iconSize: null }) })
      .addTo(graticule).getElement().textContent = `${Math.abs(l).toFixed(digits)}°${l >= 0 ? "E" : "W"}`;
  }
}
map.on("moveend", drawGraticule);
drawGraticule();

const legend = L.control({ position: "bottomright" });
legend.onAdd = () => {
  const d = el("div", undefined, "legend");
  for (const [label, color, dash] of [["planned path", COLORS.path], ["target", COLORS.target, true],
    ["airspace / margin", COLORS.airspace], ["exit leg", COLORS.exit, true], ["vehicle track", COLORS.track]]) {
    const row = el("div");
    const i = el("i", undefined, dash ? "dash" : "");
    i.style.borderTopColor = color;
    row.append(i, label);
    d.append(row);
  }
  return d;
};
legend.addTo(map);

// A point `dist` metres from `c` ([lat, lon]) at angle `a` (radians counter-clockwise from
// east): a local tangent plane, accurate to well under a pixel at an arc's size.
function offset(c, a, dist) {
  const lat = c[0] + (dist * Math.sin(a)) / R_EARTH * 180 / Math.PI;
  const lon = c[1] + (dist * Math.cos(a)) / (R_EARTH * Math.cos(c[0] * Math.PI / 180)) * 180 / Math.PI;
  return [lat, lon];
}
function angleFrom(c, p) {
  const dn = (p[0] - c[0]) * Math.PI / 180;
  const de = (p[1] - c[1]) * Math.PI / 180 * Math.cos(c[0] * Math.PI / 180);
  return Math.atan2(dn, de);
}
function segmentLatLngs(s) {
  if (s.type === "line" || !s.center_latlon) return [s.start_latlon, s.end_latlon];
  const a0 = angleFrom(s.center_latlon, s.start_latlon);
  const sweep = (s.radius > 0 ? s.length / s.radius : 0) * (s.turn === "L" ? 1 : -1);
  const n = Math.max(2, Math.ceil(Math.abs(sweep) / 0.05));
  const out = [];
  for (let k = 0; k <= n; k++) out.push(offset(s.center_latlon, a0 + (sweep * k) / n, s.radius_m));
  return out;
}

function label(latlng, text) {
  L.tooltip({ permanent: true, direction: "right", offset: [8, 0], className: "gcs-label", interactive: false })
    .setLatLng(latlng).setContent(el("span", text)).addTo(planLayer);
}

function tip(layer, lines, options = {}) {
  const d = el("div");
  lines.forEach((line, i) => d.append(i ? el("div", line) : el("b", line)));
  layer.bindTooltip(d, { sticky: true, ...options });
  return layer;
}

// Past this many zones their permanent labels would cover the map: names are in the tooltips.
const LABELLED_ZONES = 40;

function zoneLimits(plan, name) {
  // The vertical limits and active times as the scenario gave them.
  const z = ((plan.scenario && plan.scenario.airspaces) || []).find((s) => s.name === name);
  if (!z) return [];
  const out = [];
  if (z.lower_m != null || z.upper_m != null) {
    out.push(`${z.lower_m != null ? z.lower_m + " m" : "ground"} to ${z.upper_m != null ? z.upper_m + " m" : "unlimited"} ${z.reference || "AGL"}`);
  }
  for (const w of z.active || []) out.push(`active ${w.start} to ${w.end}`);
  return out;
}

function drawPlan(plan) {
  planLayer.clearLayers();
  const features = (plan.geojson || { features: [] }).features;
  const unit = plan.frame ? plan.frame.unit_m : 1;
  const zones = plan.airspaces || [];
  for (const a of zones) {
    const limits = zoneLimits(plan, a.name);
    if (a.polygon_latlon) {
      // A polygon zone: its vertices as given (edges are geodesics; at zone sizes Leaflet's straight
      // lines between them are within metres of those). The margin is in the tooltip.
      tip(L.polygon(a.polygon_latlon, { color: COLORS.airspace, weight: 1.5, fillOpacity: 0.14,
        className: "gcs-airspace gcs-polygon" }), [a.name, `${a.polygon_latlon.length} vertices`,
        `margin ${km(a.margin_m)}`, ...limits]).addTo(planLayer);
    } else {
      tip(L.circle([a.lat, a.lon], { radius: a.radius_m + a.margin_m, color: COLORS.airspace, weight: 1,
        dashArray: "4 4", fill: false, className: "gcs-margin" }), [a.name, `margin ${km(a.margin_m)}`]).addTo(planLayer);
      tip(L.circle([a.lat, a.lon], { radius: a.radius_m, color: COLORS.airspace, weight: 1.5, fillOpacity: 0.14,
        className: "gcs-airspace" }), [a.name, `radius ${km(a.radius_m)}`, `margin ${km(a.margin_m)}`, ...limits]).addTo(planLayer);
    }
    if (zones.length <= LABELLED_ZONES) label([a.lat, a.lon], a.name);
  }
  // Zones the planner left out (altitude band, active time), from the scenario the plan echoes.
  const given = new Map(((plan.scenario && plan.scenario.airspaces) || []).map((z) => [z.name, z]));
  for (const item of plan.ignored_airspaces || []) {
    const z = given.get(item.name);
    if (!z || (z.polygon ? z.polygon[0].lat === undefined : z.lat === undefined)) continue;  // local frame
    const style = { color: COLORS.ignored, weight: 1, dashArray: "3 3", fillOpacity: 0.05, className: "gcs-ignored" };
    const shape = z.polygon ? L.polygon(z.polygon.map((p) => [p.lat, p.lon]), style)
      : L.circle([z.lat, z.lon], { radius: z.radius_m, ...style });
    tip(shape, [z.name, `left out: ${item.reason}`]).addTo(planLayer);
  }
  for (const f of features) {
    const role = f.properties.role;
    const ll = (c) => [c[1], c[0]];
    if (role === "target") {
      const first = ll(f.geometry.coordinates[0]);
      L.circleMarker(first, { radius: 5, color: "#fff", weight: 2, fillColor: COLORS.target, fillOpacity: 1,
        interactive: false, className: "gcs-target-start" }).addTo(planLayer);
      label(first, (plan.scenario && plan.scenario.target && plan.scenario.target.name) || "target");
      tip(L.polyline(f.geometry.coordinates.map(ll), { color: COLORS.target, weight: 2.5, dashArray: "6 5",
        className: "gcs-target" }), ["target", plan.target ? `${plan.target.speed_mps.toFixed(0)} m/s, heading ${plan.target.heading_deg.toFixed(0)}°` : ""]).addTo(planLayer);
    } else if (role === "pursuer") {
      L.polyline(f.geometry.coordinates.map(ll), { color: COLORS.path, weight: 3.5, interactive: false,
        className: "gcs-path" }).addTo(planLayer);
    } else if (role === "exit") {
      tip(L.polyline(f.geometry.coordinates.map(ll), { color: COLORS.exit, weight: 2.5, dashArray: "6 5",
        className: "gcs-exit" }), ["exit leg", plan.exit && plan.exit.length ? km(plan.exit.length * unit) : ""]).addTo(planLayer);
    } else if (role === "exit-loiter") {
      tip(L.circle(ll(f.geometry.coordinates), { radius: f.properties.radius_m, color: COLORS.exit, weight: 1.5,
        fill: false, className: "gcs-loiter" }), ["exit loiter", `radius ${km(f.properties.radius_m)}, turning ${f.properties.turn}`]).addTo(planLayer);
    } else if (role === "intercept") {
      tip(L.circleMarker(ll(f.geometry.coordinates), { radius: 7, color: "#fff", weight: 2, fillColor: COLORS.airspace,
        fillOpacity: 1, className: "gcs-intercept" }), ["intercept", `t = ${clock(f.properties.time_s)}`]).addTo(planLayer);
      label(ll(f.geometry.coordinates), `intercept ${clock(f.properties.time_s)}`);
    } else if (role === "pursuer-start") {
      tip(L.circleMarker(ll(f.geometry.coordinates), { radius: 6, color: "#fff", weight: 2, fillColor: COLORS.path,
        fillOpacity: 1, className: "gcs-start" }), ["start", plan.pursuer ? `${plan.pursuer.speed_mps.toFixed(0)} m/s, heading ${plan.pursuer.heading_deg.toFixed(0)}°` : ""]).addTo(planLayer);
      label(ll(f.geometry.coordinates), (plan.scenario && plan.scenario.pursuer && plan.scenario.pursuer.name) || "start");
    }
  }
  // The segments of the path, wide and nearly transparent: hovering one names its ℓ.
  for (const s of plan.segments || []) {
    if (!s.start_latlon) continue;
    const what = s.type === "arc" ? `${s.turn === "L" ? "left" : "right"} arc${s.airspace ? " around " + s.airspace : ""}, radius ${km(s.radius_m)}` : "straight";
    const name = s.ell != null ? `ℓ${s.ell} = ${km(s.length * unit)}` : `${s.role}: ${km(s.length * unit)}`;
    const seg = tip(L.polyline(segmentLatLngs(s), { color: COLORS.path, weight: 14, opacity: 0.01, className: "gcs-segment" }),
      [name, what, `t ${s.t_start.toFixed(0)}–${s.t_end.toFixed(0)} s`]);
    seg.on("mouseover", () => seg.setStyle({ opacity: 0.35 })).on("mouseout", () => seg.setStyle({ opacity: 0.01 }));
    seg.addTo(planLayer);
  }
  if (planLayer.getLayers().length) map.fitBounds(planLayer.getBounds(), { padding: [30, 30] });
}

// --- the vehicle's track ------------------------------------------------------------
let track = null, vehicle = null, stream = null;

function resetTrack() {
  trackLayer.clearLayers();
  track = L.polyline([], { color: COLORS.track, weight: 2.5, className: "gcs-track" }).addTo(trackLayer);
  vehicle = null;
  $("track-count").textContent = "";
  $("track-count").dataset.points = "0";
}

function addPosition(p) {
  track.addLatLng([p.lat, p.lon]);
  if (!vehicle) {
    vehicle = L.circleMarker([p.lat, p.lon], { radius: 6, color: "#fff", weight: 2, fillColor: COLORS.track,
      fillOpacity: 1, className: "gcs-vehicle" }).addTo(trackLayer);
  }
  vehicle.setLatLng([p.lat, p.lon]);
  vehicle.unbindTooltip();
  tip(vehicle, ["vehicle", `${p.alt_m.toFixed(0)} m`, `${p.lat.toFixed(5)}, ${p.lon.toFixed(5)}`]);
  const n = track.getLatLngs().length;
  $("track-count").dataset.points = String(n);
  $("track-count").textContent = `track: ${n} positions`;
}

// Server-sent events over fetch; reconnects with Last-Event-ID until the upload ends.
async function follow(uploadId, planId) {
  if (stream) stream.abort();
  const ctl = new AbortController();
  stream = ctl;
  resetTrack();
  $("progress").hidden = false;
  let last = 0, ended = false;
  while (!ended && !ctl.signal.aborted) {
    try {
      const headers = last ? { "Last-Event-ID": String(last) } : {};
      const r = await api(`/v1/uploads/${uploadId}/events`, { headers, signal: ctl.signal });
      await readEvents(r, (ev) => {
        if (ev.id) last = ev.id;
        ended = onEvent(ev, planId) || ended;
      });
    } catch (err) {
      if (ctl.signal.aborted) return;
      say(`events: ${err.message}`, true);
      if (err.status && err.status < 500) return;
      await new Promise((ok) => setTimeout(ok, 2000));
    }
  }
}

// Read a server-sent event stream to its end, handing each event to `handle`.
async function readEvents(response, handle) {
  const reader = response.body.getReader();
  const text = new TextDecoder();
  let buf = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buf += text.decode(value, { stream: true });
    let cut;
    while ((cut = buf.indexOf("\n\n")) >= 0) {
      const ev = parseEvent(buf.slice(0, cut));
      buf = buf.slice(cut + 2);
      if (ev) handle(ev);
    }
  }
}

function parseEvent(block) {
  let kind = "message", data = "", id = 0;
  for (const line of block.split("\n")) {
    if (line.startsWith(":")) continue;
    const i = line.indexOf(":");
    const field = i < 0 ? line : line.slice(0, i);
    const value = i < 0 ? "" : line.slice(i + 1).replace(/^ /, "");
    if (field === "event") kind = value;
    else if (field === "data") data += (data ? "\n" : "") + value;
    else if (field === "id") id = Number(value);
  }
  return data ? { kind, id, data: JSON.parse(data) } : null;
}

function onEvent(ev, planId) {
  const d = ev.data;
  if (ev.kind === "progress") {
    $("stage").textContent = `${d.stage} ${d.done}/${d.total}`;
    $("bar").max = Math.max(d.total, 1);
    $("bar").value = d.done;
  } else if (ev.kind === "position") {
    addPosition(d);
  } else if (ev.kind === "done" || ev.kind === "failed") {
    $("stage").textContent = ev.kind === "done"
      ? `done: ${d.items_acked} items${d.verified ? ", verified" : ""}${d.started ? ", started" : ""}`
      : `failed (${d.status}): ${d.detail}`;
    $("stage").className = `state-${ev.kind}`;
    if (ev.kind === "done") $("bar").value = $("bar").max;
    say(`upload #${d.id} ${ev.kind === "done" ? "done" : "failed"}`, ev.kind !== "done");
    showUploads(planId);
    return true;
  }
  return false;
}

// --- plans and uploads --------------------------------------------------------------
let selected = null;

// The vehicles the service is configured with (names only; their addresses stay on the server).
async function loadVehicles() {
  const vehicles = await getJSON("/v1/vehicles");
  const select = $("vehicle");
  const was = select.value;
  select.replaceChildren();
  for (const v of vehicles) {
    const o = el("option", v.description ? `${v.name} — ${v.description}` : v.name);
    o.value = v.name;
    select.append(o);
  }
  if (!vehicles.length) select.append(el("option", "no vehicle configured (gcs serve --vehicle NAME=URL)"));
  select.disabled = !vehicles.length;
  if (vehicles.some((v) => v.name === was)) select.value = was;
}

async function loadPlans(pick) {
  const first = await getJSON("/v1/plans?limit=1");
  const offset = Math.max(0, first.total - 100);
  const page = await getJSON(`/v1/plans?limit=100&offset=${offset}`);
  const ul = $("plans");
  ul.replaceChildren();
  const items = page.items.slice().reverse(); // newest first
  for (const p of items) {
    const li = el("li");
    li.dataset.id = p.id;
    const left = el("span", p.name || p.id.slice(0, 8));
    const right = el("span", p.status === "ok" ? `${p.route} · ${clock(p.intercept_time_s)}` : p.status,
      `sub ${p.status === "ok" ? "" : "status-bad"}`);
    left.title = `${p.id}\ncreated ${when(p.created)}`;
    li.append(left, right);
    li.addEventListener("click", () => selectPlan(p.id));
    ul.append(li);
  }
  if (!items.length) ul.append(el("li", "no plans yet", "note"));
  $("auth-state").textContent = `${first.total} plan${first.total === 1 ? "" : "s"} on this service`;
  await loadVehicles();
  const id = pick || (selected && items.some((p) => p.id === selected) ? selected : items[0] && items[0].id);
  if (id) await selectPlan(id);
}

async function selectPlan(id) {
  selected = id;
  for (const li of $("plans").children) li.classList.toggle("selected", li.dataset.id === id);
  const plan = await getJSON(`/v1/plans/${id}`);
  $("plan-box").hidden = false;
  $("plan-title").textContent = (plan.scenario && plan.scenario.name) || id.slice(0, 8);
  const facts = $("plan-facts");
  facts.replaceChildren();
  const unit = plan.frame ? plan.frame.unit_m : 1;
  const rows = [["status", plan.status + (plan.reason ? `: ${plan.reason}` : "")]];
  if (plan.status === "ok") {
    rows.push(["route", plan.route], ["intercept", clock(plan.intercept.time_s)],
      ["path", km(plan.pursuer_length * unit)], ["f", km(plan.f * unit)],
      ["verified", plan.verification && plan.verification.ok ? "yes" : "no"]);
  }
  for (const [k, v] of rows) facts.append(el("dt", k), el("dd", v));
  drawPlan(plan);
  if (stream) stream.abort();
  stream = null;
  resetTrack();
  $("progress").hidden = true;
  const uploads = await showUploads(id);
  const running = uploads.filter((u) => u.state === "started").pop();
  const last = uploads[uploads.length - 1];
  if (running || last) follow((running || last).id, id); // replays a recent upload's track
}

async function showUploads(planId) {
  const uploads = await getJSON(`/v1/plans/${planId}/uploads`);
  if (planId !== selected) return uploads;
  const ul = $("uploads");
  ul.replaceChildren();
  for (const u of uploads.slice().reverse()) {
    const li = el("li");
    li.dataset.id = u.id;
    const info = u.state === "failed" ? `${u.status} ${u.error}` : u.state === "done"
      ? `${u.items_acked} items${u.started ? ", started" : ""}` : u.state;
    li.append(el("span", `#${u.id} ${u.vehicle || ""} · ${when(u.created)}`), el("span", info, `sub state-${u.state}`));
    if (u.detail) li.title = u.detail;
    li.addEventListener("click", () => follow(u.id, planId));
    ul.append(li);
  }
  if (!uploads.length) ul.append(el("li", "none yet", "note"));
  return uploads;
}

// --- forms --------------------------------------------------------------------------
function guarded(fn) {
  return async (e) => {
    if (e) e.preventDefault();
    try { await fn(); } catch (err) { say(err.message, true); }
  };
}

$("token-use").addEventListener("click", guarded(async () => {
  sessionStorage.setItem("gcs-token", $("token").value.trim());
  $("token").value = "";
  await loadPlans();
  say("token accepted");
}));
$("token").addEventListener("keydown", (e) => { if (e.key === "Enter") $("token-use").click(); });
$("refresh").addEventListener("click", guarded(() => loadPlans()));

$("plan-form").addEventListener("submit", guarded(async () => {
  let scenario;
  try { scenario = JSON.parse($("scenario").value); } catch (err) { throw new Error(`scenario is not JSON: ${err.message}`); }
  const mode = $("mode").value;
  say("planning…");
  const r = await api(`/v1/plans${mode ? "?mode=" + mode : ""}`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(scenario) });
  const plan = await r.json();
  say(plan.status === "ok" ? `planned ${plan.route}` : `planned: ${plan.status}`);
  await loadPlans(plan.id);
}));

$("upload-form").addEventListener("submit", guarded(async () => {
  const body = { vehicle: $("vehicle").value, start: $("start").checked, fence: $("fence").checked,
    track_s: Number($("track").value) || 0 };
  const r = await api(`/v1/plans/${selected}/uploads`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  const up = await r.json();
  say(`upload #${up.id} started`);
  $("stage").className = "";
  await showUploads(selected);
  follow(up.id, selected);
}));

$("log").addEventListener("click", guarded(async () => {
  const blob = await (await api(`/v1/plans/${selected}/log.mcap`)).blob();
  const a = el("a");
  a.href = URL.createObjectURL(blob);
  a.download = `${selected}.mcap`;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}));

fetch("/healthz").then((r) => r.json()).then((h) => { $("version").textContent = `v${h.version}`; }).catch(() => {});
// An open service needs no token; otherwise the 401 asks for one.
loadPlans().catch((err) => say(err.status === 401 ? "Paste a token to see the plans." : err.message, err.status !== 401));

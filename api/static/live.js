// Live interceptions on the operator map: the list, and for the one selected its mission's
// plan, the vehicle's track and the target's live estimate (position, velocity, covariance
// ellipse) from the intercept's server-sent events. Uses map.js's helpers (loaded first).
"use strict";

const liveLayer = L.layerGroup().addTo(map);
const ELLIPSE_95 = Math.sqrt(5.991); // chi-square, 2 dof, p = 0.95: the drawn ellipse holds 95 %
const VELOCITY_AHEAD_S = 30; // the velocity arrow shows where the target will be this much later
let liveSelected = null, liveStream = null, livePlans = -1;
const estimate = { marker: null, ellipse: null, velocity: null, predicted: null, updates: 0 };

// Metres east and north of [lat, lon] as [lat, lon] (a local tangent plane, as map.js's offset).
function moved(c, east, north) {
  return [c[0] + north / R_EARTH * 180 / Math.PI,
    c[1] + east / (R_EARTH * Math.cos(c[0] * Math.PI / 180)) * 180 / Math.PI];
}

// The 95 % ellipse of a 1-sigma {major_m, minor_m, bearing_deg} about c.
function ellipseLatLngs(c, s) {
  const b = s.bearing_deg * Math.PI / 180;
  const u = [Math.sin(b), Math.cos(b)], v = [Math.cos(b), -Math.sin(b)]; // major, minor axes (east, north)
  const a = s.major_m * ELLIPSE_95, m = s.minor_m * ELLIPSE_95;
  const out = [];
  for (let k = 0; k < 48; k++) {
    const p = (2 * Math.PI * k) / 48;
    out.push(moved(c, a * Math.cos(p) * u[0] + m * Math.sin(p) * v[0], a * Math.cos(p) * u[1] + m * Math.sin(p) * v[1]));
  }
  return out;
}

function resetEstimate() {
  liveLayer.clearLayers();
  Object.assign(estimate, { marker: null, ellipse: null, velocity: null, predicted: null, updates: 0 });
  $("estimate").textContent = "";
  $("estimate").dataset.updates = "0";
}

function drawEstimate(t) {
  const c = [t.lat, t.lon];
  const ahead = moved(c, t.ve_mps * VELOCITY_AHEAD_S, t.vn_mps * VELOCITY_AHEAD_S);
  const ring = ellipseLatLngs(c, t.sigma);
  if (!estimate.marker) {
    estimate.ellipse = L.polygon(ring, { color: COLORS.target, weight: 1, fillOpacity: 0.15,
      className: "gcs-estimate-ellipse" }).addTo(liveLayer);
    estimate.velocity = L.polyline([c, ahead], { color: COLORS.target, weight: 2.5,
      className: "gcs-estimate-velocity" }).addTo(liveLayer);
    estimate.marker = L.circleMarker(c, { radius: 6, color: "#fff", weight: 2, fillColor: COLORS.target,
      fillOpacity: 1, className: "gcs-estimate" }).addTo(liveLayer);
  }
  estimate.ellipse.setLatLngs(ring);
  estimate.velocity.setLatLngs([c, ahead]);
  estimate.marker.setLatLng(c);
  estimate.marker.unbindTooltip();
  const lines = ["target estimate", `${t.speed_mps.toFixed(1)} m/s, course ${t.heading_deg.toFixed(0)}°`,
    `σ ${t.sigma.major_m.toFixed(0)} × ${t.sigma.minor_m.toFixed(0)} m (ellipse: 95 %)`];
  if (t.manoeuvring) lines.push("manoeuvring");
  tip(estimate.marker, lines);
  estimate.updates += 1;
  $("estimate").dataset.updates = String(estimate.updates);
  $("estimate").textContent = `target: ${t.speed_mps.toFixed(1)} m/s, course ${t.heading_deg.toFixed(0)}°, ` +
    `σ ${t.sigma.major_m.toFixed(0)} m${t.manoeuvring ? ", manoeuvring" : ""}`;
}

function drawPredicted(p) {
  if (!p) return;
  if (!estimate.predicted) {
    estimate.predicted = L.circleMarker([p.lat, p.lon], { radius: 5, color: COLORS.airspace, weight: 2,
      fill: false, className: "gcs-predicted" }).addTo(liveLayer);
  }
  estimate.predicted.setLatLng([p.lat, p.lon]);
  estimate.predicted.unbindTooltip();
  tip(estimate.predicted, ["planned intercept", p.drift_m == null ? "" : `target predicted ${p.drift_m.toFixed(0)} m off`]);
}

function showLiveState(s) {
  const facts = $("intercept-facts");
  facts.replaceChildren();
  const rows = [["phase", s.phase], ["re-plans", String(s.replans)]];
  if (s.reason) rows.push(["why", s.reason]);
  if (s.observations) rows.push(["fixes", `${s.observations.accepted} used`]);
  if (s.error) rows.push(["error", `${s.error.code}: ${s.error.reason}`]);
  for (const [k, v] of rows) facts.append(el("dt", k), el("dd", v));
  $("intercept-abort").disabled = ["intercept", "timeout", "aborted", "failed", "interrupted"].includes(s.phase);
  drawPredicted(s.predicted_intercept);
}

// The mission being flown: the last plan, drawn again when the number of plans grows.
async function showLivePlan(id, replans) {
  if (replans === livePlans) return;
  livePlans = replans;
  const plans = await getJSON(`/v1/intercepts/${id}/plans`);
  if (id === liveSelected && plans.length) drawPlan(plans[plans.length - 1].plan);
}

async function followIntercept(id) {
  if (liveStream) liveStream.abort();
  const ctl = new AbortController();
  liveStream = ctl;
  try {
    const r = await api(`/v1/intercepts/${id}/events`, { signal: ctl.signal });
    await readEvents(r, (ev) => {
      if (id !== liveSelected) return;
      if (ev.kind === "position") {
        if (ev.data.vehicle) addPosition(ev.data.vehicle);
        if (ev.data.target) drawEstimate(ev.data.target);
      } else if (ev.kind === "state" || ev.kind === "end") {
        showLiveState(ev.data);
        showLivePlan(id, ev.data.replans).catch((err) => say(err.message, true));
      }
    });
  } catch (err) {
    if (ctl.signal.aborted) return;
    if (err.status === 404) say(`${id} is a record of an earlier run of the service: no live events`);
    else say(`intercept events: ${err.message}`, true);
  }
}

async function selectIntercept(id) {
  liveSelected = id;
  livePlans = -1;
  for (const li of $("intercepts").children) li.classList.toggle("selected", li.dataset.id === id);
  $("intercept-box").hidden = false;
  $("intercept-title").textContent = id;
  resetEstimate();
  resetTrack();
  const state = await getJSON(`/v1/intercepts/${id}`);
  showLiveState(state);
  await showLivePlan(id, state.replans);
  followIntercept(id); // its events from the start (or a 404: a record of an earlier run)
}

async function loadIntercepts() {
  const page = await getJSON("/v1/intercepts?limit=100");
  const ul = $("intercepts");
  ul.replaceChildren();
  for (const it of page.items.slice().reverse()) {
    const li = el("li");
    li.dataset.id = it.id;
    li.append(el("span", `${it.id} · ${it.vehicle}`), el("span", `${it.phase} · ${it.replans} re-plans`, "sub"));
    li.title = `created ${when(it.created)}${it.log ? "\nlog " + it.log : ""}`;
    li.addEventListener("click", guarded(() => selectIntercept(it.id)));
    ul.append(li);
  }
  if (!page.items.length) ul.append(el("li", "none yet", "note"));
}

$("intercepts-refresh").addEventListener("click", guarded(loadIntercepts));
$("intercept-abort").addEventListener("click", guarded(async () => {
  await api(`/v1/intercepts/${liveSelected}/abort`, { method: "POST" });
  say(`abort asked for ${liveSelected}`);
}));
$("token-use").addEventListener("click", () => loadIntercepts().catch(() => {}));
loadIntercepts().catch(() => {}); // without a token the plans' 401 message says what to do

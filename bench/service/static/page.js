// The operator page: plain DOM and canvas, no build step. It talks to the same API as curl does.
"use strict";

const WINDOW_S = 20;            // the live plots show the last 20 s
const COLORS = ["#d32f2f", "#1976d2", "#388e3c", "#f9a825"];
const $ = (sel) => document.querySelector(sel);
const tokenInput = $("#token");
tokenInput.value = sessionStorage.getItem("bench-token") || "";
tokenInput.addEventListener("change", () => sessionStorage.setItem("bench-token", tokenInput.value));

function say(text, isError) {
  const el = $("#message");
  el.textContent = text;
  el.className = isError ? "error" : "";
}

async function api(method, path, body) {
  const headers = { "Content-Type": "application/json" };
  if (tokenInput.value) headers["Authorization"] = "Bearer " + tokenInput.value;
  const response = await fetch(path, { method, headers, body: body ? JSON.stringify(body) : undefined });
  const data = response.status === 204 ? null : await response.json();
  if (!response.ok) {
    throw new Error(`${response.status}: ${data && data.detail ? data.detail : response.statusText}`);
  }
  return data;
}

// --- live plots -------------------------------------------------------------------------------
// Each plot: the last WINDOW_S of its series, a y axis (its unit in the caption under it), a time
// axis in the flight's seconds (a tick every 5 s), and a legend of its own names (rotors, arms).
class Plot {
  constructor(canvas, names) { this.canvas = canvas; this.names = names; this.series = []; this.points = 0; }
  add(t, values) {
    if (!values) return;
    if (this.series.length && t < this.series[this.series.length - 1][0]) this.series = [];  // a new flight
    this.series.push([t, values]);
    while (this.series.length && this.series[0][0] < t - WINDOW_S) this.series.shift();
    this.points += 1;
    this.canvas.dataset.points = String(this.points);
  }
  clear() { this.series = []; }
  draw() {
    const c = this.canvas.getContext("2d"), w = this.canvas.width, h = this.canvas.height;
    c.clearRect(0, 0, w, h);
    c.fillStyle = "#555"; c.font = "11px sans-serif";
    if (this.series.length < 2) { c.fillText("no flight: the last 20 s show here while a trial flies", 50, h / 2); return; }
    const t1 = this.series[this.series.length - 1][0], t0 = t1 - WINDOW_S;
    let lo = Infinity, hi = -Infinity;
    for (const [, v] of this.series) for (const x of v) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
    if (hi - lo < 1e-6) { hi += 1; lo -= 1; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const left = 48, right = 10, top = 10, bottom = 36;
    const X = (t) => left + (w - left - right) * (t - t0) / WINDOW_S;
    const Y = (y) => h - bottom - (h - top - bottom) * (y - lo) / (hi - lo);
    c.strokeStyle = "#ddd"; c.lineWidth = 1;
    for (let k = 0; k <= 4; k++) {  // y: five ticks in the plot's unit
      const y = lo + (hi - lo) * k / 4;
      c.beginPath(); c.moveTo(left, Y(y)); c.lineTo(w - right, Y(y)); c.stroke();
      c.fillText(y.toFixed(Math.abs(hi - lo) < 5 ? 2 : 1), 2, Y(y) + 4);
    }
    for (let t = Math.ceil(t0 / 5) * 5; t <= t1; t += 5) {  // time: the flight's seconds
      c.beginPath(); c.moveTo(X(t), top); c.lineTo(X(t), h - bottom); c.stroke();
      c.fillText(t.toFixed(0) + " s", X(t) - 10, h - bottom + 13);
    }
    for (let k = 0; k < this.series[0][1].length; k++) {
      c.strokeStyle = COLORS[k % COLORS.length]; c.lineWidth = 1.5; c.beginPath();
      this.series.forEach(([t, v], i) => (i ? c.lineTo(X(t), Y(v[k])) : c.moveTo(X(t), Y(v[k]))));
      c.stroke();
      c.fillStyle = COLORS[k % COLORS.length];
      c.fillText(this.names[k] || String(k + 1), left + 60 * k, h - 4);
    }
  }
}
const ROTORS = ["rotor 1", "rotor 2", "rotor 3", "rotor 4"], ARMS = ["arm 1", "arm 2", "arm 3", "arm 4"];
const thrustPlot = new Plot($("#thrust-plot"), ROTORS), thetaPlot = new Plot($("#theta-plot"), ARMS);
let lastVehicleT = null;

// The token never goes in the URL: it travels as a WebSocket subprotocol, "base64url.bearer.bench."
// and the token in unpadded base64url, offered beside "bench.live.v1" (the one the service selects).
function tokenProtocol(token) {
  const b64 = btoa(String.fromCharCode(...new TextEncoder().encode(token)));
  return "base64url.bearer.bench." + b64.replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
}

function connectLive() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const protocols = ["bench.live.v1"];
  if (tokenInput.value) protocols.push(tokenProtocol(tokenInput.value));
  const ws = new WebSocket(`${scheme}://${location.host}/api/live`, protocols);
  ws.onopen = () => { $("#link").textContent = "live: connected"; $("#link").className = "pill ok"; };
  ws.onclose = () => {
    $("#link").textContent = "live: reconnecting"; $("#link").className = "pill bad";
    setTimeout(connectLive, 1000);
  };
  ws.onmessage = (event) => {
    const state = JSON.parse(event.data);
    if (state.history) {  // the first message: the flight's last 20 s, so a page opened mid-flight is not empty
      thrustPlot.clear(); thetaPlot.clear();
      for (const [t, thrust, theta] of state.history.vehicle || []) { thrustPlot.add(t, thrust); thetaPlot.add(t, theta); }
      return;
    }
    const v = state.vehicle;
    if (v && v.t_s !== lastVehicleT) {
      lastVehicleT = v.t_s;
      thrustPlot.add(v.t_s, v.rotor_thrust_n);
      thetaPlot.add(v.t_s, v.theta_deg);
      const est = v.estimate ? `  estimate ${v.estimate.mass_kg.toFixed(2)} kg` : "";
      const pos = v.pos_ned_m ? `  pos ${v.pos_ned_m.map((x) => x.toFixed(2)).join(", ")} m` : "";
      $("#live-text").textContent = `job ${v.job}  ${v.t_s.toFixed(1)} s  ${v.phase}${pos}${est}`;
    }
    const jobs = Object.entries(state.jobs || {}).map(([d, j]) => `${d}: job ${j.id} ${Math.round(100 * j.progress)}% ${j.message}`);
    if (state.stand) jobs.push(`stand: ${state.stand.throttle_us} us, ${state.stand.thrust_n.toFixed(2)} N`);
    if (jobs.length) $("#live-text").dataset.jobs = jobs.join("\n");
  };
}
function redraw() { thrustPlot.draw(); thetaPlot.draw(); requestAnimationFrame(redraw); }

// --- tables -----------------------------------------------------------------------------------
function cell(row, text) { const td = row.insertCell(); td.textContent = text == null ? "" : String(text); return td; }

async function refreshDevices() {
  try {
    const d = await api("GET", "/api/devices");
    $("#backend").textContent = "backend " + d.backend;
    const body = $("#devices tbody"); body.replaceChildren();
    for (const name of ["stand", "vehicle", "arms"]) {
      const row = body.insertRow(), dev = d[name];
      cell(row, name);
      const bits = [];
      if (dev.url) bits.push(dev.url);
      if (dev.in_use_by) bits.push("in use by job " + dev.in_use_by);
      if (dev.connected) bits.push("connected");
      if (dev.phase) bits.push(dev.phase);
      if (dev.theta_deg) bits.push("θ " + dev.theta_deg.map((x) => x.toFixed(0)).join("/") + "°");
      if (dev.faulted && dev.faulted.length) bits.push("faulted arms " + dev.faulted.join(", "));
      cell(row, bits.join(" · ") || "idle");
    }
  } catch (e) { say(e.message, true); }
}

async function refreshJobs() {
  try {
    const jobs = await api("GET", "/api/jobs?limit=15");
    const body = $("#jobs tbody"); body.replaceChildren();
    for (const j of jobs) {
      const row = body.insertRow(); row.dataset.job = j.id; row.dataset.status = j.status;
      cell(row, j.id); cell(row, j.kind);
      cell(row, j.status).className = "status-" + j.status;
      cell(row, Math.round(100 * j.progress) + "%");
      cell(row, j.error || j.message);
      cell(row, (j.started_utc || "").replace("T", " ").slice(0, 19));
      const actions = row.insertCell();
      if (j.status === "running") {
        const b = document.createElement("button"); b.textContent = "cancel";
        b.onclick = () => api("POST", `/api/jobs/${j.id}/cancel`).then(refreshJobs, (e) => say(e.message, true));
        actions.append(b);
        if (j.live_url) {  // Rerun's web viewer, on 127.0.0.1: this machine, or an SSH tunnel (j.live.reach)
          const a = document.createElement("a"); a.href = j.live_url; a.target = "_blank"; a.rel = "noopener";
          a.textContent = "live view"; a.title = j.live.reach; a.className = "live-link"; actions.append(" ", a);
        }
      } else if (j.kind === "calibration" && j.result && j.result.plot) {
        const a = document.createElement("a"); a.href = j.result.plot; a.textContent = "plot"; actions.append(a);
      }
    }
  } catch (e) { say(e.message, true); }
}

async function refreshRecordings() {
  try {
    const recs = await api("GET", "/api/recordings");
    const body = $("#recordings tbody"); body.replaceChildren();
    for (const r of recs) {
      const row = body.insertRow();
      cell(row, r.name); cell(row, (r.size_bytes / 1e6).toFixed(2) + " MB");
      cell(row, r.duration_s == null ? "" : r.duration_s.toFixed(1) + " s"); cell(row, r.job_id);
      const links = row.insertCell();
      for (const [label, href] of [["MCAP", `/api/recordings/${r.name}`], [".rrd", `/api/recordings/${r.name}/rrd`]]) {
        const a = document.createElement("a"); a.href = href; a.textContent = label; a.style.marginRight = "0.8em";
        links.append(a);
      }
    }
  } catch (e) { say(e.message, true); }
}

// --- actions ----------------------------------------------------------------------------------
$("#estop").addEventListener("click", async () => {
  try {
    const r = await api("POST", "/api/estop");
    say(`E-STOP: stand ${r.stand}; vehicle ${r.vehicle}; arms ${r.arms} (${r.elapsed_ms} ms)`, false);
  } catch (e) { say("E-STOP request failed: " + e.message + " — cut the power", true); }
  refreshJobs();
});

$("#trial-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const f = new FormData(event.target), body = { kind: f.get("kind") };
  if (f.get("base")) body.base = f.get("base");
  if (f.get("vehicle")) body.vehicle = f.get("vehicle");
  if (f.get("mass_kg")) body.payload = { mass_kg: Number(f.get("mass_kg")) };
  if (f.get("hover_s")) body.flight = { hover_s: Number(f.get("hover_s")), settle_hold_s: 0 };
  if (f.get("live")) body.live = true;
  try { const job = await api("POST", "/api/trials", body); say(`trial started: job ${job.id}`); }
  catch (e) { say(e.message, true); }
  refreshJobs();
});

$("#calibration-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const f = new FormData(event.target);
  try { const job = await api("POST", "/api/calibrations", { sweep: f.get("sweep") }); say(`calibration started: job ${job.id}`); }
  catch (e) { say(e.message, true); }
  refreshJobs();
});

async function loadSpecs() {
  try {
    const specs = await api("GET", "/api/specs");
    const base = document.querySelector("#trial-form select[name=base]");
    for (const name of specs.trials) base.add(new Option(name, name));
    const sweep = document.querySelector("#calibration-form select[name=sweep]");
    for (const name of specs.sweeps) if (!name.includes("grid")) sweep.add(new Option(name, name, name === "quick", name === "quick"));
  } catch (e) { say(e.message, true); }
}

loadSpecs(); connectLive(); redraw();
refreshDevices(); refreshJobs(); refreshRecordings();
setInterval(refreshDevices, 1000); setInterval(refreshJobs, 1000); setInterval(refreshRecordings, 5000);

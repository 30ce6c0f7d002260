// The ravs cell page: live data over one WebSocket (/live), commands over POST. No external
// assets: everything is served by `ravs hmi`.
"use strict";
const errors = [];
window.__errors = errors;
// Capture, so failed loads of scripts, styles and images count too.
window.addEventListener("error", (e) => errors.push(String(e.message || (e.target && e.target.src) || e.type)), true);
window.addEventListener("unhandledrejection", (e) => errors.push(String(e.reason)));
// And whatever the page itself logs as an error.
const consoleError = console.error.bind(console);
console.error = (...args) => { errors.push(args.map(String).join(" ")); consoleError(...args); };

const $ = (id) => document.getElementById(id);
let live = null;
let views = 0;
const history = []; // [time ms, feature error px] over the last minute
window.__history = history;

function connect() {
  const ws = new WebSocket(`ws://${location.host}/live`);
  ws.binaryType = "blob";
  ws.onopen = () => { $("link").textContent = "live"; };
  ws.onclose = () => { $("link").textContent = "reconnecting"; setTimeout(connect, 1000); };
  ws.onmessage = (e) => {
    if (typeof e.data === "string") {
      live = JSON.parse(e.data);
      render();
    } else {
      createImageBitmap(e.data).then(drawView);
    }
  };
}

function drawView(img) {
  const c = $("view");
  if (c.width !== img.width || c.height !== img.height) { c.width = img.width; c.height = img.height; }
  const g = c.getContext("2d");
  g.drawImage(img, 0, 0);
  const f = live && live.features, v = live && live.view, s = live && live.state;
  if (f && v) {
    const k = c.width / v.size[0];
    if (s) {
      g.strokeStyle = "#29f";
      g.lineWidth = 2;
      for (const [x, y] of s.desired_px) {
        g.beginPath();
        g.arc(x * k, y * k, 7, 0, 2 * Math.PI);
        g.stroke();
      }
    }
    g.fillStyle = "#3f3";
    for (const [x, y] of f.edges) g.fillRect(x * k - 0.5, y * k - 0.5, 1.5, 1.5);
    g.strokeStyle = "#f33";
    g.lineWidth = 2;
    for (const [x, y] of f.corners) {
      g.beginPath();
      g.moveTo(x * k - 6, y * k); g.lineTo(x * k + 6, y * k);
      g.moveTo(x * k, y * k - 6); g.lineTo(x * k, y * k + 6);
      g.stroke();
    }
  }
  views += 1;
  document.body.dataset.views = String(views);
}

function render() {
  const s = live.state;
  $("mode").textContent = s ? s.mode : "control down";
  document.body.dataset.mode = s ? s.mode : "";
  $("faults").textContent = s ? (s.faults.length ? s.faults.join(", ") + (s.fault_slave ? ` (slave ${s.fault_slave})` : "") : "none") : "-";
  const fps = (v) => (v == null ? "-" : v.toFixed(1));
  const f = live.features;
  const counts = f ? ` | lost ${f.camera_frames_lost} at the camera, vision dropped ${f.frames_dropped} and rejected ${f.frames_rejected}` : "";
  $("rates").textContent = `camera ${fps(live.camera_fps)} fps, vision ${fps(live.vision_fps)} fps${counts}`;
  $("login").hidden = !live.token_needed || document.cookie.includes("ravs_token=");
  if (live.features) $("features").textContent = `frame ${live.features.frame}, ${live.features.corners.length} corners, ${live.features.edge_pixels} edge pixels`;
  if (!s) return;
  const cv = s.camera_velocity;
  $("camera-velocity").textContent =
    `v ${cv.slice(0, 3).map((x) => (x * 1000).toFixed(1)).join(" ")} mm/s, ω ${cv.slice(3).map((x) => (x * 180 / Math.PI).toFixed(2)).join(" ")} °/s`;
  const now = Date.now();
  if (s.feature_error_px != null) history.push([now, s.feature_error_px]);
  while (history.length && history[0][0] < now - 60000) history.shift();
  plotError(now);
  joints(s);
  latency(s);
  $("bus").textContent = s.drives.length
    ? `lost ${s.bus_lost_cycles} cycles, round trip p99 ${s.bus_roundtrip_p99_us.toFixed(0)} µs, overruns ${s.cycle_overruns}`
    : `simulated drive, overruns ${s.cycle_overruns}`;
  $("drives").tBodies[0].innerHTML = s.drives.map((d) =>
    `<tr><td>drive ${d.drive}</td><td>${d.state}</td><td>${d.error_code ? d.error : ""}</td></tr>`).join("") ||
    "<tr><td>simulated drive</td></tr>";
  if (s.last_command) {
    const r = s.last_command;
    document.body.dataset.lastCommand = r.command;
  }
}

function plotError(now) {
  const c = $("error-plot"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const top = Math.max(1, ...history.map((p) => p[1]));
  g.strokeStyle = "#1565c0";
  g.beginPath();
  history.forEach(([t, e], i) => {
    const x = c.width * (1 - (now - t) / 60000), y = c.height - 4 - (c.height - 8) * (e / top);
    if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
  });
  g.stroke();
  g.fillStyle = "#333";
  g.fillText(`${top.toFixed(1)} px`, 4, 12);
}

function joints(s) {
  const el = $("joints");
  if (el.children.length !== live.joints) {
    el.innerHTML = Array.from({ length: live.joints }, (_, j) =>
      `<div>joint ${j + 1} <span id="q${j}"></span><div class="bar"><i id="qbar${j}"></i></div></div>`).join("");
  }
  s.joint_positions_rad.forEach((q, j) => {
    const [lo, hi] = live.limits_rad[j] || [-Math.PI, Math.PI];
    $(`q${j}`).textContent = `${(q * 180 / Math.PI).toFixed(1)}° (${(lo * 180 / Math.PI).toFixed(0)}° .. ${(hi * 180 / Math.PI).toFixed(0)}°)`;
    $(`qbar${j}`).style.left = `${(100 * (q - lo) / (hi - lo)).toFixed(1)}%`;
  });
}

function latency(s) {
  const c = $("latency"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  const counts = s.wakeup_counts, n = counts.length, w = c.width / n;
  const top = Math.log10(1 + Math.max(...counts));
  counts.forEach((k, i) => {
    const h = top > 0 ? (c.height - 16) * Math.log10(1 + k) / top : 0;
    g.fillStyle = "#1565c0";
    g.fillRect(i * w + 1, c.height - 14 - h, w - 2, h);
    g.fillStyle = "#333";
    const label = i < s.wakeup_bounds_us.length ? `${s.wakeup_bounds_us[i]}` : "more";
    g.fillText(label, i * w + 1, c.height - 2);
  });
}

async function post(path, body) {
  const r = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: body === undefined ? "" : JSON.stringify(body),
  });
  let answer;
  try { answer = await r.json(); } catch (_) { answer = { error: `HTTP ${r.status}` }; }
  return { status: r.status, answer };
}

function show(what, { answer }) {
  const el = $("result");
  const ok = answer.accepted === true;
  el.className = "note " + (ok ? "accepted" : "refused");
  // As `ravs cmd` words it: "refused (not enabled): the drives are not enabled".
  const verdict = ok ? "accepted" : answer.refusal ? `refused (${answer.refusal})` : "refused";
  el.textContent = `${what}: ` + (answer.error || `${verdict}: ${answer.reason}`);
  document.body.dataset.result = el.textContent;
}

document.querySelectorAll("[data-command]").forEach((b) => {
  b.addEventListener("click", async () => show(b.dataset.command, await post(`/api/command/${b.dataset.command}`)));
});

$("target").addEventListener("submit", async (e) => {
  e.preventDefault();
  const f = e.target;
  const pose = ["x", "y", "z", "rx", "ry", "rz"].map((k) => Number(f.elements[k].value));
  show("target", await post("/api/target", { pose }));
});

$("login-button").addEventListener("click", () => {
  document.cookie = `ravs_token=${encodeURIComponent($("token").value)}; path=/; SameSite=Strict`;
  $("token").value = "";
});

// The jog pad: a command every 50 ms while a button is held, each in force for 100 ms, so
// the arm stops when the button is let go (or the page, the network or the HMI goes away).
let jogging = null;
function jogStart(j, dir) {
  jogStop();
  const send = async () => {
    const v = [0, 0, 0, 0, 0, 0];
    v[j] = dir * Number($("jog-speed").value);
    const r = await post("/api/jog", { velocity: v });
    if (r.answer.accepted !== true) { show(`jog joint ${j + 1}`, r); jogStop(); }
  };
  send();
  jogging = setInterval(send, 50);
  document.body.dataset.jogging = "yes";
}
function jogStop() {
  if (jogging !== null) clearInterval(jogging);
  jogging = null;
  document.body.dataset.jogging = "no";
}
for (let j = 0; j < 6; j++) {
  for (const dir of [-1, 1]) {
    const b = document.createElement("button");
    b.textContent = `${j + 1}${dir < 0 ? "−" : "+"}`;
    b.id = `jog-${j + 1}${dir < 0 ? "minus" : "plus"}`;
    b.addEventListener("pointerdown", () => jogStart(j, dir));
    for (const ev of ["pointerup", "pointerleave", "pointercancel"]) b.addEventListener(ev, jogStop);
    $("jog").appendChild(b);
  }
}
window.addEventListener("blur", jogStop);
connect();

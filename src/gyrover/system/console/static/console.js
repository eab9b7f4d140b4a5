// gyrover console: telemetry in, commands out, over one WebSocket (same origin, session cookie).
import { StripCharts } from "./plot.js";
import { MapView } from "./map.js";
import { Joystick } from "./joystick.js";

const $ = id => document.getElementById(id);
const q = sel => document.querySelectorAll(sel);
const DRIVE_HZ = 20, KEY_SPEED = 0.7, KEY_TURN = 0.6, PAD_DEAD = 0.12;

const state = { ws: null, role: "-", latest: null, run: null, pick: null, nextId: 1, frames: 0, drawMs: 0, fpsT: performance.now(), keys: new Set(), lastDrive: [0, 0], params: null };

const charts = new StripCharts($("plots"), [
  { title: "lean \u03b2-\u03c0/2", unit: "rad", minSpan: 0.02, series: [{ key: "lean", color: "#4fb3ff" }] },
  { title: "lean rate \u03b2\u0307", unit: "rad/s", minSpan: 0.05, series: [{ key: "beta_dot", color: "#06d6a0" }] },
  { title: "steering rate \u03b1\u0307", unit: "rad/s", minSpan: 0.1, series: [{ key: "alpha_dot", color: "#ffd166" }] },
  { title: "wheel rate \u03b3\u0307", unit: "rad/s", minSpan: 0.5, series: [{ key: "gamma_dot", color: "#c77dff" }] },
  { title: "plant input u1, u2", unit: "N m | rad/s", minSpan: 0.2, series: [{ key: "u1", color: "#ff6b6b", label: "u1" }, { key: "u2", color: "#f4a261", label: "u2" }] },
], 10);
const map = new MapView($("map"));
let view3d = null;
import("./view3d.js").then(m => { try { view3d = new m.View3D($("view3d")); } catch (e) { note("3-D view off: " + e.message); } })
  .catch(e => note("3-D view off: " + e.message));

function note(text, error = false) { const el = $("message"); el.textContent = text; el.classList.toggle("error", error); }

// ------------------------------------------------------------------- link
function connect() {
  // relative to the page: the console may be mounted below the server's root
  const base = location.pathname.replace(/[^/]*$/, "");
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${base}ws`);
  state.ws = ws;
  ws.onopen = () => { $("link").textContent = "up"; };
  ws.onclose = () => { $("link").textContent = "down"; state.role = "-"; $("role").textContent = "-"; setTimeout(connect, 1000); };
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    if (m.type === "telemetry") onTelemetry(m);
    else if (m.type === "hello") { state.run = m.run; state.driveCsv = m.drive_csv; setRole(m.role); buildParams(m.params); setLinks(); loadRuns(); }
    else if (m.type === "role") setRole(m.role);
    else if (m.type === "reply") {
      if (!m.ok) { note(m.error, true); if (m.id === state.paramsId) { $("params-message").textContent = m.error; $("params-message").classList.add("error"); } }
      else if (m.id === state.paramsId) { $("params-message").textContent = "applied"; $("params-message").classList.remove("error"); buildParams(m.params); }
    }
  };
}
function send(cmd) {
  if (!state.ws || state.ws.readyState !== WebSocket.OPEN) return null;
  const id = state.nextId++;
  state.ws.send(JSON.stringify({ client_ms: performance.now(), ...cmd, id }));  // its age is checked on board
  return id;
}
function setRole(r) { state.role = r; $("role").textContent = r; $("take-control").disabled = r === "driver"; }
setInterval(() => send({ type: "heartbeat", client_ms: performance.now() }), 200);

// -------------------------------------------------------------- telemetry
function fmt(v, d = 3) { return v === null || v === undefined ? "-" : Number(v).toFixed(d); }
function onTelemetry(m) {
  if (state.latest && m.t < state.latest.t) { charts.clear(); map.clear(); }
  state.latest = m;
  charts.push(m.t, { lean: m.beta - Math.PI / 2, beta_dot: m.beta_dot, alpha_dot: m.alpha_dot, gamma_dot: m.gamma_dot, u1: m.u1, u2: m.u2 });
  map.addPose(m.x, m.y);
  if (m.camera) map.addFix(m.camera[0], m.camera[1]);
  $("r-mode").textContent = m.mode; $("r-t").textContent = fmt(m.t, 2);
  $("r-x").textContent = fmt(m.x); $("r-y").textContent = fmt(m.y);
  $("r-alpha").textContent = fmt(m.alpha); $("r-lean").textContent = fmt(m.beta - Math.PI / 2, 4);
  $("r-gd").textContent = fmt(m.gamma_dot, 2); $("r-ended").textContent = m.ended || "-";
  const target = m.goal || (m.line ? [m.line[2], m.line[3]] : null) || (m.waypoints ? m.waypoints[m.waypoints.length - 1] : null);
  $("r-goal").textContent = target ? `${fmt(target[0], 2)}, ${fmt(target[1], 2)}` : "-";
  $("r-dist").textContent = target ? fmt(Math.hypot(m.x - target[0], m.y - target[1])) : "-";
  const s = m.stats || {};
  $("r-faults").textContent = Object.entries(s).filter(([k]) => k !== "steps").map(([k, v]) => `${k} ${v}`).join(", ");
  q("[data-testid^=mode-]").forEach(b => b.classList.remove("active"));
  const active = { balance: "mode-balance", goto: "mode-goto", line: "mode-line", route: "mode-route" }[m.mode];
  if (active) document.querySelector(`[data-testid=${active}]`).classList.add("active");
}

function frame() {
  const m = state.latest, t0 = performance.now();
  if (m) { charts.draw(); map.draw(m); if (view3d) view3d.update(m); }
  pollGamepad();
  state.frames++;
  const now = performance.now();
  state.drawMs += now - t0;  // our own work per frame, apart from the browser's
  if (now - state.fpsT >= 1000) {
    $("r-fps").textContent = (state.frames * 1000 / (now - state.fpsT)).toFixed(0);
    $("r-draw").textContent = (state.drawMs / state.frames).toFixed(1);
    state.frames = 0; state.drawMs = 0; state.fpsT = now;
  }
  requestAnimationFrame(frame);
}

// ----------------------------------------------------------------- drive
const left = new Joystick($("stick-left"), () => driveChanged());
const right = new Joystick($("stick-right"), () => driveChanged());
let pad = [0, 0];
function driveValue() {
  let speed = left.y, turn = -right.x;  // right stick to the left turns left (alpha grows)
  if (state.keys.has("up")) speed = KEY_SPEED; if (state.keys.has("down")) speed = -KEY_SPEED;
  if (state.keys.has("left")) turn = KEY_TURN; if (state.keys.has("right")) turn = -KEY_TURN;
  if (pad[0] || pad[1]) { speed = speed || pad[0]; turn = turn || pad[1]; }
  const c = v => Math.max(-1, Math.min(1, Number(v.toFixed(3))));
  return [c(speed), c(turn)];
}
function sendDrive(force = false) {
  const [speed, turn] = driveValue();
  const zero = speed === 0 && turn === 0, wasZero = state.lastDrive[0] === 0 && state.lastDrive[1] === 0;
  if (zero && wasZero && !force) return;
  state.lastDrive = [speed, turn];
  $("r-drive").textContent = `${speed}, ${turn}`;
  if (state.role === "driver") send({ type: "drive", speed, turn });
}
function driveChanged() { sendDrive(); }
setInterval(() => sendDrive(), 1000 / DRIVE_HZ);  // held sticks repeat (the robot's dead-man wants them)
// dead-man: a hidden tab or a lost focus lets go of everything
function letGo() { left.release(); right.release(); state.keys.clear(); pad = [0, 0]; sendDrive(true); }
document.addEventListener("visibilitychange", () => { if (document.hidden) letGo(); });
window.addEventListener("blur", letGo);

const KEYMAP = { ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down", ArrowLeft: "left", KeyA: "left", ArrowRight: "right", KeyD: "right" };
window.addEventListener("keydown", e => {
  if (e.target.tagName === "INPUT") return;
  if (e.code === "Space") { e.preventDefault(); send({ type: "estop" }); return; }
  if (e.code === "KeyB") { send({ type: "mode", mode: "balance" }); return; }
  const k = KEYMAP[e.code]; if (!k) return;
  e.preventDefault(); state.keys.add(k); sendDrive();
});
window.addEventListener("keyup", e => { const k = KEYMAP[e.code]; if (k) { state.keys.delete(k); sendDrive(); } });

function pollGamepad() {
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  const gp = [...pads].find(p => p && p.connected);
  if (!gp) { if (pad[0] || pad[1]) { pad = [0, 0]; sendDrive(); } return; }
  const dz = v => (Math.abs(v) < PAD_DEAD ? 0 : v);
  pad = [dz(-(gp.axes[1] || 0)), dz(-(gp.axes[2] || 0))];  // left stick up: speed; right stick left: turn left
  if (gp.buttons[1] && gp.buttons[1].pressed) send({ type: "estop" });
  if (gp.buttons[0] && gp.buttons[0].pressed && state.latest && state.latest.mode !== "balance") send({ type: "mode", mode: "balance" });
}

// --------------------------------------------------------------- command
q("[data-cmd]").forEach(b => b.addEventListener("click", () => {
  const c = b.dataset.cmd; setPick(null);
  send(c === "balance" ? { type: "mode", mode: "balance" } : { type: c });
  if (c === "reset") { charts.clear(); map.clear(); }
}));
q("[data-preset]").forEach(b => b.addEventListener("click", () => { setPick(null); charts.clear(); map.clear(); send({ type: "preset", name: b.dataset.preset }); }));
$("take-control").addEventListener("click", () => send({ type: "take_control" }));
const HINT = { goto: "click the goal", line: "click P1, then P2", route: "click waypoints, then Send route" };
function setPick(kind) {
  state.pick = kind; map.picks = []; map.frozen = !!kind;
  $("pickhint").textContent = kind ? HINT[kind] : "";
  $("route-send").disabled = kind !== "route";
  q("[data-pick]").forEach(b => b.classList.toggle("active", b.dataset.pick === kind));
}
q("[data-pick]").forEach(b => b.addEventListener("click", () => setPick(state.pick === b.dataset.pick ? null : b.dataset.pick)));
$("map").addEventListener("click", e => {
  if (!state.pick) return;
  const c = $("map"), r = c.getBoundingClientRect();
  const [x, y] = map.toWorld((e.clientX - r.left) * c.width / r.width, (e.clientY - r.top) * c.height / r.height);
  const p = [Number(x.toFixed(3)), Number(y.toFixed(3))];
  map.picks.push(p);
  if (state.pick === "goto") { send({ type: "goto", x: p[0], y: p[1] }); setPick(null); }
  else if (state.pick === "line" && map.picks.length === 2) {
    const [a, b] = map.picks; send({ type: "line", x1: a[0], y1: a[1], x2: b[0], y2: b[1] }); setPick(null);
  }
});
$("route-send").addEventListener("click", () => { if (map.picks.length >= 2) send({ type: "route", waypoints: map.picks }); else note("a route needs two waypoints or more", true); setPick(null); });

// -------------------------------------------------------------- params
function buildParams(groups) {
  state.params = groups; const box = $("param-fields"); box.textContent = "";
  for (const [g, fields] of Object.entries(groups)) {
    const fs = document.createElement("fieldset"), lg = document.createElement("legend");
    lg.textContent = g; fs.appendChild(lg);
    for (const [k, f] of Object.entries(fields)) {
      const lab = document.createElement("label"), inp = document.createElement("input");
      lab.textContent = k; lab.title = f.description;
      inp.name = k; inp.value = String(f.value); inp.dataset.testid = `param-${k}`; inp.setAttribute("data-testid", `param-${g}-${k}`);
      inp.dataset.orig = String(f.value); lab.appendChild(inp); fs.appendChild(lab);
    }
    box.appendChild(fs);
  }
}
$("params").addEventListener("submit", e => {
  e.preventDefault();
  const values = {}; let bad = null;
  for (const inp of $("param-fields").querySelectorAll("input")) {
    if (inp.value.trim() === inp.dataset.orig) continue;
    const v = Number(inp.value);
    if (inp.value.trim() === "" || !Number.isFinite(v)) { bad = `${inp.name}: not a finite number: ${JSON.stringify(inp.value)}`; break; }
    values[inp.name] = v;
  }
  const msg = $("params-message");
  if (bad) { msg.textContent = bad; msg.classList.add("error"); return; }
  if (!Object.keys(values).length) { msg.textContent = "nothing changed"; msg.classList.remove("error"); return; }
  state.paramsId = send({ type: "set", values });
});

// ----------------------------------------------------------------- data
function setLinks() {
  const r = encodeURIComponent(state.run);
  $("dl-log").href = `api/runs/${r}/log.mcap`; $("dl-csv").href = `api/runs/${r}/trajectory.csv`;
  $("dl-drive").href = `api/runs/${r}/csv/${state.driveCsv}.csv`;
}
async function loadRuns() {
  const res = await fetch("api/runs"); if (!res.ok) return;
  const ul = $("runs"); ul.textContent = "";
  for (const run of (await res.json()).reverse()) {
    const li = document.createElement("li"), a = document.createElement("a"), c = document.createElement("a");
    a.href = `api/runs/${encodeURIComponent(run.run)}/log.mcap`; a.textContent = run.run + (run.current ? " (now)" : ""); a.download = "";
    c.href = `api/runs/${encodeURIComponent(run.run)}/trajectory.csv`; c.textContent = " csv"; c.download = "";
    li.append(a, c);
    const s = run.summary;
    if (s) li.append(` ${s.wall_s} s, ${s.ended || s.mode}`);
    li.append(` ${(run.bytes / 1e6).toFixed(1)} MB`);
    ul.appendChild(li);
  }
}
setInterval(loadRuns, 10000);

connect();
requestAnimationFrame(frame);

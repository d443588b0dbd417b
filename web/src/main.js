// swarmgcs 3-D view: connects to the server's WebSocket, draws each frame, offers "Enter VR".
// window.swarmgcs exposes a few read-only counters for tests and for the curious.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { trackingFromWorld, nedToThree } from "./frames.js";
import { SwarmScene } from "./scene.js";
import { XrSession, xrMessage } from "./xr.js";
import { PadPoller } from "./gamepad.js";

const $ = (id) => document.getElementById(id);
const fmt = (x, d = 2) => (x === null || x === undefined ? "–" : Number(x).toFixed(d));
const diag = (m) => (m ? (m[0][0] === m[1][1] && m[1][1] === m[2][2] ? fmt(m[0][0], 2) : m.map((r, i) => fmt(r[i], 2)).join("/")) : "–");

// a compass point for a mostly horizontal NED vector, up/down for a mostly vertical one
const POINTS = ["N", "NE", "E", "SE", "S", "SW", "W", "NW"];
function compass(v) {
  const n = Math.hypot(v[0], v[1], v[2]);
  if (!(n > 1e-9)) return "–";
  if (Math.abs(v[2]) / n >= 0.7) return v[2] > 0 ? "down" : "up";
  const deg = ((Math.atan2(v[1], v[0]) * 180) / Math.PI + 360) % 360;
  return POINTS[Math.floor((deg + 22.5) / 45) % 8];
}

const token = new URLSearchParams(location.search).get("token");
const state = { connected: false, frames: 0, lastSeq: 0, vehicleObjects: 0, fps: 0, scene: null, errors: [],
  webgl: false, inXr: false, sentXr: 0, sentPad: 0, padNote: "" };
window.swarmgcs = state;

const world = new SwarmScene();
state.scene = world.scene;
const camera = new THREE.PerspectiveCamera(55, innerWidth / innerHeight, 0.05, 5000);
camera.position.set(-25, 38, 32);

let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setPixelRatio(Math.min(devicePixelRatio, 2));
  renderer.setSize(innerWidth, innerHeight);
  renderer.xr.enabled = true;
  $("view").appendChild(renderer.domElement);
  state.webgl = true;
} catch (err) {
  renderer = null;
  $("hud-note").textContent = `WebGL is not available here (${err.message}); the HUD still updates.`;
}

const controls = renderer ? new OrbitControls(camera, renderer.domElement) : null;
if (controls) {
  controls.enableDamping = true;
  controls.target.set(0, 10, 0);
}
let follow = true;
const followBtn = $("follow");
const setFollow = (on) => { follow = on; followBtn.textContent = `follow: ${on ? "on" : "off"}`; };
followBtn.onclick = () => setFollow(!follow);
addEventListener("keydown", (e) => { if (e.key === "f") setFollow(!follow); });
addEventListener("resize", () => {
  camera.aspect = innerWidth / innerHeight;
  camera.updateProjectionMatrix();
  if (renderer) renderer.setSize(innerWidth, innerHeight);
});

// ------------------------------------------------------------------ connection
let ws = null;
let retryMs = 500;
let lastFrame = null;
const arrivals = [];

function send(msg) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return false;
  if (token && msg.type !== "ping") msg.token = token;
  ws.send(JSON.stringify(msg));
  return true;
}
state.send = send;
// for tests at the boundary: send hands exactly as an XR frame would
state.sendXrHands = (hands) => send(xrMessage(hands, performance.now()));

function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${proto}://${location.host}/ws${token ? `?token=${encodeURIComponent(token)}` : ""}`);
  ws.onopen = () => { state.connected = true; retryMs = 500; conn("connected", true); };
  ws.onclose = () => {
    state.connected = false;
    conn("disconnected: retrying", false);
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 5000);
  };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    if (msg.type === "scene") onScene(msg);
    else if (msg.type === "frame") onFrame(msg);
    else if (msg.type === "error") { state.errors.push(msg); if (state.errors.length > 20) state.errors.shift(); }
  };
}

function conn(text, ok) {
  const el = $("hud-conn");
  el.textContent = text;
  el.className = ok ? "ok" : "bad";
}

const pads = new PadPoller(send, ({ note }) => {
  state.sentPad = pads.sent;
  state.padNote = note;
  $("hud-pad").textContent = note || "sending";
  $("hud-pad").className = note ? "bad" : "ok";
});

function onScene(msg) {
  world.setEnvironment(msg.environment);
  state.sceneMsg = msg;
  if (msg.operator_kind === "gamepad") { $("hud-pad-row").hidden = false; pads.start(); }
  if (msg.control_needs_token && !msg.authorised) $("hud-note").textContent = "view only: no valid access token in this page's address";
}

function onFrame(f) {
  lastFrame = f;
  world.applyFrame(f);
  state.frames += 1;
  state.lastSeq = f.seq;
  state.vehicleObjects = world.vehicleObjects();
  const now = performance.now();
  arrivals.push(now);
  while (arrivals.length && now - arrivals[0] > 5000) arrivals.shift();
  state.fps = arrivals.length > 1 ? (arrivals.length - 1) / ((now - arrivals[0]) / 1000) : 0;
  hud(f);
}

function hud(f) {
  $("hud-t").textContent = `${fmt(f.t_s, 1)} s`;
  $("hud-rate").textContent = `${fmt(state.fps, 0)} Hz`;
  $("hud-alpha").textContent = f.tuning ? fmt(f.tuning.alpha, 2) : "–";
  $("hud-K").textContent = f.tuning ? diag(f.tuning.K) : "–";
  $("hud-B").textContent = f.tuning ? diag(f.tuning.B) : "–";
  $("hud-p").textContent = fmt(f.metrics.p_group, 2);
  $("hud-m").textContent = fmt(f.metrics.m_group, 2);
  // the science's live figures when the loop has them (turn agreement, intrusion, bound binds)
  const live = [["turn", "turn_agreement"], ["intr", "intrusion_median"], ["bound", "bound_bind_fraction"]]
    .filter(([, k]) => f.metrics[k] !== null && f.metrics[k] !== undefined);
  $("hud-autonomy").textContent = fmt(f.metrics.autonomy_share, 2)
    + live.map(([label, k]) => ` · ${label} ${fmt(f.metrics[k], 2)}`).join("");
  const l = f.link;
  const link = $("hud-link");
  link.textContent = `${l.ok}/${l.vehicles}${l.packet_loss_mean ? ` loss ${fmt(100 * l.packet_loss_mean, 0)}%` : ""}`;
  link.className = l.ok === l.vehicles && l.vehicles > 0 ? "ok" : "bad";
  $("hud-members").textContent = f.swarm_running ? `${f.metrics.members} flying` : "not started";
  const op = f.operator;
  $("hud-op").textContent = op.kind + (op.kind === "webxr" ? (op.xr_live ? " (live)" : " (idle)")
    : op.kind === "gamepad" ? (op.pad_live ? " (live)" : " (idle)") : "");
  $("hud-sep").textContent = f.metrics.min_separation_m === null ? "–" : `${fmt(f.metrics.min_separation_m, 1)} m`;
  const push = f.push_ned, mag = push ? Math.hypot(...push) : 0;
  $("hud-push").textContent = mag > 1e-3 ? `${compass(push)} ${fmt(mag, 2)}` : "none";
  const warn = $("hud-warn");
  warn.hidden = !f.toward_solid;
  warn.textContent = f.toward_solid ? `⚠ pulling ${f.toward_solid} agent${f.toward_solid === 1 ? "" : "s"} toward a wall` : "";
  for (const hand of ["left", "right"]) {
    const p = f.planes[hand];
    $(`hud-${hand}`).textContent = p ? `faces ${compass(p.normal)} · w ${fmt(p.weight, 2)}${p.engaged ? "" : " (free)"}` : "–";
  }
}

// ------------------------------------------------------------------ XR
const xr = renderer ? new XrSession(renderer, $("enter-vr"), send, (on) => {
  state.inXr = on;
  if (!on) { world.root.matrixAutoUpdate = true; world.root.matrix.identity(); world.root.position.set(0, 0, 0); world.root.scale.set(1, 1, 1); }
}, world.scene) : null;
if (!renderer) $("enter-vr").textContent = "VR needs WebGL";

function placeWorldForXr() {
  const cal = lastFrame && lastFrame.operator && lastFrame.operator.calibration;
  if (!cal) return;
  world.root.matrixAutoUpdate = false;
  trackingFromWorld(cal, world.root.matrix);
  world.root.matrixWorldNeedsUpdate = true;
}

// ------------------------------------------------------------------ render loop
let prevMs = performance.now();
const target = new THREE.Vector3();
const MONITOR_FRAME_MS = 1000 / 30; // outside VR, 30 renders a second are plenty (frames come at 30)
function tick(tMs, xrFrame) {
  if (!state.inXr && tMs - prevMs < MONITOR_FRAME_MS - 2) return;
  const dt = Math.min(Math.max((tMs - prevMs) / 1000, 0), 0.25);
  prevMs = tMs;
  world.animate(dt);
  if (state.inXr) {
    placeWorldForXr();
    if (xr) { xr.frame(tMs, xrFrame); state.sentXr = xr.sent; }
  } else if (controls) {
    if (follow && lastFrame && lastFrame.centroid_ned) {
      nedToThree(lastFrame.centroid_ned, target);
      const shift = target.clone().sub(controls.target).multiplyScalar(1 - Math.exp(-dt / 0.5));
      controls.target.add(shift);
      camera.position.add(shift);
    }
    controls.update();
  }
  if (renderer) renderer.render(world.scene, camera);
}
if (renderer) renderer.setAnimationLoop(tick);
else setInterval(() => tick(performance.now(), undefined), 50);
connect();

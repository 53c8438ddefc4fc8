// The console page: draws the scene the driver describes, moves it with
// each frame, shows the launcher's figures and sends gamma, pause, resume,
// reset and skip. Everything it
// knows comes over /ws (see services/console/src/lib.rs for the messages).

import * as THREE from "three";
import { OrbitControls } from "/vendor/OrbitControls.js";

const COLOURS = { robot: 0xc9ced6, object: 0xe8833a, fixture: 0x7d848f };
// Larger than any table: the room's floor, drawn darker.
const FLOOR_SIZE = 5.0;
const GAMMA_SEND_MS = 100;

// What tests and tools can read of the page.
const stats = { frames: 0, rendered: 0, fps: 0, tick: 0, version: 0, bodies: 0, task: null,
  ticks: 0, gamma: null, commandGamma: null, source: null, dropped: 0, connected: false,
  tcp: null, device: null, deviceSent: 0, episode: null, seed: null, paused: false,
  lastOutcome: null };
window.teleopConsole = stats;

const container = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
// Drawn in software where there is no GPU: keep the pixel count modest.
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 1.5));
renderer.setSize(window.innerWidth, window.innerHeight);
container.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d2026);
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 100);
camera.up.set(0, 0, 1);
camera.position.set(1.5, -1.05, 0.9);
const orbit = new OrbitControls(camera, renderer.domElement);
orbit.target.set(0.38, 0.0, 0.2);
orbit.update();
// Drawn when something changed (a frame, the camera, the size), not at
// every display refresh: the page stays light beside a busy loop.
let dirty = true;
orbit.addEventListener("change", () => { dirty = true; });
scene.add(new THREE.HemisphereLight(0xffffff, 0x303540, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(1.0, -1.5, 2.5);
scene.add(sun);

let bodies = [];
const world = new THREE.Group();
scene.add(world);

// The agent's feedback at the TCP: where the operator's action leads
// (blue) and where the command, the shared action once blended, leads
// (orange): each arrow is that motion kept up for LEAD_S.
const LEAD_S = 0.5;
const arrows = {
  human: new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 0.1, 0x4a9eff),
  command: new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 0.1, 0xff9a3c),
};
for (const a of Object.values(arrows)) { a.visible = false; scene.add(a); }
let tickRate = 0;
function showArrow(arrow, tcp, motion) {
  if (!tcp || !motion || tickRate <= 0) { arrow.visible = false; return; }
  const v = new THREE.Vector3(...motion).multiplyScalar(tickRate * LEAD_S);
  const length = v.length();
  if (length < 0.002) { arrow.visible = false; return; }
  arrow.position.set(...tcp);
  arrow.setDirection(v.normalize());
  arrow.setLength(length, Math.min(0.02, 0.3 * length), Math.min(0.012, 0.2 * length));
  arrow.visible = true;
}

function geometry(shape) {
  const [a, b, c] = shape.size;
  switch (shape.kind) {
    case "ball": return new THREE.SphereGeometry(a, 24, 16);
    case "cylinder": return new THREE.CylinderGeometry(b, b, 2 * a, 24);
    case "capsule": return new THREE.CapsuleGeometry(b, 2 * a, 6, 16);
    default: return new THREE.BoxGeometry(2 * a, 2 * b, 2 * c);
  }
}

function buildScene(message) {
  world.clear();
  bodies = [];
  for (let i = 0; i < message.bodies; i++) {
    const body = new THREE.Group();
    world.add(body);
    bodies.push(body);
  }
  for (const shape of message.shapes) {
    const floor = shape.kind === "cuboid" && Math.max(...shape.size) > FLOOR_SIZE;
    const material = new THREE.MeshStandardMaterial({
      color: floor ? 0x2a2e35 : COLOURS[shape.part] ?? COLOURS.fixture,
      roughness: shape.part === "robot" ? 0.45 : 0.8,
      metalness: shape.part === "robot" ? 0.3 : 0.0,
    });
    const mesh = new THREE.Mesh(geometry(shape), material);
    mesh.position.fromArray(shape.position);
    mesh.quaternion.fromArray(shape.orientation);
    bodies[shape.body]?.add(mesh);
  }
  stats.version = message.version;
  stats.bodies = message.bodies;
  dirty = true;
  stats.task = message.task;
  text("task", message.task);
}

function text(id, value) {
  document.getElementById(id).textContent = value;
}

function showFrame(frame) {
  stats.frames += 1;
  if (frame.version === stats.version) {
    frame.poses.forEach((p, i) => {
      const body = bodies[i];
      if (body) {
        body.position.set(p[0], p[1], p[2]);
        body.quaternion.set(p[3], p[4], p[5], p[6]);
      }
    });
    stats.tick = frame.tick;
    dirty = true;
  }
  text("episode", `${frame.episode} (tick ${frame.tick})`);
  stats.episode = frame.episode;
  stats.seed = frame.seed;
  stats.lastOutcome = frame.last_outcome;
  if (frame.last_outcome) text("outcome", frame.last_outcome);
  const s = frame.status;
  if (s) {
    const [p50, p99, p999, max] = s.latency_ms.map((v) => v.toFixed(2));
    text("rate", `${s.tick_rate.toFixed(0)} /s`);
    text("misses", `${s.misses}`);
    text("latency", `p50 ${p50} p99 ${p99} p99.9 ${p999} max ${max} ms`);
    text("episodes", s.budget > 0 ? `${s.episodes} / ${s.budget}` : `${s.episodes}`);
    text("success", s.success_rate === null ? "-" : `${(100 * s.success_rate).toFixed(0)}%`);
    text("health", `${s.restarts} / ${s.down}${s.assist_lost ? " (assist lost)" : ""}`);
    stats.gamma = s.gamma;
    stats.ticks = s.ticks;
    tickRate = s.tick_rate;
    text("gamma-value", s.gamma.toFixed(2));
    showPaused(s.paused);
  }
  if (frame.command) {
    stats.source = frame.command.source;
    stats.commandGamma = frame.command.gamma;
    text("source", `${frame.command.source} (gamma ${frame.command.gamma.toFixed(2)})`);
    text("gamma-effective", frame.command.source === "shared" ? frame.command.gamma.toFixed(2) : "-");
  }
  if (frame.alignment !== null) {
    text("alignment", frame.alignment.toFixed(2));
    const bar = document.getElementById("alignment-bar");
    bar.style.width = `${Math.max(0, frame.alignment) * 100}%`;
  }
  text("controls", `${frame.controls.applied} / ${frame.controls.dropped}`);
  stats.dropped = frame.controls.dropped;
  stats.tcp = frame.tcp;
  showArrow(arrows.human, frame.tcp, frame.human_motion);
  showArrow(arrows.command, frame.tcp, frame.command_motion);
  stats.arrows = [arrows.human.visible, arrows.command.visible];
  if (frame.tcp) text("tcp", frame.tcp.map((v) => v.toFixed(3)).join(", "));
}

let socket = null;
let retry = 250;
function connect() {
  socket = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  socket.onopen = () => {
    retry = 250;
    stats.connected = true;
    const link = document.getElementById("link");
    link.textContent = "live";
    link.className = "ok";
  };
  socket.onmessage = (event) => {
    const message = JSON.parse(event.data);
    if (message.type === "shapes") buildScene(message);
    else if (message.type === "frame") showFrame(message);
  };
  socket.onclose = () => {
    stats.connected = false;
    const link = document.getElementById("link");
    link.textContent = "reconnecting";
    link.className = "bad";
    setTimeout(connect, retry);
    retry = Math.min(4000, retry * 2);
  };
}
connect();

// Gamma: at most one message per GAMMA_SEND_MS while the slider moves,
// and always the last position.
const slider = document.getElementById("gamma");
let gammaTimer = null;
function sendGamma() {
  gammaTimer = null;
  const gamma = Number(slider.value);
  if (socket?.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify({ type: "set-gamma", gamma }));
    text("gamma-asked", `(asked ${gamma.toFixed(2)})`);
  }
}
slider.addEventListener("input", () => {
  if (gammaTimer === null) gammaTimer = setTimeout(sendGamma, GAMMA_SEND_MS);
});

// Pause, resume, reset, skip: as `teleop control` does. The pause button
// shows what the launcher says, not what was last clicked.
function sendRun(action) {
  if (socket?.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ type: "run", action }));
}
const pauseButton = document.getElementById("pause");
function showPaused(paused) {
  stats.paused = paused;
  pauseButton.textContent = paused ? "Resume" : "Pause";
  pauseButton.className = paused ? "paused" : "";
  const link = document.getElementById("link");
  if (stats.connected) {
    link.textContent = paused ? "paused" : "live";
    link.className = paused ? "paused" : "ok";
  }
}
function togglePause() { sendRun(stats.paused ? "resume" : "pause"); }
pauseButton.addEventListener("click", togglePause);
document.getElementById("reset").addEventListener("click", () => sendRun("reset"));
document.getElementById("skip").addEventListener("click", () => sendRun("skip"));
window.addEventListener("keydown", (e) => {
  if (e.code === "KeyP" && !(e.target instanceof HTMLInputElement)) togglePause();
});

// --- Devices -------------------------------------------------------------
// Each sends {"type":"device", ...} (see services/operator/src/device/wire.rs)
// to the operator's bridge, at DEVICE_HZ while it is in use. A page that
// stops sending (closed, hidden, unfocused) lets the bridge hold the robot.
const DEVICE_HZ = 30;
const KEYS = {
  KeyW: [0, 1], ArrowUp: [0, 1], KeyS: [0, -1], ArrowDown: [0, -1],
  KeyA: [1, 1], ArrowLeft: [1, 1], KeyD: [1, -1], ArrowRight: [1, -1],
  KeyR: [2, 1], PageUp: [2, 1], KeyF: [2, -1], PageDown: [2, -1],
};
const TURN_KEYS = { KeyQ: 1, KeyE: -1 };
const held = new Set();
let grip = 0;
window.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLInputElement) return;
  if (e.code === "Space") { grip = grip > 0.5 ? 0 : 1; e.preventDefault(); }
  if (e.code in KEYS || e.code in TURN_KEYS) { held.add(e.code); e.preventDefault(); }
});
window.addEventListener("keyup", (e) => held.delete(e.code));
window.addEventListener("blur", () => held.clear());

function send(message) {
  if (socket?.readyState !== WebSocket.OPEN) return;
  socket.send(JSON.stringify(message));
  stats.deviceSent += 1;
  stats.device = message.device;
  text("device", message.device);
}

function keyboardSample() {
  const linear = [0, 0, 0];
  for (const code of held) if (code in KEYS) linear[KEYS[code][0]] += KEYS[code][1];
  let yaw = 0;
  for (const code of held) if (code in TURN_KEYS) yaw += TURN_KEYS[code];
  const clamp = (v) => Math.max(-1, Math.min(1, v));
  return { type: "device", device: "keyboard", clutch: held.size > 0,
    linear: linear.map(clamp), angular: [0, 0, clamp(yaw)], grip };
}

const DEADZONE = 0.15;
function gamepadSample() {
  const pad = [...(navigator.getGamepads?.() ?? [])].find((p) => p && p.connected);
  if (!pad) return null;
  const axis = (i) => { const v = pad.axes[i] ?? 0; return Math.abs(v) < DEADZONE ? 0 : v; };
  const pressed = (i) => pad.buttons[i]?.pressed ?? false;
  // Left stick: forward/back and left/right; right stick: up/down and yaw;
  // left shoulder held: the clutch; right trigger: the grip.
  return { type: "device", device: "gamepad", clutch: pressed(4),
    linear: [-axis(1), -axis(0), -axis(3)], angular: [0, 0, -axis(2)],
    grip: pad.buttons[7]?.value ?? 0 };
}

// Tools and tests drive the same path a headset's frames take: a pose
// stream handed to send(). Once used, the keyboard and gamepad stop.
let injected = false;
window.teleopConsoleInject = (message) => { injected = true; send(message); };

setInterval(() => {
  if (xrSession || injected) return; // the headset's frames send their own
  if (document.visibilityState !== "visible" || !document.hasFocus()) return;
  send(gamepadSample() ?? keyboardSample());
}, 1000 / DEVICE_HZ);

// WebXR: tracked hands (wrist and fingertips) or a tracked controller
// (grip pose, squeeze = clutch, trigger = grip). The headset's frame (y
// up, -z ahead) is turned into the robot's (z up, x ahead, y left), so a
// hand moved ahead moves the robot ahead; the bridge follows the motion
// since the clutch engaged.
let xrSession = null;
let xrSpace = null;
const toRobot = (p) => [-p.z, -p.x, p.y];
const quatToRobot = (q) => [-q.z, -q.x, q.y, q.w];
const TIPS = ["index-finger-tip", "middle-finger-tip", "ring-finger-tip", "pinky-finger-tip", "thumb-tip"];

function xrSample(frame) {
  for (const source of xrSession.inputSources) {
    if (source.hand) {
      const wrist = frame.getJointPose(source.hand.get("wrist"), xrSpace);
      if (!wrist) continue;
      const tips = [];
      for (const name of TIPS) {
        const pose = frame.getJointPose(source.hand.get(name), xrSpace);
        if (!pose) return null;
        tips.push(...toRobot(pose.transform.position));
      }
      const [ix, iy, iz] = tips.slice(0, 3);
      const [tx, ty, tz] = tips.slice(12, 15);
      const pinch = Math.hypot(ix - tx, iy - ty, iz - tz);
      return { type: "device", device: "xr-hand", clutch: true,
        position: toRobot(wrist.transform.position),
        orientation: quatToRobot(wrist.transform.orientation),
        grip: Math.max(0, Math.min(1, (0.08 - pinch) / 0.06)), fingertips: tips };
    }
    if (source.gripSpace && source.gamepad) {
      const pose = frame.getPose(source.gripSpace, xrSpace);
      if (!pose) continue;
      return { type: "device", device: "xr-controller",
        clutch: source.gamepad.buttons[1]?.pressed ?? false,
        position: toRobot(pose.transform.position),
        orientation: quatToRobot(pose.transform.orientation),
        grip: source.gamepad.buttons[0]?.value ?? 0 };
    }
  }
  return null;
}

let lastXrSend = 0;
function onXrFrame(time, frame) {
  xrSession?.requestAnimationFrame(onXrFrame);
  if (time - lastXrSend < 1000 / DEVICE_HZ) return;
  const sample = xrSample(frame);
  if (sample) { send(sample); lastXrSend = time; }
}

async function enterXr() {
  xrSession = await navigator.xr.requestSession("immersive-vr", { optionalFeatures: ["hand-tracking"] });
  xrSpace = await xrSession.requestReferenceSpace("local");
  renderer.xr.enabled = true;
  await renderer.xr.setSession(xrSession);
  xrSession.addEventListener("end", () => { xrSession = null; renderer.xr.enabled = false; });
  xrSession.requestAnimationFrame(onXrFrame);
}
const xrButton = document.getElementById("xr");
navigator.xr?.isSessionSupported("immersive-vr").then((ok) => {
  if (ok) { xrButton.hidden = false; xrButton.onclick = () => enterXr().catch((e) => text("device", `headset: ${e.message}`)); }
});

window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  dirty = true;
});

let fpsStart = performance.now();
let fpsFrames = 0;
function render(now) {
  if (!dirty && !renderer.xr.isPresenting) return;
  dirty = false;
  renderer.render(scene, camera);
  stats.rendered += 1;
  fpsFrames += 1;
  if (now - fpsStart >= 1000) {
    stats.fps = (1000 * fpsFrames) / (now - fpsStart);
    text("fps", `${stats.fps.toFixed(0)} frames/s`);
    fpsStart = now;
    fpsFrames = 0;
  }
}
renderer.setAnimationLoop(render);

// The console page: draws the scene the driver describes, moves it with
// each frame, shows the launcher's figures and sends gamma. Everything it
// knows comes over /ws (see services/console/src/lib.rs for the messages).

import * as THREE from "three";
import { OrbitControls } from "/vendor/OrbitControls.js";

const COLOURS = { robot: 0xc9ced6, object: 0xe8833a, fixture: 0x7d848f };
// Larger than any table: the room's floor, drawn darker.
const FLOOR_SIZE = 5.0;
const GAMMA_SEND_MS = 100;

// What tests and tools can read of the page.
const stats = { frames: 0, rendered: 0, fps: 0, tick: 0, version: 0, bodies: 0, task: null,
  ticks: 0, gamma: null, commandGamma: null, source: null, dropped: 0, connected: false };
window.teleopConsole = stats;

const container = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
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
scene.add(new THREE.HemisphereLight(0xffffff, 0x303540, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(1.0, -1.5, 2.5);
scene.add(sun);

let bodies = [];
const world = new THREE.Group();
scene.add(world);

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
  }
  text("episode", `${frame.episode} (tick ${frame.tick})`);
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
    text("gamma-value", s.gamma.toFixed(2));
  }
  if (frame.command) {
    stats.source = frame.command.source;
    stats.commandGamma = frame.command.gamma;
    text("source", `${frame.command.source} (gamma ${frame.command.gamma.toFixed(2)})`);
  }
  if (frame.alignment !== null) {
    text("alignment", frame.alignment.toFixed(2));
    const bar = document.getElementById("alignment-bar");
    bar.style.width = `${Math.max(0, frame.alignment) * 100}%`;
  }
  text("controls", `${frame.controls.applied} / ${frame.controls.dropped}`);
  stats.dropped = frame.controls.dropped;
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

window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

let fpsStart = performance.now();
let fpsFrames = 0;
function render(now) {
  renderer.render(scene, camera);
  stats.rendered += 1;
  fpsFrames += 1;
  if (now - fpsStart >= 1000) {
    stats.fps = (1000 * fpsFrames) / (now - fpsStart);
    text("fps", `${stats.fps.toFixed(0)} frames/s`);
    fpsStart = now;
    fpsFrames = 0;
  }
  requestAnimationFrame(render);
}
requestAnimationFrame(render);

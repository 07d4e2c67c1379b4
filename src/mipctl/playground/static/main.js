// The playground's page: one WebSocket session (docs/playground.md), its views, its controls,
// the configuration in the URL and window.mipctlPlayground for automation.
import { TopView, drawTilt } from "./view.js";
import { Plots } from "./plots.js";

const $ = (id) => document.getElementById(id);
const top = new TopView($("top")), plots = new Plots($("plots"));
let ws = null, latest = null, config = null, dragging = null;
const waiting = [];

function urlConfig() {   // ?controller=&realism=&speed=&goal=x,y,th&x0=7 numbers&gains=k:v,k:v&paused=1
  const q = new URLSearchParams(location.search), c = {};
  if (q.get("controller")) c.controller = q.get("controller");
  if (q.get("realism")) c.realism = q.get("realism");
  if (q.get("speed")) c.speed = Number(q.get("speed"));
  if (q.get("goal")) c.goal = q.get("goal").split(",").map(Number);
  if (q.get("x0")) c.x0 = q.get("x0").split(",").map(Number);
  if (q.get("paused")) c.paused = q.get("paused") === "1";
  if (q.get("gains")) {
    c.gains = {};
    for (const kv of q.get("gains").split(",")) { const [k, v] = kv.split(":"); c.gains[k] = Number(v); }
  }
  return c;
}

function saveUrl() {   // the set-up in the address: a link reproduces it
  if (!config) return;
  const q = new URLSearchParams();
  q.set("controller", config.controller); q.set("realism", config.realism); q.set("speed", String(config.speed));
  q.set("goal", (latest ? latest.goal : config.goal).map((v) => +v.toFixed(4)).join(","));
  if (config.x0.some((v) => v !== 0)) q.set("x0", config.x0.join(","));
  if (config.changed && Object.keys(config.changed).length)
    q.set("gains", Object.entries(config.changed).map(([k, v]) => `${k}:${v}`).join(","));
  history.replaceState(null, "", "?" + q.toString());
}

function send(msg) {
  if (!ws || ws.readyState !== WebSocket.OPEN) { waiting.push(msg); return; }
  ws.send(JSON.stringify(msg));
}

function say(text) { $("message").textContent = text; }

function fillSelect(sel, names, value) {
  sel.innerHTML = "";
  for (const n of names) { const o = document.createElement("option"); o.value = n; o.textContent = n; sel.append(o); }
  sel.value = value;
}

function showGains(c) {
  const box = $("gain-fields"); box.innerHTML = "";
  for (const [k, v] of Object.entries(c.gains)) {
    const l = document.createElement("label"), inp = document.createElement("input"), e = document.createElement("span");
    l.textContent = k; inp.name = k; inp.value = String(v); inp.id = "gain-" + k; e.className = "err"; e.id = "err-" + k;
    l.append(inp, e); box.append(l);
  }
}

function onConfig(c) {
  const prev = config;
  config = c;
  config.changed = prev ? (prev.controller === c.controller ? prev.changed : {}) : (urlConfig().gains || {});
  fillSelect($("controller"), c.controllers, c.controller);
  fillSelect($("realism"), c.realisms, c.realism);
  $("speed").value = String(c.speed);
  showGains(c); saveUrl();
}

function onError(m) {
  say(m.message);
  if (m.field.startsWith("gains.")) {
    const k = m.field.slice(6), e = $("err-" + k), inp = $("gain-" + k);
    if (e) e.textContent = m.message.replace(m.field + ": ", "");
    if (inp) inp.classList.add("bad");
  }
}

function download(m) {
  for (const [name, content] of Object.entries(m.files)) {
    const data = typeof content === "string" ? content
      : Uint8Array.from(atob(content.base64), (ch) => ch.charCodeAt(0));
    const a = document.createElement("a");
    a.href = URL.createObjectURL(new Blob([data])); a.download = name; a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }
  $("command").textContent = "replay: " + m.command;
  api.lastDownload = m;
}

function onFrame(f) {
  latest = f;
  top.add(f); plots.add(f);
  const st = $("status"), label = f.paused && f.status === "ok" ? "paused" : f.status;
  st.textContent = label; st.className = "badge " + label;
  $("clock").textContent = `t = ${f.t.toFixed(2)} s`;
  $("pause").textContent = f.paused ? "resume" : "pause";
}

function connect() {
  ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  ws.onopen = () => { send({ type: "hello", config: urlConfig() }); while (waiting.length) send(waiting.shift()); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "frame") onFrame(m);
    else if (m.type === "config") onConfig(m);
    else if (m.type === "error") onError(m);
    else if (m.type === "download") download(m);
  };
  ws.onclose = (ev) => { say(`disconnected (${ev.code}${ev.reason ? ": " + ev.reason : ""})`); $("status").textContent = "closed"; };
}

function render() {
  if (latest) { top.draw(latest); drawTilt($("tilt"), latest); plots.draw(); }
  requestAnimationFrame(render);
}

const api = {
  state: () => (latest ? JSON.parse(JSON.stringify(latest)) : null),
  config: () => (config ? JSON.parse(JSON.stringify(config)) : null),
  setGoal: (x, y, theta = 0) => { top.trail = []; send({ type: "set_goal", x, y, theta }); },
  push: (impulse, yaw = 0) => send({ type: "push", impulse, yaw }),
  setController: (name) => { top.trail = []; send({ type: "set_controller", name }); },
  setRealism: (name) => send({ type: "set_realism", name }),
  setGains: (gains) => send({ type: "set_gains", gains }),
  setSpeed: (value) => send({ type: "speed", value }),
  reset: (x0) => { top.trail = []; plots.clear(); send(x0 ? { type: "reset", x0 } : { type: "reset" }); },
  pause: () => send({ type: "pause" }),
  resume: () => send({ type: "resume" }),
  step: (ms = 20) => send({ type: "step", ms }),
  download: (format = "csv") => send({ type: "download", format }),
  toScreen: (x, y) => top.toScreen(x, y),   // canvas pixels of a floor point (for tests)
  lastDownload: null,
};
window.mipctlPlayground = api;

// ---- controls
$("controller").onchange = (e) => api.setController(e.target.value);
$("realism").onchange = (e) => api.setRealism(e.target.value);
$("speed").onchange = (e) => { api.setSpeed(Number(e.target.value)); if (config) { config.speed = Number(e.target.value); saveUrl(); } };
$("pause").onclick = () => (latest && latest.paused ? api.resume() : api.pause());
$("step").onclick = () => api.step(20);
$("reset").onclick = () => api.reset();
$("push-fwd").onclick = () => api.push(1.0);
$("push-back").onclick = () => api.push(-1.0);
$("yaw-left").onclick = () => api.push(0, 0.2);
$("yaw-right").onclick = () => api.push(0, -0.2);
$("dl-csv").onclick = () => api.download("csv");
$("dl-npz").onclick = () => api.download("npz");
$("gains").onsubmit = (e) => {
  e.preventDefault();
  const g = {};
  for (const inp of $("gain-fields").querySelectorAll("input")) {
    inp.classList.remove("bad"); $("err-" + inp.name).textContent = "";
    if (inp.value.trim() !== String(config.gains[inp.name])) {
      const v = Number(inp.value);
      g[inp.name] = inp.value.trim() === "" || !Number.isFinite(v) ? inp.value : v;  // the server names a bad one
    }
  }
  if (Object.keys(g).length) { Object.assign(config.changed, g); api.setGains(g); }
};
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
  const keys = { ArrowUp: [1.0, 0], ArrowDown: [-1.0, 0], ArrowLeft: [0, 0.2], ArrowRight: [0, -0.2] };
  if (keys[e.key]) { e.preventDefault(); api.push(...keys[e.key]); }
});
// click to set a goal, drag for its heading
const canvasPoint = (e) => { const r = $("top").getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
$("top").addEventListener("mousedown", (e) => {
  const [x, y] = top.toWorld(...canvasPoint(e));
  dragging = { x, y, theta: latest ? latest.goal[2] : 0 };
  top.drag = { goal: [x, y, dragging.theta] };
});
window.addEventListener("mousemove", (e) => {
  if (!dragging) return;
  const [x, y] = top.toWorld(...canvasPoint(e));
  if (Math.hypot(x - dragging.x, y - dragging.y) > 0.05) dragging.theta = Math.atan2(y - dragging.y, x - dragging.x);
  top.drag = { goal: [dragging.x, dragging.y, dragging.theta] };
});
window.addEventListener("mouseup", () => {
  if (!dragging) return;
  api.setGoal(dragging.x, dragging.y, dragging.theta);
  dragging = null; setTimeout(() => { top.drag = null; saveUrl(); }, 100);
});

connect();
requestAnimationFrame(render);

// jde-nav live view: draws what `jde view` pushes over its WebSocket (no library, no build).
// Messages in: hello, map (PNG), field (PNG + route), frame (robot, laser, tree, trail ...),
// goal_sent / info / error. Messages out: {type: "goal", x, y}, {type: "cancel"}.
// Frames arrive at a bounded rate; drawing happens at most once per animation frame.
"use strict";

const view = {
  connected: false, frames: 0, mapLoaded: false, treeRows: 0, lastPhase: "",
  colours: {route: [255, 215, 0], "follow-gradient": [0, 180, 0], vff: [255, 140, 0],
            other: [40, 90, 255], goal: [220, 0, 0]},
};
window.jdeView = view;  // read by tests and handy in the console

const canvas = document.getElementById("map");
const ctx = canvas.getContext("2d");
const trailLayer = document.createElement("canvas");
const trailCtx = trailLayer.getContext("2d");
const $ = (id) => document.getElementById(id);

let socket = null;
let map = null;        // {meta, image}
let field = null;      // {meta, image, route, goal}
let frame = null;      // the latest frame
let scale = 1;         // px per map cell
let trail = {epoch: -1, points: [], owners: []};
let trailDrawn = 0;    // points of `trail` already on the trail layer
let drawPending = false;

const rgb = (c, a = 1) => `rgba(${c[0]},${c[1]},${c[2]},${a})`;
const ownerColour = (name) => view.colours[name] || view.colours.other;

// --- connection ------------------------------------------------------------------------------
function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/ws`);
  socket.onopen = () => { view.connected = true; status("conn", "connected", true); };
  socket.onclose = () => {
    view.connected = false;
    status("conn", "disconnected: retrying…", false);
    setTimeout(connect, 1000);  // `jde view` or the whole stack restarted
  };
  socket.onmessage = (event) => receive(JSON.parse(event.data));
}

function status(id, text, good) {
  const el = $(id);
  el.textContent = text;
  el.className = good ? "good" : "bad";
}

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
  else say("not connected", true);
}

function say(text, error = false) {
  const el = $("message");
  el.textContent = text;
  el.className = "message" + (error ? " error" : "");
}

function receive(message) {
  switch (message.type) {
    case "hello":
      $("robot").textContent = `robot ${message.robot} @ ${message.router}`;
      Object.assign(view.colours, message.colours || {});
      legend();
      break;
    case "map": loadMap(message); break;
    case "field": loadField(message); break;
    case "frame": onFrame(message); break;
    case "goal_sent":
      say(`goal ${message.goal_id} sent: (${message.x.toFixed(2)}, ${message.y.toFixed(2)})`);
      break;
    case "info": say(message.message); break;
    case "error": say(message.message, true); break;
  }
}

function image(png, done) {
  const img = new Image();
  img.onload = () => done(img);
  img.src = "data:image/png;base64," + png;
}

function loadMap(message) {
  image(message.png, (img) => {
    map = {meta: message, image: img};
    view.mapLoaded = true;
    $("sim-map").textContent = `${message.name} (${message.width}×${message.height} cells, ` +
      `${message.resolution} m)`;
    resize();
  });
}

function loadField(message) {
  if (!message.png) {
    field = message.goal_id ? {meta: message, image: null, route: message.route || [],
                               goal: message.goal} : null;
    redraw();
    return;
  }
  image(message.png, (img) => {
    field = {meta: message, image: img, route: message.route || [], goal: message.goal};
    redraw();
  });
}

// --- frames ----------------------------------------------------------------------------------
function onFrame(message) {
  view.frames += 1;
  frame = message;
  const t = message.trail;
  if (t.epoch !== trail.epoch || t.start === 0) {
    trail = {epoch: t.epoch, points: [], owners: t.owners};
    trailDrawn = 0;
    trailCtx.clearRect(0, 0, trailLayer.width, trailLayer.height);
  }
  trail.owners = t.owners;
  for (const v of t.points) trail.points.push(v);
  view.trailPoints = trail.points.length / 3;
  view.trailOwners = trail.owners;
  panels(message);
  redraw();
}

function redraw() {
  if (!drawPending) {
    drawPending = true;
    requestAnimationFrame(() => { drawPending = false; draw(); });
  }
}

function text(id, value) {
  const el = $(id);
  if (el.textContent !== value) el.textContent = value;
}

function panels(f) {
  if (f.clock) {
    text("clock", `${f.clock.stamp.toFixed(1)} s`);
    text("rate", `×${f.clock.rate.toFixed(1)}`);
  }
  const silence = $("silence");
  if (f.data_age_s === null || f.data_age_s > 2) {
    silence.textContent = f.data_age_s === null ? "no data from the stack yet"
      : `stack silent for ${f.data_age_s.toFixed(0)} s`;
    silence.classList.remove("hidden");
  } else {
    silence.classList.add("hidden");
  }
  const nav = f.nav;
  if (nav) {
    const phase = $("nav-phase");
    text("nav-phase", nav.phase);
    phase.className = `phase-${nav.phase}`;
    view.lastPhase = nav.phase;
    text("nav-goal", nav.goal_id ? `${nav.goal_id}: (${nav.goal_x.toFixed(2)}, ` +
      `${nav.goal_y.toFixed(2)})` : "–");
    text("nav-left", nav.distance_left === null || nav.distance_left < 0 ? "–"
      : `${nav.distance_left.toFixed(2)} m`);
    text("nav-speed", `${nav.speed.toFixed(2)} m/s`);
    text("nav-control", nav.in_control || "–");
    text("nav-elapsed", `${nav.elapsed_s.toFixed(1)} s`);
    text("nav-reason", nav.reason ? `${nav.reason}${nav.message ? ": " + nav.message : ""}`
      : (nav.message || "–"));
  }
  if (f.pose && f.clock) text("sim-run", `${f.clock.run} / ${f.pose.collisions}`);
  if (f.stats) {
    // Only commands computed from a scan carry its seq (VFF, Give-Way, Recovery); while
    // Follow-Gradient drives from the pose there is no figure, which is not 0 ms.
    text("sim-latency", f.stats.latency_samples > 0
      ? `p50 ${f.stats.latency_p50_ms.toFixed(2)} ms, ` +
        `p99 ${f.stats.latency_p99_ms.toFixed(2)} ms (${f.stats.latency_samples} commands)`
      : "– (no command computed from a scan yet)");
  }
  text("motors", f.motor_owner ? `motors: ${f.motor_owner}` : "motors: nobody");
  tree(f.tree);
}

function tree(rows) {
  const body = $("tree-body");
  view.treeRows = rows.length;
  if (!rows.length) {
    body.innerHTML = '<tr><td colspan="8">no schema known to the runtime yet</td></tr>';
    return;
  }
  const depth = {};
  const html = rows.map((r) => {
    depth[r.name] = r.parent && r.parent in depth ? depth[r.parent] + 1 : 0;
    const age = r.age_s === null ? "never" : `${r.age_s.toFixed(1)} s`;
    const flags = r.flags.map((f) => `<span class="flag flag-${f}">${f}</span>`).join(" ");
    return `<tr data-schema="${r.name}"><td style="padding-left:${6 + 14 * depth[r.name]}px">` +
      `${r.name}</td><td class="state-${r.state}">${r.state}</td><td>${r.parent || "–"}</td>` +
      `<td>${r.period}s</td><td>${r.iterations}</td><td>${age}</td><td>${r.last_ms}</td>` +
      `<td>${flags}</td></tr>`;
  }).join("");
  if (body.innerHTML !== html) body.innerHTML = html;
}

function legend() {
  $("lg-follow").style.background = rgb(view.colours["follow-gradient"]);
  $("lg-vff").style.background = rgb(view.colours.vff);
  $("lg-other").style.background = rgb(view.colours.other);
  $("lg-route").style.background = rgb(view.colours.route);
  $("lg-goal").style.borderColor = rgb(view.colours.goal);
}

// --- geometry --------------------------------------------------------------------------------
function resize() {
  if (!map) return;
  const box = $("mapbox").clientWidth - 2;
  const tall = window.innerHeight - canvas.getBoundingClientRect().top - 40;
  scale = Math.max(0.2, Math.min(box / map.meta.width, Math.max(200, tall) / map.meta.height));
  canvas.width = trailLayer.width = Math.round(map.meta.width * scale);
  canvas.height = trailLayer.height = Math.round(map.meta.height * scale);
  trailDrawn = 0;
  trailCtx.clearRect(0, 0, trailLayer.width, trailLayer.height);
  redraw();
}

function toPx(x, y) {
  const m = map.meta;
  return [(x - m.origin[0]) / m.resolution * scale,
          (m.height - (y - m.origin[1]) / m.resolution) * scale];
}

function toWorld(px, py) {
  const m = map.meta;
  return [m.origin[0] + px / scale * m.resolution,
          m.origin[1] + (m.height - py / scale) * m.resolution];
}

const metres = (d) => d / map.meta.resolution * scale;
view.worldToCanvas = (x, y) => (map ? toPx(x, y) : null);  // for tests: where to click

// --- drawing ---------------------------------------------------------------------------------
function draw() {
  if (!map) return;
  const showField = $("show-field").checked && field && field.image;
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(showField ? field.image : map.image, 0, 0, canvas.width, canvas.height);
  if (field && field.route.length > 2) {
    ctx.strokeStyle = rgb(view.colours.route);
    ctx.lineWidth = Math.max(2, scale * 0.8);
    ctx.beginPath();
    for (let i = 0; i < field.route.length; i += 2) {
      const [px, py] = toPx(field.route[i], field.route[i + 1]);
      if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
    }
    ctx.stroke();
  }
  drawTrail();
  ctx.drawImage(trailLayer, 0, 0);
  if (!frame) return;
  drawGoal();
  if ($("show-laser").checked) drawLaser(frame.laser);
  for (const m of frame.movers) drawMover(m);
  if (frame.intruder) disc(frame.intruder, frame.intruder.radius, "#6a1b9a", "#fff");
  if (frame.pose) {
    if (frame.security) drawSecurity(frame.pose, frame.security);
    const owner = frame.pose.controller;
    const fill = owner ? rgb(ownerColour(owner)) : "#455a64";
    if (frame.robot_footprint && frame.robot_footprint.length) {
      polygon(frame.pose, frame.robot_footprint, fill, "#000");
    } else {
      disc(frame.pose, frame.robot_radius, fill, "#000");
    }
  }
}

function drawTrail() {
  const p = trail.points;
  const radius = Math.max(1.2, scale * 0.5);
  for (let i = trailDrawn * 3; i + 2 < p.length; i += 3) {
    const [px, py] = toPx(p[i], p[i + 1]);
    trailCtx.fillStyle = rgb(ownerColour(trail.owners[p[i + 2]] || ""));
    trailCtx.beginPath();
    trailCtx.arc(px, py, radius, 0, 2 * Math.PI);
    trailCtx.fill();
  }
  trailDrawn = Math.floor(p.length / 3);
}

function drawGoal() {
  const nav = frame.nav;
  let goal = null;
  if (nav && nav.goal_id && nav.phase !== "idle") goal = [nav.goal_x, nav.goal_y];
  else if (field && field.goal) goal = field.goal;
  if (!goal) return;
  const [gx, gy] = toPx(goal[0], goal[1]);
  ctx.strokeStyle = rgb(view.colours.goal);
  ctx.lineWidth = 3;
  ctx.beginPath();
  ctx.arc(gx, gy, Math.max(7, metres(0.3)), 0, 2 * Math.PI);
  ctx.stroke();
}

function drawLaser(points) {
  ctx.fillStyle = "#d500f9";
  const size = Math.max(2, scale * 0.6);
  for (let i = 0; i + 1 < points.length; i += 2) {
    const [px, py] = toPx(points[i], points[i + 1]);
    ctx.fillRect(px - size / 2, py - size / 2, size, size);
  }
}

function drawMover(m) {
  ctx.fillStyle = "rgba(84,110,122,0.85)";
  if (m.shape === "circle") {
    disc(m, m.a, "rgba(84,110,122,0.85)", null);
    return;
  }
  const [px, py] = toPx(m.x, m.y);
  ctx.save();
  ctx.translate(px, py);
  ctx.rotate(-m.theta);
  ctx.fillRect(-metres(m.a) / 2, -metres(m.b) / 2, metres(m.a), metres(m.b));
  ctx.restore();
}

function disc(pose, radius, fill, heading) {
  const [px, py] = toPx(pose.x, pose.y);
  const r = Math.max(3, metres(radius));
  ctx.fillStyle = fill;
  ctx.beginPath();
  ctx.arc(px, py, r, 0, 2 * Math.PI);
  ctx.fill();
  if (heading !== null && pose.theta !== undefined) {
    ctx.strokeStyle = heading;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(px, py);
    ctx.lineTo(px + r * Math.cos(pose.theta), py - r * Math.sin(pose.theta));
    ctx.stroke();
  }
}

// The robot's own outline: corners [x, y] m in its frame (x ahead, y left), a heading line.
function polygon(pose, corners, fill, heading) {
  const [px, py] = toPx(pose.x, pose.y);
  ctx.save();
  ctx.translate(px, py);
  ctx.rotate(-pose.theta);
  ctx.fillStyle = fill;
  ctx.beginPath();
  corners.forEach(([x, y], i) => (i ? ctx.lineTo : ctx.moveTo).call(ctx, metres(x), -metres(y)));
  ctx.closePath();
  ctx.fill();
  const front = Math.max(...corners.map(([x]) => x));
  ctx.strokeStyle = heading;
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(0, 0);
  ctx.lineTo(metres(front), 0);
  ctx.stroke();
  ctx.restore();
}

function drawSecurity(pose, s) {
  const [px, py] = toPx(pose.x, pose.y);
  ctx.save();
  ctx.translate(px, py);
  ctx.rotate(-pose.theta);
  const x0 = -metres(s.back), w = metres(s.back + s.front);
  const y0 = -metres(s.half_width), h = metres(2 * s.half_width);
  if (s.invaded) {
    ctx.fillStyle = rgb(view.colours.vff, 0.25);
    ctx.fillRect(x0, y0, w, h);
  }
  ctx.strokeStyle = rgb(view.colours.vff, s.invaded ? 1 : 0.7);
  ctx.lineWidth = 1.5;
  ctx.strokeRect(x0, y0, w, h);
  ctx.restore();
}

// --- input -----------------------------------------------------------------------------------
canvas.addEventListener("click", (event) => {
  if (!map) return;
  const box = canvas.getBoundingClientRect();
  const [x, y] = toWorld(event.clientX - box.left, event.clientY - box.top);
  send({type: "goal", x: Math.round(x * 100) / 100, y: Math.round(y * 100) / 100});
});
$("cancel").addEventListener("click", () => send({type: "cancel"}));
$("show-field").addEventListener("change", redraw);
$("show-laser").addEventListener("change", redraw);
window.addEventListener("resize", resize);

legend();
connect();

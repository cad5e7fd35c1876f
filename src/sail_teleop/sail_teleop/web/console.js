// The teacher's console: draws what /events streams (the course, the boats with their headings and
// tracks, the targets, the phase, the teaching's progress, what the keys steer, the summed reward) and
// sends the keys pressed here to POST /key; a click on a boat's name sends its selection key.
// A held key is sent again every repeat interval until it is released, as a keyboard's auto-repeat:
// teleop_node holds a turn only while its key keeps coming. window.sailConsole.status (also the JSON
// in #status) tells what the page has received, drawn and sent.
"use strict";

(() => {
  const COLORS = ["#e8590c", "#1c7ed6", "#2f9e44", "#ae3ec9", "#f08c00", "#0c8599", "#c2255c"];
  const WATER = "#d0ebff";
  const TARGET = "#b2f2bb";
  const CURRENT = "#fcc419";

  const model = {
    world: null, boats: {}, tracks: {}, trackPoints: 4000, rewards: [], phase: null, frame: 0, teacher: null,
    progress: null, steering: { status: null, text: "" },
  };
  const keys = { named: {}, captured: [], intervalMs: 50, held: [], timer: null, queue: [], busy: false };
  const status = {
    connected: false, messages: 0, world: false, course_drawn: false, draws: 0, boats: {}, phase: null,
    rewards: 0, frame: 0, keys_sent: 0, keys_acked: 0, keys_published: 0, last_key: null,
    steering: "", started: false, steered: null, progress: [], released: false, teacher_rounds: 0,
    teacher_rounds_left: null,
  };
  const courseCanvas = document.getElementById("course");
  const rewardCanvas = document.getElementById("reward");
  let view = null; // map metres -> canvas pixels
  let dirty = true;

  // --- data --------------------------------------------------------------------------------------

  function apply(message) {
    if (message.reset) {
      model.tracks = {};
      model.rewards = [];
      keys.named = message.keys.named;
      keys.captured = message.keys.captured;
      keys.intervalMs = message.keys.repeat_interval_ms;
      model.trackPoints = message.track_points;
    }
    if (message.world) model.world = message.world;
    model.phase = message.phase;
    model.frame = message.frame;
    model.teacher = message.teacher;
    model.boats = message.boats;
    model.progress = message.progress;
    model.steering = message.steering;
    for (const [name, boat] of Object.entries(message.boats)) {
      const track = model.tracks[name] || (model.tracks[name] = []);
      track.push(...boat.track);
      if (track.length > model.trackPoints) track.splice(0, track.length - model.trackPoints);
    }
    model.rewards.push(...message.rewards.rows);
    status.keys_published = message.keys.sent;
    status.last_key = message.keys.last;
    status.messages += 1;
    updateStatus();
    dirty = true;
  }

  function connect() {
    const source = new EventSource("/events");
    source.onopen = () => { status.connected = true; showConnection(); };
    source.onerror = () => { status.connected = false; showConnection(); }; // EventSource reconnects itself
    source.onmessage = (event) => apply(JSON.parse(event.data));
  }

  // --- keys --------------------------------------------------------------------------------------

  function sendable(key) {
    return key.length === 1 || Object.prototype.hasOwnProperty.call(keys.named, key);
  }

  // Keys go one request at a time, in order; a repeat while one is still waiting adds nothing.
  function send(key, repeat) {
    if (repeat && (keys.busy || keys.queue.length)) return;
    keys.queue.push(key);
    pump();
  }

  function pump() {
    if (keys.busy || !keys.queue.length) return;
    keys.busy = true;
    const key = keys.queue.shift();
    status.keys_sent += 1;
    fetch("/key", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ key }) })
      .then((response) => { if (response.ok) status.keys_acked += 1; })
      .catch(() => {})
      .finally(() => { keys.busy = false; pump(); });
  }

  function repeatHeld() {
    clearInterval(keys.timer);
    keys.timer = null;
    if (!keys.held.length) return;
    keys.timer = setInterval(() => {
      if (keys.held.length) send(keys.held[keys.held.length - 1], true);
    }, keys.intervalMs);
  }

  function showHeld() {
    for (const element of document.querySelectorAll("#keys kbd")) element.classList.remove("held");
    for (const key of keys.held) {
      const element = document.getElementById("key-" + (key === " " ? "Space" : key));
      if (element) element.classList.add("held");
    }
  }

  function onKeyDown(event) {
    if (event.ctrlKey || event.altKey || event.metaKey || !sendable(event.key)) return;
    if (keys.captured.includes(event.key)) event.preventDefault();
    if (event.repeat) return; // the browser's own repeats: this page repeats at its own interval
    keys.held = keys.held.filter((k) => k !== event.key);
    keys.held.push(event.key);
    send(event.key, false);
    repeatHeld();
    showHeld();
  }

  function onKeyUp(event) {
    const wasLast = keys.held[keys.held.length - 1] === event.key;
    keys.held = keys.held.filter((k) => k !== event.key);
    if (wasLast && keys.held.length) send(keys.held[keys.held.length - 1], false); // the key still held resumes
    repeatHeld();
    showHeld();
  }

  // The boat the keys steer: a robot teleop_node says is selected, else the teacher's own.
  function steered() {
    const status = model.steering.status;
    return status && status.selected ? status.selected : model.teacher;
  }

  // The selection key of a boat (its place in teleop_node's takeover_boats), "t" for the teacher's own.
  function selectionKey(name) {
    if (name === model.teacher) return "t";
    const status = model.steering.status;
    const index = status ? status.robots.indexOf(name) : -1;
    return index < 0 ? null : String(index + 1);
  }

  function releaseAll() {
    keys.held = [];
    repeatHeld();
    showHeld();
  }

  // --- drawing -----------------------------------------------------------------------------------

  function fitCanvas(canvas) {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    return [width, height];
  }

  function makeView(boundary, width, height) {
    const xs = boundary.map((p) => p[0]);
    const ys = boundary.map((p) => p[1]);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    const margin = 0.04 * Math.max(x1 - x0, y1 - y0);
    const scale = Math.min(width / (x1 - x0 + 2 * margin), height / (y1 - y0 + 2 * margin));
    const cx = (x0 + x1) / 2;
    const cy = (y0 + y1) / 2;
    return { scale, px: (x) => width / 2 + (x - cx) * scale, py: (y) => height / 2 - (y - cy) * scale };
  }

  function polygon(ctx, points) {
    ctx.beginPath();
    points.forEach(([x, y], i) => (i ? ctx.lineTo(view.px(x), view.py(y)) : ctx.moveTo(view.px(x), view.py(y))));
    ctx.closePath();
  }

  function colorOf(name) {
    const index = model.world ? model.world.boats.indexOf(name) : -1;
    return COLORS[(index < 0 ? 0 : index) % COLORS.length];
  }

  function drawCourse(ctx, world) {
    polygon(ctx, world.boundary);
    ctx.fillStyle = WATER;
    ctx.fill();
    ctx.lineWidth = 2;
    ctx.strokeStyle = "#1864ab";
    ctx.stroke();
    const teacher = model.boats[model.teacher];
    world.targets.forEach((target, index) => {
      polygon(ctx, target.polygon);
      ctx.fillStyle = teacher && teacher.target === index ? CURRENT : TARGET;
      ctx.fill();
      ctx.strokeStyle = "#2b8a3e";
      ctx.stroke();
      const cx = target.polygon.reduce((s, p) => s + p[0], 0) / target.polygon.length;
      const cy = target.polygon.reduce((s, p) => s + p[1], 0) / target.polygon.length;
      ctx.fillStyle = "#212529";
      ctx.textAlign = "center";
      ctx.fillText(target.name, view.px(cx), view.py(cy));
    });
    status.course_drawn = true;
  }

  function drawWind(ctx, world) {
    if (world.wind_from_deg === null || world.wind_from_deg === undefined) return;
    const to = ((world.wind_from_deg + 180) * Math.PI) / 180;
    const [x, y, r] = [40, 40, 22];
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(-to);
    ctx.strokeStyle = ctx.fillStyle = "#495057";
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(-r, 0);
    ctx.lineTo(r - 8, 0);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(r, 0);
    ctx.lineTo(r - 10, -6);
    ctx.lineTo(r - 10, 6);
    ctx.fill();
    ctx.restore();
    ctx.fillText(`wind ${world.wind_speed_mps} m/s`, x, y + r + 14);
  }

  function drawTrack(ctx, name) {
    ctx.beginPath();
    let open = false;
    for (const point of model.tracks[name] || []) {
      if (point === null) { open = false; continue; }
      const [x, y] = [view.px(point[0]), view.py(point[1])];
      if (open) ctx.lineTo(x, y); else ctx.moveTo(x, y);
      open = true;
    }
    ctx.strokeStyle = colorOf(name);
    ctx.globalAlpha = 0.55;
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.globalAlpha = 1;
  }

  function drawBoat(ctx, name, boat) {
    if (boat.x === null) return;
    const size = Math.max(8, 3 * view.scale);
    ctx.save();
    ctx.translate(view.px(boat.x), view.py(boat.y));
    ctx.rotate(-boat.yaw);
    ctx.beginPath();
    ctx.moveTo(size, 0);
    ctx.lineTo(-0.6 * size, 0.45 * size);
    ctx.lineTo(-0.6 * size, -0.45 * size);
    ctx.closePath();
    ctx.fillStyle = colorOf(name);
    ctx.fill();
    ctx.lineWidth = name === steered() ? 3 : 1;
    ctx.strokeStyle = "#212529";
    ctx.stroke();
    ctx.restore();
  }

  function drawScene() {
    const [width, height] = fitCanvas(courseCanvas);
    const ctx = courseCanvas.getContext("2d");
    ctx.clearRect(0, 0, width, height);
    ctx.font = `${Math.round(12 * (window.devicePixelRatio || 1))}px system-ui, sans-serif`;
    const world = model.world;
    if (!world) {
      ctx.fillStyle = "#495057";
      ctx.fillText("waiting for the world description", 20, 30);
      return;
    }
    view = makeView(world.boundary, width, height);
    drawCourse(ctx, world);
    drawWind(ctx, world);
    for (const name of Object.keys(model.boats)) drawTrack(ctx, name);
    for (const [name, boat] of Object.entries(model.boats)) drawBoat(ctx, name, boat);
  }

  function drawRewards() {
    const [width, height] = fitCanvas(rewardCanvas);
    const ctx = rewardCanvas.getContext("2d");
    ctx.clearRect(0, 0, width, height);
    ctx.font = `${Math.round(11 * (window.devicePixelRatio || 1))}px system-ui, sans-serif`;
    ctx.fillStyle = "#495057";
    const rows = model.rewards;
    if (!rows.length) {
      ctx.fillText("no complete measurement window yet", 10, 20);
      return;
    }
    const steps = rows.map((r) => r[0]);
    const totals = rows.map((r) => r[1]);
    const [s0, s1] = [Math.min(...steps), Math.max(...steps)];
    let [v0, v1] = [Math.min(...totals), Math.max(...totals)];
    if (v0 === v1) [v0, v1] = [v0 - 1, v1 + 1];
    const [left, right, top, bottom] = [70, width - 10, 10, height - 24];
    const px = (s) => (s1 === s0 ? (left + right) / 2 : left + ((s - s0) / (s1 - s0)) * (right - left));
    const py = (v) => bottom - ((v - v0) / (v1 - v0)) * (bottom - top);
    ctx.strokeStyle = "#adb5bd";
    ctx.strokeRect(left, top, right - left, bottom - top);
    ctx.textAlign = "right";
    ctx.fillText(v1.toFixed(0), left - 4, top + 10);
    ctx.fillText(v0.toFixed(0), left - 4, bottom);
    ctx.textAlign = "left";
    ctx.fillText(`step ${s0.toFixed(0)}`, left, height - 6);
    ctx.textAlign = "right";
    ctx.fillText(`step ${s1.toFixed(0)}: ${totals[totals.length - 1].toFixed(0)}`, right, height - 6);
    ctx.beginPath();
    rows.forEach(([s, v], i) => (i ? ctx.lineTo(px(s), py(v)) : ctx.moveTo(px(s), py(v))));
    ctx.strokeStyle = "#1c7ed6";
    ctx.lineWidth = 2;
    ctx.stroke();
  }

  // --- text --------------------------------------------------------------------------------------

  function showConnection() {
    const element = document.getElementById("connection");
    element.textContent = status.connected ? "live" : "not connected";
    element.className = status.connected ? "on" : "off";
  }

  function cell(text) {
    const td = document.createElement("td");
    td.textContent = text;
    return td;
  }

  function showSteering() {
    const element = document.getElementById("steering");
    const status = model.steering.status;
    element.textContent = model.steering.text;
    element.className = !status || !status.started ? "waiting" : status.selected ? "takeover" : "";
  }

  function showProgress() {
    const lines = model.progress ? model.progress.lines : [];
    document.getElementById("progress-lines").replaceChildren(...lines.map((line) => {
      const p = document.createElement("p");
      p.textContent = line;
      return p;
    }));
  }

  // The boats' table: a row per boat, made when the boats change and updated in place (a click or a test's
  // element stays valid across updates).
  const table = { names: "", rows: {} };

  function boatRow(name) {
    const tr = document.createElement("tr");
    const first = cell("");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = colorOf(name);
    first.append(swatch, document.createTextNode(name));
    tr.append(first);
    for (let i = 0; i < 7; i += 1) tr.append(cell(""));
    return tr;
  }

  function setText(element, text) {
    const value = String(text);
    if (element.textContent !== value) element.textContent = value;
  }

  function showBoat(tr, name, boat) {
    const key = selectionKey(name);
    tr.classList.toggle("selectable", key !== null);
    tr.classList.toggle("steered", name === steered());
    if (key === null) delete tr.dataset.key; else tr.dataset.key = key;
    tr.cells[0].title = key === null ? "" : `steer ${name} (key ${key})`;
    const heading = boat.yaw === null ? "-" : `${((boat.yaw * 180) / Math.PI).toFixed(0)}\u00b0`;
    const values = [key === null ? "-" : key, boat.target_name || "-", heading, boat.speed.toFixed(1), boat.rounds,
      boat.clean_rounds, boat.contacts];
    values.forEach((value, i) => setText(tr.cells[i + 1], value));
  }

  function showBoats() {
    const names = Object.keys(model.boats);
    if (names.join("\n") !== table.names) {
      table.names = names.join("\n");
      table.rows = Object.fromEntries(names.map((name) => [name, boatRow(name)]));
      document.getElementById("boats").replaceChildren(...Object.values(table.rows));
    }
    for (const [name, boat] of Object.entries(model.boats)) showBoat(table.rows[name], name, boat);
  }

  function showText() {
    showSteering();
    showProgress();
    const phase = document.getElementById("phase");
    phase.textContent = model.phase || "?";
    phase.className = model.phase || "";
    document.getElementById("frame").textContent = model.frame.toLocaleString("en");
    const teacher = model.boats[model.teacher];
    document.getElementById("target").textContent = teacher ? `teacher's target: ${teacher.target_name}` : "";
    document.getElementById("keys-sent").textContent = status.keys_published;
    document.getElementById("last-key").textContent = status.last_key || "-";
    showBoats();
  }

  function updateStatus() {
    status.world = model.world !== null;
    status.phase = model.phase;
    status.frame = model.frame;
    status.rewards = model.rewards.length;
    status.steering = model.steering.text;
    status.started = Boolean(model.steering.status && model.steering.status.started);
    status.steered = steered();
    if (model.progress) {
      status.progress = model.progress.lines;
      status.released = model.progress.released;
      status.teacher_rounds = model.progress.teacher_rounds;
      status.teacher_rounds_left = model.progress.teacher_rounds_left;
    }
    status.boats = {};
    for (const [name, boat] of Object.entries(model.boats)) {
      status.boats[name] = {
        x: boat.x, y: boat.y, yaw: boat.yaw, target: boat.target_name, track_points: (model.tracks[name] || []).length,
        rounds: boat.rounds, clean_rounds: boat.clean_rounds,
      };
    }
    document.getElementById("status").textContent = JSON.stringify(status);
  }

  function frame() {
    if (dirty) {
      dirty = false;
      drawScene();
      drawRewards();
      showText();
      status.draws += 1;
      updateStatus();
    }
    window.requestAnimationFrame(frame);
  }

  // The canvas colour at a map point (for tests and tools): [r, g, b, a], or null before a course is drawn.
  function pixelAt(x, y) {
    if (!view) return null;
    const data = courseCanvas.getContext("2d").getImageData(Math.round(view.px(x)), Math.round(view.py(y)), 1, 1);
    return Array.from(data.data);
  }

  // One listener on the table for every row, whichever boats come: a press on a boat's name selects it.
  document.getElementById("boats").addEventListener("mousedown", (event) => {
    const row = event.target.closest("tr.selectable");
    if (row && event.target.closest("td") === row.firstElementChild) send(row.dataset.key, false);
  });
  window.addEventListener("keydown", onKeyDown);
  window.addEventListener("keyup", onKeyUp);
  window.addEventListener("blur", releaseAll);
  document.addEventListener("visibilitychange", () => { if (document.hidden) releaseAll(); });
  window.addEventListener("resize", () => { dirty = true; });
  window.sailConsole = { status, model, pixelAt };
  connect();
  window.requestAnimationFrame(frame);
})();

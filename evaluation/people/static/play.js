// airsar play: the page. It draws what the server sends and sends the person's moves; the
// server checks every move and keeps the score, so nothing here is trusted.
"use strict";

const COLOURS = {
  wall: "#3c3c3c", free: "#f5f5f5", edge: "#b4b4b4", candidate: "#f0c828",
  target: "#1eaa3c", drone: "#1e5adc", responder: "#f07814", heat: "220, 40, 40",
  hazard: "#8b1a1a", view: "rgba(30, 90, 220, 0.16)",
  you: "#111111", reach: "rgba(30, 90, 220, 0.35)",
};
const ROOM_TINTS = ["#e8f0fb", "#fbeee4", "#eaf6e6", "#f6e9f5", "#fdf7dd", "#e6f5f4",
  "#f1ece4", "#ebe9f7"];
const KEYS = {
  ArrowUp: "N", w: "N", W: "N", ArrowRight: "E", d: "E", D: "E", ArrowDown: "S", s: "S",
  S: "S", ArrowLeft: "W", a: "W", A: "W", " ": "stay", x: "stay", X: "stay",
  q: "NW", Q: "NW", e: "NE", E: "NE", z: "SW", Z: "SW", c: "SE", C: "SE",
};

const page = {
  socket: null, map: null, state: null, cell: 0, waiting: false, deadline: 0, clock: null,
};
const $ = (id) => document.getElementById(id);
window.airsarPage = page;  // what the page holds, for a look from the browser's console

function say(text, isError = true) {
  const box = $("message");
  box.textContent = text || "";
  box.style.color = isError ? "#b00020" : "#1e3a5f";
}

function send(message) {
  if (page.socket && page.socket.readyState === WebSocket.OPEN) {
    page.socket.send(JSON.stringify(message));
  }
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws`);
  page.socket = socket;
  socket.addEventListener("message", (event) => receive(JSON.parse(event.data)));
  socket.addEventListener("close", () => {
    stopClock();
    $("role-line").textContent = "Disconnected from the server: reload the page to go on.";
  });
}

function receive(msg) {
  switch (msg.type) {
    case "welcome": return welcome(msg);
    case "map": return newMap(msg);
    case "state": return newState(msg);
    case "timeout": return say("Time ran out: you stayed where you were.", false);
    case "refused": page.waiting = false; return say(msg.reason);
    case "error": page.waiting = false; showOver(msg.reason); return say(msg.reason);
    case "over": return over(msg);
    default: return undefined;
  }
}

function welcome(msg) {
  const others = (msg.drones || 1) - 1;
  const who = msg.role === "drone"
    ? (others > 0
      ? `You fly drone 0: find the survivor. ${others} more ` +
        `${others > 1 ? "drones search" : "drone searches"} with you; you see what the ` +
        "drones see."
      : "You fly the drone: find the survivor. You see only what the drone sees.")
    : "You are a responder: walk to the target you believe in; " +
      ((msg.drones || 1) > 1 ? `${msg.drones} drones search with you.`
        : "the drone searches with you.");
  $("role-line").textContent = `${who} Scenario ${msg.scenario}` +
    (msg.condition ? `, condition ${msg.condition}.` : ".");
  const input = $("participant");
  if (msg.participant) input.value = msg.participant;
  input.disabled = msg.participant_fixed;
}

function helpText(map) {
  const keys = map.grid ? "Arrow keys or W A S D move one cell" +
    (map.actions.includes("NE") ? " (Q E Z C diagonally)" : "") + ", space (or X) stays; or " +
    "click a neighbouring cell." : "Click a neighbouring node to move there, space (or X) " +
    "stays.";
  return `${keys} One move per step; if the time runs out you stay where you are.`;
}

function startEpisode() {
  const participant = $("participant").value.trim();
  send(participant ? { type: "start", participant } : { type: "start" });
}

function newMap(msg) {
  page.map = msg;
  $("start-panel").hidden = true;
  $("over-panel").hidden = true;
  $("quit").hidden = false;
  $("max-steps").textContent = msg.max_steps;
  $("help").textContent = helpText(msg);
  const canvas = $("map");
  const room = Math.min(window.innerWidth - 420, 720);
  const side = Math.max(room, 320);
  if (msg.grid) {
    page.cell = Math.max(6, Math.min(72, Math.floor(side / Math.max(msg.rows, msg.cols))));
    canvas.width = page.cell * msg.cols;
    canvas.height = page.cell * msg.rows;
  } else {
    canvas.width = side;
    canvas.height = side;
  }
  legend();
  canvas.focus();
  say("");
}

function legend() {
  const fleet = (page.map.drones || 1) > 1;
  const you = page.map.role === "drone"
    ? (fleet ? "drone 0 (you) and " + (page.map.drones > 2
      ? `drones 1-${page.map.drones - 1}` : "drone 1") : "drone_0 (you)")
    : fleet ? `drones 0-${page.map.drones - 1}` : "drone_0";
  const items = [
    [COLOURS.drone, you, true], [COLOURS.responder, page.map.role === "drone"
      ? `responders (where the ${fleet ? "drones see" : "drone sees"} them)` : "responders",
      true],
    [COLOURS.candidate, "candidate targets", false],
  ];
  if (page.map.role === "drone") {
    items.push([COLOURS.responder + "66", "where a responder was last seen", true]);
    items.push([COLOURS.target, "the survivor, once seen", false]);
  } else {
    items.push([COLOURS.you, "you (responder_0)", false]);
    items.push([COLOURS.target, "the target you believe in", false]);
  }
  if (page.map.drone_intent) {
    items.push([`rgba(${COLOURS.heat}, 0.6)`, fleet
      ? "the drones' belief: where they think the survivor is"
      : "the drone's belief: where it thinks the survivor is", true]);
    items.push([COLOURS.drone, fleet ? "each drone's next move (arrows)"
      : "the drone's next move (arrow)", false]);
  }
  if (page.map.view) {
    items.push([COLOURS.view, "what the drone's sensor covers now", true]);
  }
  if (page.map.hazards) {
    items.push([COLOURS.hazard, "a hazard the drone marked (or someone stepped into)", true]);
  }
  items.push([COLOURS.wall, "wall", true]);
  const list = $("legend");
  list.replaceChildren(...items.map(([colour, label, filled]) => {
    const li = document.createElement("li");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style[filled ? "background" : "border"] = filled ? colour : `3px solid ${colour}`;
    li.append(swatch, document.createTextNode(label));
    return li;
  }));
}

function newState(msg) {
  page.state = msg;
  page.waiting = false;
  $("step").textContent = msg.step;
  if (msg.harm && msg.harm[msg.you] > (page.harm || 0)) {
    say(`You stepped into a hazard (${msg.harm[msg.you]} so far).`);
  }
  page.harm = msg.harm ? msg.harm[msg.you] || 0 : 0;
  $("trial").textContent = msg.trial;
  startClock(msg.time_limit_s);
  draw();
}

function over(msg) {
  stopClock();
  if (msg.agents) {  // where everybody ended up; no moves left
    $("step").textContent = msg.steps;
    page.state = msg;
    draw();
  }
  page.state = null;
  const text = msg.outcome === "found"
    ? `The drone found the survivor in ${msg.steps} steps.`
    : msg.outcome === "step limit" ? `Out of steps (${msg.steps}): the survivor was not found.`
      : "You left the episode; it is kept as abandoned.";
  showOver(text);
  say(msg.episode ? `Stored as ${msg.episode}.` : "", false);
}

function showOver(text) {
  $("outcome").textContent = text;
  $("over-panel").hidden = false;
  $("quit").hidden = true;
}

function startClock(limit) {
  stopClock();
  page.deadline = performance.now() + limit * 1000;
  const tick = () => {
    const left = Math.max(0, (page.deadline - performance.now()) / 1000);
    $("time-left").textContent = left.toFixed(0);
  };
  tick();
  page.clock = setInterval(tick, 250);
}

function stopClock() {
  if (page.clock) clearInterval(page.clock);
  page.clock = null;
  $("time-left").textContent = "-";
}

// -- geometry ------------------------------------------------------------------------------
function centre(i) {
  const m = page.map;
  if (m.grid) {
    const [r, c] = m.cells[i];
    return [(c + 0.5) * page.cell, (r + 0.5) * page.cell];
  }
  const canvas = $("map");
  const [y, x] = m.points[i];
  return [12 + x * (canvas.width - 24), 12 + y * (canvas.height - 24)];
}

function nodeAt(x, y) {
  const m = page.map;
  if (m.grid) {
    const r = Math.floor(y / page.cell), c = Math.floor(x / page.cell);
    const i = m.cells.findIndex(([cr, cc]) => cr === r && cc === c);
    return i < 0 ? null : i;
  }
  let best = null, bestD = 14 * 14;
  m.points.forEach((_, i) => {
    const [cx, cy] = centre(i);
    const d = (cx - x) ** 2 + (cy - y) ** 2;
    if (d < bestD) { best = i; bestD = d; }
  });
  return best;
}

// -- drawing -------------------------------------------------------------------------------
function draw() {
  const m = page.map, st = page.state;
  if (!m) return;
  const canvas = $("map"), g = canvas.getContext("2d");
  const size = m.grid ? page.cell : 14;
  g.fillStyle = m.grid ? COLOURS.wall : "#ffffff";
  g.fillRect(0, 0, canvas.width, canvas.height);
  if (m.grid) {
    m.cells.forEach(([r, c], i) => {
      g.fillStyle = m.rooms[i] >= 0 ? ROOM_TINTS[m.rooms[i] % ROOM_TINTS.length] : COLOURS.free;
      g.fillRect(c * size, r * size, size, size);
    });
  } else {
    g.strokeStyle = COLOURS.edge;
    g.lineWidth = 1;
    for (const [i, j] of m.edges) {
      const [x0, y0] = centre(i), [x1, y1] = centre(j);
      g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
    }
    m.points.forEach((_, i) => disc(g, centre(i), 4, COLOURS.free, "#999"));
  }
  if (!st) return;
  for (const node of st.view || []) box(g, node, size, COLOURS.view, null);
  const peak = st.belief ? Math.max(...st.belief, 1e-9) : 0;
  m.candidates.forEach((i, k) => {
    if (st.belief && st.belief[k] > 0) box(g, i, size, `rgba(${COLOURS.heat}, ${0.75 *
      st.belief[k] / peak})`, null);
    box(g, i, size, null, COLOURS.candidate, 3);
    if (st.belief && size >= 24) {
      label(g, centre(i), `${Math.round(100 * st.belief[k])}%`, size * 0.8, "#222");
    }
  });
  if (st.target !== null && st.target !== undefined) {
    box(g, st.target, size, null, COLOURS.target, 4);
  }
  for (const node of st.hazards || []) cross(g, centre(node), size, COLOURS.hazard);
  for (const node of Object.values(st.moves)) {
    if (node !== st.node) disc(g, centre(node), size * 0.12 + 1, COLOURS.reach, null);
  }
  if (st.last_seen) {
    for (const [agent, seen] of Object.entries(st.last_seen)) {
      if (st.agents[agent] === null) {
        disc(g, centre(seen.node), size * 0.3, COLOURS.responder + "66", null);
        label(g, centre(seen.node), `${agent.split("_")[1]}@${seen.step}`, size * 0.6, "#555");
      }
    }
  }
  const isDrone = (agent) => agent.startsWith("drone_");
  const next = st.drones_next || (st.drone_next === undefined ? {} : {drone_0: st.drone_next});
  for (const [drone, node] of Object.entries(next)) {
    if (node !== null && node !== st.agents[drone]) {
      arrow(g, centre(st.agents[drone]), centre(node), COLOURS.drone, size);
    }
  }
  for (const [agent, node] of Object.entries(st.agents)) {
    if (node === null || isDrone(agent)) continue;
    const you = agent === st.you;
    disc(g, centre(node), size * 0.36, COLOURS.responder, you ? COLOURS.you : null,
      you ? Math.max(2, size * 0.12) : 0);
    label(g, centre(node), agent.split("_")[1], size, "#fff");
  }
  const drones = Object.keys(st.agents).filter(isDrone);
  for (const agent of drones) {  // each drone beside whoever it meets
    const drone = st.agents[agent];
    const shared = Object.entries(st.agents).some(([a, n]) => a !== agent && n === drone);
    let [x, y] = centre(drone);
    if (shared) {
      const k = Number(agent.split("_")[1]);
      x -= size * 0.25 * (k % 2 ? -1 : 1);
      y -= size * 0.25;
    }
    disc(g, [x, y], size * (shared ? 0.2 : 0.3), COLOURS.drone,
      st.you === agent ? COLOURS.you : "#ffffff",
      st.you === agent ? Math.max(2, size * 0.12) : (shared ? 2 : 0));
    if (drones.length > 1) label(g, [x, y], agent.split("_")[1], size * 0.7, "#fff");
  }
}

function box(g, i, size, fill, stroke, width = 2) {
  const [x, y] = centre(i);
  const half = page.map.grid ? size / 2 : 7;
  if (fill) { g.fillStyle = fill; g.fillRect(x - half, y - half, 2 * half, 2 * half); }
  if (stroke) {
    g.strokeStyle = stroke;
    g.lineWidth = Math.min(width, Math.max(1, size / 5));
    const inset = g.lineWidth / 2;
    g.strokeRect(x - half + inset, y - half + inset, 2 * half - 2 * inset, 2 * half - 2 * inset);
  }
}

function cross(g, [x, y], size, colour) {
  const half = (page.map.grid ? size : 14) * 0.35;
  g.strokeStyle = colour;
  g.lineWidth = Math.max(2, size / 7);
  g.beginPath();
  g.moveTo(x - half, y - half); g.lineTo(x + half, y + half);
  g.moveTo(x + half, y - half); g.lineTo(x - half, y + half);
  g.stroke();
}

function disc(g, [x, y], radius, fill, stroke, width = 1) {
  g.beginPath();
  g.arc(x, y, Math.max(radius, 2), 0, 2 * Math.PI);
  if (fill) { g.fillStyle = fill; g.fill(); }
  if (stroke && width > 0) { g.strokeStyle = stroke; g.lineWidth = width; g.stroke(); }
}

function label(g, [x, y], text, size, colour) {
  if (size < 12) return;
  g.fillStyle = colour;
  g.font = `bold ${Math.floor(size * 0.45)}px system-ui, sans-serif`;
  g.textAlign = "center";
  g.textBaseline = "middle";
  g.fillText(text, x, y);
}

function arrow(g, [x0, y0], [x1, y1], colour, size) {
  const angle = Math.atan2(y1 - y0, x1 - x0), head = Math.max(4, size * 0.3);
  g.strokeStyle = colour;
  g.fillStyle = colour;
  g.lineWidth = Math.max(2, size / 8);
  g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
  g.beginPath();
  g.moveTo(x1, y1);
  g.lineTo(x1 - head * Math.cos(angle - 0.5), y1 - head * Math.sin(angle - 0.5));
  g.lineTo(x1 - head * Math.cos(angle + 0.5), y1 - head * Math.sin(angle + 0.5));
  g.closePath(); g.fill();
}

// -- input ---------------------------------------------------------------------------------
function move(spec) {
  if (!page.state || page.waiting) return;
  page.waiting = true;
  say("");
  send({ type: "move", step: page.state.step, ...spec });
}

document.addEventListener("keydown", (event) => {
  if (event.target && event.target.tagName === "INPUT") {
    if (event.key === "Enter") startEpisode();
    return;
  }
  const action = KEYS[event.key];
  if (!action || !page.state) return;
  event.preventDefault();
  if (!page.map.actions.includes(action)) {
    say(`${action} is not a move on this map (moves: ${page.map.actions.join(", ")}).`);
    return;
  }
  move({ action });
});

window.addEventListener("DOMContentLoaded", () => {
  $("start").addEventListener("click", startEpisode);
  $("next").addEventListener("click", startEpisode);
  $("quit").addEventListener("click", () => send({ type: "quit" }));
  $("map").addEventListener("click", (event) => {
    if (!page.state) return;
    const rect = event.target.getBoundingClientRect();
    const node = nodeAt(event.clientX - rect.left, event.clientY - rect.top);
    if (node === null) { say("That is a wall: click a free cell next to you."); return; }
    move({ node });
  });
  connect();
});

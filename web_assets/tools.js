// The drawing tools on the map canvas (Obstacle, Group, Erase; the Select tool is select.js), the
// tool picker with its hint, and the scenario's fields (name, size, agents, horizon, Clear).
//
// The page hands in what the tools need (mountTools); every change to the scenario ends in
// edited(), which makes it one undo step.

import {centre, corner, fromEvent, rect} from "./canvas.js";

const $ = (id) => document.getElementById(id);

const HINTS = {
  obstacle: "Drag to draw an obstacle (a click fills one block). Right-click deletes.",
  group: "Click a start, then a goal (snapped to block centres). Esc cancels.",
  erase: "Click an obstacle, start or goal to delete it.",
  select: "Drag an obstacle to move it, its edge or corner to resize it, a start or goal to move it. Delete removes the picked obstacle.",
};

let page;  // {state, canvas, draw, edited, fit (refit the canvas to the panel)}

export function mountTools(hooks) {
  page = hooks;
  const {state, canvas, draw, edited} = page;
  canvas.addEventListener("contextmenu", (event) => event.preventDefault());
  canvas.addEventListener("mousedown", down);
  canvas.addEventListener("mousemove", (event) => {
    const p = fromEvent(event);
    const {width, height} = state.scenario;
    const inside = p[0] >= 0 && p[0] <= width && p[1] >= 0 && p[1] <= height;
    $("cursor").textContent = inside ? `x ${p[0].toFixed(2)}, y ${p[1].toFixed(2)} · block (${Math.min(Math.floor(p[0]), width - 1)}, ${Math.min(Math.floor(p[1]), height - 1)})` : "";
  });
  canvas.addEventListener("mouseleave", () => { $("cursor").textContent = ""; });
  window.addEventListener("mousemove", (event) => {
    if (!state.drag) return;
    state.drag.to = corner(fromEvent(event));
    draw();
  });
  window.addEventListener("mouseup", up);

  for (const radio of document.querySelectorAll("input[name=tool]")) {
    radio.addEventListener("change", () => {
      state.tool = radio.value;
      state.pendingStart = null;
      state.selected = null;
      canvas.dataset.tool = radio.value;
      $("tool-hint").textContent = HINTS[radio.value];
      draw();
    });
  }

  $("map-name").addEventListener("change", (e) => { state.scenario.name = e.target.value; edited(); });
  bindNumber("map-width", (v) => { state.scenario.width = Math.round(v); });
  bindNumber("map-height", (v) => { state.scenario.height = Math.round(v); });
  bindNumber("max-agents", (v) => { state.scenario.max_agents = Math.round(v); });
  bindNumber("horizon", (v) => { state.scenario.horizon = Math.round(v); });
  bindNumber("agent-radius", (v) => { state.scenario.agent.radius = v; });
  bindNumber("agent-vmax", (v) => { state.scenario.agent.v_max = v; });
  $("clear").addEventListener("click", () => {
    Object.assign(state.scenario, {obstacles: [], groups: []});
    state.pendingStart = null;
    edited();
  });
}

// The fields show the scenario's values (after an edit, a load, an undo).
export function syncInputs() {
  const s = page.state.scenario;
  $("map-name").value = s.name;
  $("map-width").value = s.width;
  $("map-height").value = s.height;
  $("max-agents").value = s.max_agents;
  $("horizon").value = s.horizon;
  $("sim-steps").placeholder = `${s.horizon} (horizon)`;
  $("agent-radius").value = s.agent.radius;
  $("agent-vmax").value = s.agent.v_max;
}

// A number field applies its value when it is a number; either way the fields show the scenario.
function bindNumber(id, apply) {
  $(id).addEventListener("change", (event) => {
    const v = Number(event.target.value);
    if (event.target.value !== "" && Number.isFinite(v)) apply(v);
    syncInputs();
    page.fit();
    page.edited();
  });
}

// Delete what is under p: a group whose start or goal it is near first (they sit on top), else
// the topmost obstacle holding it. Returns whether anything was deleted.
function deleteAt(p) {
  const s = page.state.scenario;
  for (let k = s.groups.length - 1; k >= 0; k--) {
    const g = s.groups[k];
    if ([g.start, g.goal].some((q) => Math.hypot(q[0] - p[0], q[1] - p[1]) < 0.45)) {
      s.groups.splice(k, 1);
      return true;
    }
  }
  for (let k = s.obstacles.length - 1; k >= 0; k--) {
    const [x0, y0, x1, y1] = s.obstacles[k];
    if (x0 <= p[0] && p[0] <= x1 && y0 <= p[1] && p[1] <= y1) {
      s.obstacles.splice(k, 1);
      return true;
    }
  }
  return false;
}

function down(event) {
  const {state, draw, edited} = page;
  const p = fromEvent(event);
  if (event.button === 2 || state.tool === "erase") {
    state.pendingStart = null;
    if (deleteAt(p)) edited(); else draw();
    return;
  }
  if (event.button !== 0) return;
  if (state.tool === "obstacle") {
    state.drag = {from: corner(p), to: corner(p), raw: p};
  } else if (state.tool === "group") {
    if (!state.pendingStart) {
      state.pendingStart = centre(p);
      draw();
    } else {
      state.scenario.groups.push({start: state.pendingStart, goal: centre(p)});
      state.pendingStart = null;
      edited();
    }
  }
}

// The end of an Obstacle drag: the rectangle between its corners, or the block under a click.
function up() {
  const {state, draw, edited} = page;
  const drag = state.drag;
  if (!drag) return;
  state.drag = null;
  let [x0, y0, x1, y1] = rect(drag.from, drag.to);
  if (x0 === x1 || y0 === y1) {
    const moved = drag.from[0] !== drag.to[0] || drag.from[1] !== drag.to[1];
    if (moved) { draw(); return; }  // a line, not a rectangle
    [x0, y0] = centre(drag.raw).map((v) => v - 0.5);  // a click fills the block under it
    [x1, y1] = [x0 + 1, y0 + 1];
  }
  state.scenario.obstacles.push([x0, y0, x1, y1]);
  edited();
}

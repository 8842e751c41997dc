// The map editor and playback page (DESIGN §11): draw a scenario on the block grid, upload it,
// see the learned rule as arrows per block, simulate it server-side and play the trajectory.
//
// One mutable `state`; every handler changes it, then re-renders the panels and calls draw()
// (canvas.js), which paints all of it. This module owns the state, the side panels, the edit
// history and the files, and wires the parts: tools.js (drawing), service.js (upload, rules,
// simulate), player.js (playback), runs.js, library.js, view.js, select.js, record.js.

import {GROUP_COLOURS, HEADING_COLOURS, HEADING_NAMES, PAD, agentsAt, draw, fitView as fit, mount} from "./canvas.js";
import {request, takeTokenFromAddress} from "./api.js";
import {History} from "./history.js";
import {mountLibrary} from "./library.js";
import {PhaseRules} from "./phase.js";
import {mountPlayer, pause, play, playRun, renderPlayer} from "./player.js";
import {mountRecorder} from "./record.js";
import {clearRuns, mountRuns} from "./runs.js";
import {dumps, emptyScenario, fromFileData, locate, toFileData} from "./scenario.js";
import {mountSelect} from "./select.js";
import {loadModels, loadRules, mountService, renderRulesInfo, showUploaded} from "./service.js";
import {mountTools, syncInputs} from "./tools.js";
import {mountView, showZoom} from "./view.js";

const DRAFT_KEY = "traffic-rules.draft";

const $ = (id) => document.getElementById(id);
const canvas = $("map-canvas");
const phases = new PhaseRules(request);  // a timed rule's field per phase of the playback step

const state = {
  scenario: loadDraft(),
  tool: "obstacle",
  drag: null,            // {from: [x, y], to: [x, y], raw: [x, y]} corners while drawing an obstacle
  pendingStart: null,    // [x, y] of a group whose goal is not placed yet
  mapId: null,           // the uploaded copy of this scenario, null once edited
  mapInfo: null,
  rules: null,           // GET /maps/{id}/rules?policy= of mapId, for the policy being played
  rulesNote: "",         // why no arrows show, where the policy has no rule to draw
  sim: null,             // POST /maps/{id}/simulations of mapId
  run: 0,
  frame: 0,
  playing: false,
  errors: [],            // [{loc, msg}] of the last request
  showRules: true,
  heading: "all",        // "all" or a heading index 0..3 (E, N, W, S) as a string
  arrowsDrawn: 0,
  view: {cell: 40, fit: 40},
  selected: null,        // index of the obstacle the Select tool picked
  edit: null,            // the Select tool's drag in progress (select.js)
};
mount(state, {canvas, overlay: $("overlay"), panel: $("canvas-wrap")});
const edits = new History(state.scenario);

function fitView() {
  const main = document.querySelector("main");
  const availW = Math.max(240, main.clientWidth - $("sidebar").offsetWidth - 2 * 16 - 4);
  const availH = Math.max(300, window.innerHeight - $("canvas-wrap").getBoundingClientRect().top - 230);
  fit(availW, availH);
  showZoom();
}

// Read-only test hook: what the canvas shows, without reading pixels.
window.editorState = () => structuredClone({
  frame: state.frame, frames: state.sim ? state.sim.steps + 1 : 0, playing: state.playing,
  obstacles: state.scenario.obstacles.length, groups: state.scenario.groups.length,
  pendingStart: state.pendingStart, arrows: state.arrowsDrawn, errors: state.errors, mapId: state.mapId,
  agentsDrawn: agentsAt(state.frame).length, tool: state.tool,
  rulesPolicy: state.rules?.policy ?? null, rulesNote: state.rulesNote, rulesTime: state.rules?.time ?? null,
  rulesPeriod: state.rules?.period ?? null, rulesField: state.rules?.blocks.map((b) => b.velocities) ?? null,
  canUndo: edits.canUndo, canRedo: edits.canRedo, selected: state.selected,
  runs: (state.runs ?? []).map((e) => ({n: e.n, policy: e.sim.policy, compare: e.compare, playing: e.sim === state.sim})),
  plotLines: state.plotLines ?? 0, heatDrawn: state.heatDrawn ?? 0, overlayAgents: state.overlayAgents ?? 0,
  view: {cell: state.view.cell, fit: state.view.fit, pad: PAD, width: state.scenario.width,
         height: state.scenario.height, scroll: [$("canvas-wrap").scrollLeft, $("canvas-wrap").scrollTop]},
  scenario: toFileData(state.scenario),
});

// Side panels --------------------------------------------------------------------------------

function setStatus(text, kind = "") {
  const el = $("status");
  el.textContent = text;
  el.className = kind;
}

const fmtPoint = ([x, y]) => `(${x}, ${y})`;

function renderGroups() {
  const list = $("group-list");
  list.replaceChildren();
  state.scenario.groups.forEach((g, k) => {
    const li = document.createElement("li");
    li.dataset.testid = "group-item";
    const bad = state.errors.some((e) => locate(e.loc)?.kind === "group" && locate(e.loc).index === k);
    li.classList.toggle("bad", bad);
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = GROUP_COLOURS[k % GROUP_COLOURS.length];
    swatch.textContent = String(k + 1);
    const text = document.createElement("span");
    text.className = "route";
    text.textContent = `${fmtPoint(g.start)} → ${fmtPoint(g.goal)}`;
    const count = document.createElement("input");
    Object.assign(count, {type: "number", min: 1, placeholder: "∞", title: "agents this group spawns (empty: unlimited)"});
    count.value = g.count ?? "";
    count.addEventListener("change", () => {
      const n = parseInt(count.value, 10);
      if (n >= 1) g.count = n; else delete g.count;
      edited();
    });
    const del = document.createElement("button");
    Object.assign(del, {className: "icon", textContent: "×", title: `delete group ${k + 1}`});
    del.dataset.testid = "delete-group";
    del.addEventListener("click", () => { state.scenario.groups.splice(k, 1); edited(); });
    li.append(swatch, text, count, del);
    list.append(li);
  });
  $("group-count").textContent = String(state.scenario.groups.length);
}

function renderErrors() {
  const list = $("error-list");
  list.replaceChildren();
  for (const e of state.errors) {
    const li = document.createElement("li");
    li.dataset.testid = "error-item";
    const code = document.createElement("code");
    code.textContent = e.loc || "request";
    li.append(code, ` ${e.msg}`);
    list.append(li);
  }
}

function renderAll() {
  renderGroups();
  renderErrors();
  renderPlayer();
  draw();
}

// Editing ----------------------------------------------------------------------------------

function saveDraft() {
  try { localStorage.setItem(DRAFT_KEY, JSON.stringify(toFileData(state.scenario))); } catch { /* private mode */ }
}

function loadDraft() {
  try {
    const text = localStorage.getItem(DRAFT_KEY);
    if (text) return fromFileData(JSON.parse(text)).scenario;
  } catch { /* an unreadable draft is dropped */ }
  return emptyScenario();
}

// Any edit makes the uploaded copy, its rule and its simulation stale, and the errors too
// (their indices name shapes that may have moved). Each is a step of the undo history.
function edited({record = true} = {}) {
  if (record) edits.record(state.scenario);
  clearRuns();  // runs of another map
  if (state.selected !== null && !state.scenario.obstacles[state.selected]) state.selected = null;
  phases.reset(null);
  pause();
  Object.assign(state, {mapId: null, mapInfo: null, rules: null, rulesNote: "", sim: null, frame: 0, run: 0,
                        errors: []});
  $("map-info").textContent = "edited since the last upload";
  renderRulesInfo();
  saveDraft();
  $("undo").disabled = !edits.canUndo;
  $("redo").disabled = !edits.canRedo;
  renderAll();
}

function travel(scenario) {
  if (!scenario) return;
  const resized = scenario.width !== state.scenario.width || scenario.height !== state.scenario.height;
  state.scenario = scenario;
  state.pendingStart = null;
  state.drag = null;
  syncInputs();
  if (resized) fitView();  // else the zoom and scroll stay where the user left them
  edited({record: false});
}

const undo = () => travel(edits.undo());
const redo = () => travel(edits.redo());
$("undo").addEventListener("click", undo);
$("redo").addEventListener("click", redo);

// Files --------------------------------------------------------------------------------------

$("save-json").addEventListener("click", () => {
  const blob = new Blob([dumps(state.scenario)], {type: "application/json"});
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `${state.scenario.name.replace(/[^\w.-]+/g, "_") || "scenario"}.json`;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
});

$("load-json").addEventListener("change", async (event) => {
  const file = event.target.files[0];
  event.target.value = "";
  if (!file) return;
  try {
    const {scenario, ignored} = fromFileData(JSON.parse(await file.text()));
    state.scenario = scenario;
    state.pendingStart = null;
    syncInputs();
    fitView();
    edited();
    setStatus(`loaded ${file.name}` + (ignored.length ? `; ignored unknown fields: ${ignored.join(", ")}` : ""), "ok");
  } catch (err) {
    setStatus(`cannot load ${file.name}: ${err.message}`, "error");
  }
});

// A scenario from file data (a shipped scenario, a stored map) replaces the editor's; with a
// stored map's row it is that uploaded map, ready to simulate.
async function openFile(data, row) {
  state.scenario = fromFileData(data).scenario;
  state.pendingStart = null;
  syncInputs();
  fitView();
  edited();
  if (!row) return;
  showUploaded(row);
  await loadRules();
  renderAll();
}

// Arrows and keys -----------------------------------------------------------------------------

$("show-rules").addEventListener("change", (e) => { state.showRules = e.target.checked; draw(); });
$("heading").addEventListener("change", (e) => { state.heading = e.target.value; draw(); });

window.addEventListener("keydown", (event) => {
  if (event.target.closest("input, select, textarea")) return;
  if ((event.ctrlKey || event.metaKey) && event.key.toLowerCase() === "z") {
    event.preventDefault();
    event.shiftKey ? redo() : undo();
    return;
  }
  if ((event.ctrlKey || event.metaKey) && event.key.toLowerCase() === "y") { event.preventDefault(); redo(); return; }
  if (event.key === "Escape") { state.pendingStart = null; state.drag = null; draw(); }
  if (event.key === " " && state.sim) { event.preventDefault(); state.playing ? pause() : play(); }
});

window.addEventListener("resize", () => { fitView(); draw(); });

// Start --------------------------------------------------------------------------------------

function start() {
  takeTokenFromAddress();
  $("heading-legend").replaceChildren(...HEADING_NAMES.map((name, h) => {
    const span = document.createElement("span");
    span.innerHTML = `<i style="background:${HEADING_COLOURS[h]}"></i>${name}`;
    return span;
  }));
  canvas.dataset.tool = state.tool;
  // The tools first: their canvas and window handlers run before the Select tool's, as they did.
  mountTools({state, canvas, draw, edited, fit: fitView});
  mountService({state, phases, status: setStatus, draw, renderAll});
  mountPlayer({state, phases, draw, loadRules, renderAll});
  mountView({state, canvas, wrap: $("canvas-wrap"), draw, fit: fitView});
  mountSelect({state, canvas, draw, edited});
  mountRuns({state, draw, play: playRun});
  mountRecorder({state, draw, renderPlayer, pause});
  syncInputs();
  fitView();
  renderAll();
  loadModels();
  mountLibrary({
    request, open: openFile, status: setStatus, mapId: () => state.mapId,
    deleted: (id) => {
      if (state.mapId !== id) return;
      edited();
      $("map-info").textContent = "deleted from the service: upload it again to simulate";
    },
  });
}

start();

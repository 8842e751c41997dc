// Playback of the played run: the Play button, the timeline and the run (seed) menu, the step
// counter, a timed rule's phase, and the metrics table of the run shown.
//
// The page hands in what playback needs (mountPlayer); state.frame is the step on screen.

import {METRIC_HELP, formatMetric, meanStd, whyNoR} from "./metrics.js";
import {drawPlot, renderRuns, updateHeatmap} from "./runs.js";

const $ = (id) => document.getElementById(id);
const STEPS_PER_SECOND = 20;    // playback at 1× speed

let page;  // {state, phases (PhaseRules), draw, loadRules, renderAll}

export function mountPlayer(hooks) {
  page = hooks;
  const {state, draw} = page;
  $("play").addEventListener("click", () => (state.playing ? pause() : play()));
  $("timeline").addEventListener("input", (e) => {
    state.frame = Number(e.target.value);
    renderPlayer();
    draw();
  });
  $("run").addEventListener("change", (e) => { state.run = Number(e.target.value); updateHeatmap(); renderPlayer(); draw(); });
}

export function renderPlayer() {
  const {state} = page;
  const sim = state.sim;
  $("play").disabled = !sim;
  if (!$("record").textContent.startsWith("recording")) $("record").disabled = !sim;
  $("timeline").disabled = !sim;
  $("play").textContent = state.playing ? "❚❚ Pause" : "▶ Play";
  $("timeline").max = sim ? String(sim.steps) : "0";
  $("timeline").value = String(state.frame);
  $("step-counter").textContent = sim ? `step ${state.frame} / ${sim.steps}` : "step – / –";
  followPhase();
  $("run-choice").hidden = !sim || sim.seeds.length < 2;
  const table = $("metrics");
  table.replaceChildren();
  $("metrics-note").textContent = "";
  if (!sim) return;
  const caption = table.createCaption();
  caption.textContent = `${sim.policy} · seed ${sim.seeds[state.run]} · ${sim.wall_s.toFixed(2)} s on the server`;
  const row = (cells, tag, label = "") => {
    const tr = document.createElement("tr");
    if (label) tr.dataset.testid = label;
    for (const c of cells) {
      const td = document.createElement(tag);
      td.textContent = c;
      if (tag === "th" && METRIC_HELP[c]) { td.title = METRIC_HELP[c]; td.dataset.testid = "metric-header"; }
      tr.append(td);
    }
    table.append(tr);
  };
  const m = sim.metrics[state.run];
  const keys = Object.keys(m);
  row(["", ...keys], "th");
  row([`run ${state.run + 1}`, ...Object.values(m).map(formatMetric)], "td", "metrics-run");
  if (sim.metrics.length > 1) {
    row([`mean ± std (${sim.metrics.length} runs)`, ...keys.map((k) => {
      const {mean, std} = meanStd(sim.metrics.map((r) => r[k]));
      return mean === null ? "–" : `${formatMetric(mean)} ± ${formatMetric(std)}`;
    })], "td", "metrics-mean");
  }
  $("metrics-note").textContent = whyNoR(m, state.scenario.horizon);
  drawPlot();
}

// A timed rule: draw the field of the playback step's phase (phase.js) and say the phase.
function followPhase() {
  const {state, phases, draw} = page;
  const timed = Boolean(phases.period && state.rules?.policy === phases.key.policy);
  $("phase").hidden = !timed;
  $("phase").textContent = timed ? phases.label(state.frame) : "";
  if (!timed) return;
  const field = phases.at(state.frame, (loaded, phase) => {
    if (state.rules?.policy === loaded.policy && state.frame % phases.period === phase) { state.rules = loaded; draw(); }
  });
  if (field) state.rules = field;
}

// Play a kept run: its trajectory, metrics and the arrows of its policy.
export function playRun(entry) {
  const {state} = page;
  pause();
  Object.assign(state, {sim: entry.sim, frame: 0, run: 0, errors: []});
  $("run").replaceChildren(...entry.sim.seeds.map((s, k) => new Option(`${k + 1} (seed ${s})`, String(k))));
  if ($("policy").value !== entry.sim.policy && [...$("policy").options].some((o) => o.value === entry.sim.policy)) {
    $("policy").value = entry.sim.policy;
    page.loadRules();
  }
  renderRuns();
  page.renderAll();
}

// Steps advance with the wall clock, not per animation frame, so the speed is the same on any
// display; `carry` keeps the fraction of a step between frames.
let last = 0, carry = 0;

function tick(now) {
  const {state} = page;
  if (!state.playing) return;
  carry += ((now - last) / 1000) * STEPS_PER_SECOND * Number($("speed").value);
  last = now;
  const steps = Math.floor(carry);
  if (steps > 0) {
    carry -= steps;
    state.frame = Math.min(state.sim.steps, state.frame + steps);
    if (state.frame === state.sim.steps) state.playing = false;
    renderPlayer();
    page.draw();
  }
  if (state.playing) requestAnimationFrame(tick);
}

export function play() {
  const {state} = page;
  if (!state.sim) return;
  if (state.frame >= state.sim.steps) state.frame = 0;
  state.playing = true;
  last = performance.now();
  carry = 0;
  renderPlayer();
  requestAnimationFrame(tick);
}

export function pause() {
  page.state.playing = false;
  renderPlayer();
}

// The page's work with the service: upload the scenario (POST maps), fetch the rule arrows of the
// chosen policy (GET maps/{id}/rules), simulate (POST maps/{id}/simulations) and list the models
// to play (GET models); and what each answer, or refusal, changes on the page.
//
// The page hands in what this needs (mountService); requests go through api.js.

import {request} from "./api.js";
import {checkScenario} from "./checks.js";
import {refreshMaps} from "./library.js";
import {pause, playRun, renderPlayer} from "./player.js";
import {addRun} from "./runs.js";
import {toFileData} from "./scenario.js";

const $ = (id) => document.getElementById(id);

let page;  // {state, phases (PhaseRules), status(text, kind), draw, renderAll}

export function mountService(hooks) {
  page = hooks;
  $("upload").addEventListener("click", upload);
  $("simulate").addEventListener("click", simulate);
  $("policy").addEventListener("change", () => { if (page.state.mapId) loadRules(); });
}

// Every 4xx body is {"detail": message} or {"detail": [{loc, msg}, ...]} (server/errors.py).
function failed({status, data}, what) {
  const {state} = page;
  const detail = data.detail;
  if (Array.isArray(detail)) {
    state.errors = detail.map((d) => ({loc: String(d.loc ?? ""), msg: String(d.msg ?? "")}));
  } else {
    const loc = status === 401 || status === 403 ? "token" : "";
    state.errors = [{loc, msg: String(detail ?? status)}];
  }
  $("token").classList.toggle("invalid", status === 401 || status === 403);
  page.status(`${what} failed (${status}): ${state.errors.length} problem${state.errors.length > 1 ? "s" : ""}`, "error");
  page.renderAll();
}

async function upload() {
  const {state} = page;
  const problems = checkScenario(state.scenario);
  if (problems.length) {  // the server would refuse it with these very words: say so without asking
    Object.assign(state, {errors: problems});
    $("map-info").textContent = "not uploaded: the map breaks the server's rules";
    page.status(`not uploaded: ${problems.length} problem${problems.length > 1 ? "s" : ""} found before upload`, "error");
    page.renderAll();
    return false;
  }
  const body = {map: toFileData(state.scenario)};
  if ($("rule-model").value) body.model = $("rule-model").value;
  page.status("uploading…");
  const r = await request("POST", "maps", body, true);
  if (!r.ok) {
    $("map-info").textContent = "not uploaded: the server refused it";
    failed(r, "upload");
    return false;
  }
  $("token").classList.remove("invalid");
  const m = r.data;
  showUploaded(m);
  refreshMaps();
  await loadRules();
  page.status(`${m.reused ? "already stored, reused" : "uploaded"} ${m.name}: ${m.kind} ${m.id}`, "ok");
  page.renderAll();
  return true;
}

// The map the editor shows is now the stored map `m` (a POST maps answer, a GET maps/{id} row).
export function showUploaded(m) {
  Object.assign(page.state, {mapId: m.id, mapInfo: m, errors: []});
  $("map-info").textContent = `map ${m.id} · ${m.blocks} free blocks · ${m.rule} rule` +
    (m.model ? ` of model ${m.model}` : " (no model registered: arrows show v̄)") +
    (m.reused ? " · the same map was already stored: reused, not stored again" : "");
  $("map-info").title = m.model && m.hidden_state_ms !== null ? `hidden states computed in ${m.hidden_state_ms.toFixed(1)} ms` : "";
}

// The arrows drawn are the rule of the policy chosen to play: the baseline's clamp(v̄), a
// model's learned rule (the service computes its hidden states for this map); the expert plans
// per goal and has no such field, so it draws none and says so.
export async function loadRules() {
  const {state, phases, draw} = page;
  if (!state.mapId) return true;
  const policy = $("policy").value;
  if (policy === "expert") {
    state.rules = null;
    phases.reset(null);
    state.rulesNote = "no rule arrows: the expert follows road rules toward each agent's goal, with no v̄ → v rule per block";
    renderRulesInfo();
    draw();
    return true;
  }
  // At the step shown: a timed rule's field there (a static rule's is the same at every step).
  const r = await request("GET", `maps/${state.mapId}/rules?policy=${encodeURIComponent(policy)}&time=${state.frame}`);
  if (!r.ok) {  // e.g. a model trained for other agents: no arrows, and why, but the map stays usable
    const d = r.data.detail;
    state.rules = null;
    phases.reset(null);
    state.rulesNote = `no rule arrows for ${policy}: ${Array.isArray(d) ? d.map((e) => e.msg).join("; ") : d}`;
    renderRulesInfo();
    draw();
    return true;
  }
  state.rules = {...r.data, policy};
  state.rulesNote = "";
  phases.reset(state.rules, state.frame);
  renderRulesInfo();
  renderPlayer();
  draw();
  return true;
}

export function renderRulesInfo() {
  const {state} = page;
  const r = state.rules;
  $("rules-info").textContent = state.rulesNote ||
    (r ? `arrows: ${r.rule === "learned" ? `learned rule of model ${r.model}` : "baseline (v = v̄, clamped)"}` : "");
}

async function simulate() {
  const {state} = page;
  if (!state.mapId && !(await upload())) return;
  const body = {policy: $("policy").value, runs: Number($("sim-runs").value) || 1,
                seed: Number($("sim-seed").value) || 0, steps: Number($("sim-steps").value) || undefined};
  page.status(`simulating ${body.steps ?? state.scenario.horizon} steps with ${body.policy}…`);
  $("simulate").disabled = true;
  try {
    if (state.rules?.policy !== body.policy || state.rulesNote) await loadRules();
    const r = await request("POST", `maps/${state.mapId}/simulations`, body);
    pause();
    if (!r.ok) {
      // The old trajectory and metrics belong to another run: gone, so they are not read as this one's.
      Object.assign(state, {sim: null, frame: 0, run: 0});
      failed(r, `simulation with ${body.policy}`);
      return;
    }
    playRun(addRun(r.data));
    page.status(`simulated ${r.data.steps} steps with ${r.data.policy} in ${r.data.wall_s.toFixed(2)} s`, "ok");
    page.renderAll();
  } finally {
    $("simulate").disabled = false;
  }
}

// The policy menu: the baseline and the expert (in the page), then every registered model; the
// status line says whether the service answers at all.
export async function loadModels() {
  const health = await request("GET", "health").catch(() => null);
  if (!health?.ok) { page.status("the service does not answer", "error"); return; }
  const models = await request("GET", "models");
  for (const m of models.ok ? models.data : []) {
    const label = m.name === m.id ? m.id : `${m.name} (${m.id})`;
    $("policy").append(new Option(`learned: ${label}${m.period ? ` · timed, every ${m.period} steps` : ""}`, m.id));
    $("rule-model").append(new Option(label, m.id));
  }
  const preferred = health.data.default_model;
  if (preferred && [...$("policy").options].some((o) => o.value === preferred)) $("policy").value = preferred;
  page.status(`service ok · ${health.data.maps} maps, ${health.data.models} models stored`, "ok");
}

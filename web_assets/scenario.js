// The map and scenario file format of sim/maps.py (docs/FORMATS.md), in the browser.
//
// Pure functions, no DOM: the editor's state <-> file data, the file text exactly as
// `sim.maps.dumps` writes it (so a file loaded and saved again is byte for byte the same),
// and where a server error's location points to.

export function emptyScenario(width = 12, height = 8) {
  return {name: "untitled", width, height, obstacles: [], groups: [],
          max_agents: 40, horizon: 500, agent: {radius: 0.3, v_max: 0.2}};
}

// Python floats print with a fractional part ("3.0"); sim.maps writes group points and agent
// parameters as floats, obstacles and counts as ints.
class PyFloat {
  constructor(value) { this.value = value; }
}

const floats = (xs) => xs.map((x) => new PyFloat(x));

// File data (the JSON object) of the editor's scenario, in sim.maps' field order. Without
// groups it is a map, which must not carry the scenario's fields.
export function toFileData(s, {pyFloats = false} = {}) {
  const f = pyFloats ? floats : (xs) => [...xs];
  const num = pyFloats ? (x) => new PyFloat(x) : (x) => x;
  const data = {version: 1, name: s.name, ...(s.family ? {family: s.family} : {}), width: s.width,
                height: s.height, obstacles: s.obstacles.map((o) => [...o])};
  if (!s.groups.length) return data;
  data.groups = s.groups.map((g) => ({start: f(g.start), goal: f(g.goal), ...(g.count ? {count: g.count} : {})}));
  data.max_agents = s.max_agents;
  data.horizon = s.horizon;
  data.agent = {radius: num(s.agent.radius), v_max: num(s.agent.v_max)};
  return data;
}

// json.dumps with Python's defaults: ", " and ": " separators, non-ASCII escaped.
function py(value) {
  if (value instanceof PyFloat) {
    return Number.isInteger(value.value) ? `${value.value}.0` : String(value.value);
  }
  if (Array.isArray(value)) return `[${value.map(py).join(", ")}]`;
  if (value !== null && typeof value === "object") {
    return `{${Object.entries(value).map(([k, v]) => `${py(k)}: ${py(v)}`).join(", ")}}`;
  }
  if (typeof value === "string") {
    return JSON.stringify(value).replace(/[\u007f-\uffff]/g,
      (c) => "\\u" + c.charCodeAt(0).toString(16).padStart(4, "0"));
  }
  return JSON.stringify(value);
}

// The file text of `sim.maps.dumps`: one field, obstacle or group per line.
export function dumps(s) {
  const lines = Object.entries(toFileData(s, {pyFloats: true})).map(([key, value]) => {
    if (Array.isArray(value) && value.length) {
      return ` ${py(key)}: [\n${value.map((v) => `  ${py(v)}`).join(",\n")}\n ]`;
    }
    return ` ${py(key)}: ${py(value)}`;
  });
  return "{\n" + lines.join(",\n") + "\n}\n";
}

const isNum = (x) => typeof x === "number" && Number.isFinite(x);
const isPoint = (p) => Array.isArray(p) && p.length === 2 && p.every(isNum);
const KNOWN = new Set(["version", "name", "family", "width", "height", "obstacles", "groups", "max_agents", "horizon",
                       "agent"]);

// The editor's scenario from file data. Only the shape is checked here, enough to draw it;
// every rule of the format is the server's to check (its located errors show on the canvas).
// Returns {scenario, ignored: [unknown field names]}; throws Error naming what cannot be drawn.
export function fromFileData(data) {
  if (data === null || typeof data !== "object" || Array.isArray(data)) throw new Error("expected a JSON object");
  const base = emptyScenario();
  const need = (ok, loc, what) => { if (!ok) throw new Error(`${loc}: ${what}`); };
  need(isNum(data.width) && isNum(data.height), "width", "width and height must be numbers");
  const obstacles = data.obstacles ?? [];
  need(Array.isArray(obstacles), "obstacles", "must be a list");
  obstacles.forEach((o, k) => need(Array.isArray(o) && o.length === 4 && o.every(isNum), `obstacles[${k}]`,
                                   "must be [x0, y0, x1, y1]"));
  const groups = data.groups ?? [];
  need(Array.isArray(groups), "groups", "must be a list");
  groups.forEach((g, k) => need(g && isPoint(g.start) && isPoint(g.goal), `groups[${k}]`,
                                "needs start [x, y] and goal [x, y]"));
  const agent = {...base.agent, ...(data.agent ?? {})};
  return {
    scenario: {
      name: typeof data.name === "string" ? data.name : base.name, width: data.width, height: data.height,
      // The kind of site (sim.maps' optional "family"): kept, so a loaded file saves as it was.
      ...(typeof data.family === "string" ? {family: data.family} : {}),
      obstacles: obstacles.map((o) => [...o]),
      groups: groups.map((g) => ({start: [...g.start], goal: [...g.goal], ...(g.count ? {count: g.count} : {})})),
      max_agents: data.max_agents ?? base.max_agents, horizon: data.horizon ?? base.horizon, agent,
    },
    ignored: Object.keys(data).filter((k) => !KNOWN.has(k)),
  };
}

// What a located error (`obstacles[3]`, `groups[1].start`, `groups[0].goal[0]`) points at:
// {kind: "obstacle", index} | {kind: "group", index, end: "start"|"goal"|null}
// | {kind: "blocks", blocks: [[i, j], ...]} (free space too narrow there) | null.
export function locate(loc, msg = "") {
  const at = String(loc).replace(/^map\./, "");
  let m = /^obstacles\[(\d+)\]/.exec(at);
  if (m) return {kind: "obstacle", index: Number(m[1])};
  m = /^groups\[(\d+)\](?:\.(start|goal))?/.exec(at);
  if (m) return {kind: "group", index: Number(m[1]), end: m[2] ?? null};
  if (at === "obstacles" && /narrower/.test(msg)) {
    const blocks = [...msg.matchAll(/\((\d+), (\d+)\)/g)].map((b) => [Number(b[1]), Number(b[2])]);
    if (blocks.length) return {kind: "blocks", blocks};
  }
  return null;
}

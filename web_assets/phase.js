// A timed rule's arrows follow the playback step (issue #17, DESIGN §12). Its field repeats with
// the phase t mod P, so each phase is fetched once, when playback first shows it
// (GET maps/{id}/rules?policy=…&time=t), and kept by phase: at most one request per phase and
// never one per frame. Playback step t is the simulation's step t, the time the server's run
// asked the rule at. A static rule's one field (service.js loadRules) is left alone.

const MAX_IN_FLIGHT = 4;  // a fast playback asks a few phases ahead at most, not a burst per frame

export class PhaseRules {
  constructor(request) {
    this.request = request;
    this.generation = 0;
    this.reset(null);
  }

  // A field was loaded at `frame` (service.js loadRules): keep it as its phase's, if the rule is timed.
  reset(rules, frame = 0) {
    this.generation += 1;  // answers to an older field's requests are dropped
    this.period = rules?.period ?? null;
    this.cache = new Map();
    this.pending = new Set();
    this.key = rules ? {map: rules.map, policy: rules.policy} : null;
    if (this.period) this.cache.set(frame % this.period, rules);
  }

  // "t = 123 · phase 3/60" for a timed rule, "" for a static one.
  label(frame) {
    return this.period ? `t = ${frame} · phase ${frame % this.period}/${this.period}` : "";
  }

  // The field to draw at `frame` (null: static, or not here yet, so the last one stays drawn).
  // `loaded(field, phase)` is called once a phase asked for arrives.
  at(frame, loaded) {
    if (!this.period) return null;
    const phase = frame % this.period;
    if (this.cache.has(phase)) return this.cache.get(phase);
    if (this.pending.has(phase) || this.pending.size >= MAX_IN_FLIGHT) return null;
    this.pending.add(phase);
    const {map, policy} = this.key, generation = this.generation;
    const path = `maps/${encodeURIComponent(map)}/rules?policy=${encodeURIComponent(policy)}&time=${phase}`;
    this.request("GET", path).then((r) => {
      if (generation !== this.generation) return;
      this.pending.delete(phase);
      if (!r.ok) return;  // this phase stays undrawn; the next frame may ask again
      const field = {...r.data, policy};
      this.cache.set(phase, field);
      loaded(field, phase);
    });
    return null;
  }
}

"""Request and response bodies, in families per resource (``MapIn`` / ``MapOut`` ...), with OpenAPI examples."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from sim.trial import TRIAL_SEED

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)

# Coordinates are bounded so that floor() and the path tables never see absurd magnitudes.
Coord = float
Vec2 = tuple[Coord, Coord]
_BOUND = 1e6
# A time, in simulation steps since the map's epoch (its upload): 1e12 steps of 0.2 s are 6,000
# years, and float64 still holds every whole step there exactly (t mod P loses nothing).
MAX_TIME = 1e12
TIME_DOC = ("the moment of the query, in simulation steps since the map's epoch (its upload, MapOut.created); "
            "a timed rule (its model's period set) answers at this phase. Omitted, a timed rule is read at the "
            "service clock, (now − created) × steps_per_second (default 5 steps/s, a step of 0.2 s). "
            "A static rule ignores it")
# strict: a JSON string is refused, not parsed as a number; NaN and ±inf are refused by name.
TimeIn = Annotated[float, Field(ge=0, le=MAX_TIME, strict=True, allow_inf_nan=False)]
# An input coordinate: the bound is checked by pydantic's core, not by a Python validator per
# agent (240 agents per request: a third of the request's validation time).
CoordIn = Annotated[float, Field(ge=-_BOUND, le=_BOUND)]
Vec2In = tuple[CoordIn, CoordIn]

PLUS_SCENARIO = {
    "version": 1, "name": "plus", "width": 6, "height": 6,
    "obstacles": [[0, 0, 2, 2], [4, 0, 6, 2], [0, 4, 2, 6], [4, 4, 6, 6]],
    "groups": [{"start": [0.5, 2.5], "goal": [5.5, 3.5]}, {"start": [5.5, 3.5], "goal": [0.5, 2.5]}],
    "max_agents": 8, "horizon": 80,
}


class ErrorItem(BaseModel):
    loc: str = Field(description="where the problem is, e.g. 'obstacles[3]' or 'agents[2].goal'; '' for the whole body")
    msg: str = Field(description="what is wrong there")


class ErrorOut(BaseModel):
    """Body of every 4xx and 5xx this service sends: a message, or located problems (every 422).

    Each route's documented statuses carry the example of what it sends (server/docs.py).
    """

    detail: list[ErrorItem] | str = Field(description="a message, or one item per problem found")


def errors(*codes: int) -> dict[int, dict]:
    """A route's ``responses=`` for these error statuses, each an ``ErrorOut``."""
    return {code: {"model": ErrorOut} for code in codes}


# Maps ------------------------------------------------------------------------------------------

class MapIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"map": PLUS_SCENARIO}]})

    map: dict[str, Any] = Field(description="a map or scenario in the file format of sim.maps (DESIGN §3)")
    model: str | None = Field(None, max_length=100,
                              description="id of the model whose hidden states to compute; default: the default model")


class MapOut(BaseModel):
    id: str = Field(description="the map's id, used in every /maps/{map_id} route")
    name: str = Field(description="the name given in the map file")
    kind: Literal["map", "scenario"] = Field(description="'scenario' when it has agent groups (it can be simulated)")
    width: int = Field(description="W, in blocks")
    height: int = Field(description="H, in blocks")
    blocks: int = Field(description="free blocks (unit squares not covered by obstacles), each with one hidden state")
    model: str | None = Field(description="model of the hidden states; null when none is registered")
    rule: Literal["learned", "baseline"] = Field(
        description="'baseline': no learned model, so velocities are the clamped tentative velocity v̄")
    radius: float = Field(description="the agents' radius, in blocks (the scenario's, else the service default)")
    v_max: float = Field(description="the agents' top speed, in blocks per step")
    hidden_state_ms: float | None = Field(description="time to compute the hidden states, in milliseconds "
                                                      "(null for baseline)")
    created: float = Field(description="upload time, Unix seconds")
    reused: bool = Field(False, description="true when this upload matched a stored map (same content and "
                                            "model), whose row this is: nothing new was stored")
    period: int | None = Field(None, description="the cycle of the map's timed rule, in steps (a robot sends "
                                                 "``time`` with its velocity requests); null for a static rule")

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "id": "3f9c2a1b7d4e5f60", "name": "plus", "kind": "scenario", "width": 6, "height": 6, "blocks": 20,
        "model": "il", "rule": "learned", "radius": 0.3, "v_max": 0.2, "hidden_state_ms": 4.2,
        "created": 1765750000.0, "period": None}]})


class MapDetail(MapOut):
    map: dict[str, Any] = Field(description="the validated map or scenario")


class BlockRule(BaseModel):
    centre: Vec2 = Field(description="the block's centre (x, y), in blocks")
    velocities: list[Vec2] = Field(description="rule response to v̄ = v_max·heading for headings E, N, W, S, "
                                               "in blocks per step")


class RulesOut(BaseModel):
    map: str = Field(description="the map's id")
    model: str | None = Field(description="the model of the hidden states; null for the baseline")
    rule: Literal["learned", "baseline"] = Field(description="'baseline': the clamped tentative velocity")
    v_max: float = Field(description="the top speed the headings are scaled to, in blocks per step")
    headings: list[str] = Field(["E", "N", "W", "S"], description="the order of each block's velocities")
    blocks: list[BlockRule] = Field(description="one per free block")
    time: float | None = Field(None, description="the step the rule was read at (the request's, else the "
                                                 "service clock's for a timed rule); null: a static rule, no time")
    period: int | None = Field(None, description="the timed rule's cycle, in steps (its phase is time mod "
                                                 "period); null for a static rule")


# Scenarios -------------------------------------------------------------------------------------

class ScenarioOut(BaseModel):
    id: str = Field(description="'<set>/<name>', the scenario's address below /scenarios")
    set: str = Field(description="the shipped set, e.g. 'test_v1' or 'examples'")
    name: str = Field(description="the scenario's name within its set")
    family: str | None = Field(description="the kind of site (roads, rings, ...), when the file says")
    width: int = Field(description="map width, in blocks")
    height: int = Field(description="map height, in blocks")
    groups: int = Field(description="number of agent groups (start → goal flows)")


# Velocities ------------------------------------------------------------------------------------

class AgentIn(BaseModel):
    """One agent: its position and either its goal (SP + rule) or its tentative velocity (rule only)."""

    model_config = _IN
    position: Vec2In = Field(examples=[[2.5, 0.5]], description="where the agent is (x, y), in blocks; "
                                                                "(0, 0) is the map's lower-left corner")
    goal: Vec2In | None = Field(None, examples=[[3.5, 5.5]], description=(
        "where it is going (x, y), in blocks: the answer follows the shortest path there, then the rule; "
        "every agent may have its own"))
    tentative_velocity: Vec2In | None = Field(None, examples=[[0.2, 0.0]], description=(
        "the agent's own preferred velocity v̄ (vx, vy), in blocks per step, instead of a goal: the rule only"))

    @model_validator(mode="after")
    def _one_form(self) -> AgentIn:
        if (self.goal is None) == (self.tentative_velocity is None):
            raise ValueError("give exactly one of 'goal' and 'tentative_velocity'")
        return self


class VelocitiesIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"agents": [
        {"position": [2.5, 0.5], "goal": [3.5, 5.5]}, {"position": [0.5, 2.5], "tentative_velocity": [0.2, 0.0]}]}]})

    agents: list[AgentIn] = Field(description="the batch; answered in this order (at most max_agents_per_request)")
    time: TimeIn | None = Field(None, examples=[120], description=TIME_DOC)


AgentStatus = Literal["ok", "at_goal", "off_map", "in_obstacle", "unreachable"]


class VelocitiesOut(BaseModel):
    velocities: list[Vec2] = Field(description="one velocity per agent, in request order, in blocks per step "
                                               "(|v| ≤ the map's v_max); [0, 0] for every status but 'ok'")
    status: list[AgentStatus] = Field(description=(
        "one per agent, in request order. 'ok': the rule answered; 'at_goal': the position is in the goal's "
        "block (an episode's arrival rule), so stop; 'off_map': the position is outside the W × H map "
        "rectangle (blocks); 'in_obstacle': the position is not in free configuration space (inside an "
        "obstacle inflated by the agent radius, or closer than the radius to the wall); 'unreachable': the "
        "goal is outside the map or not free, or no collision-free path leads there (SD = inf). Agents with a "
        "tentative velocity get only 'ok', 'off_map' or 'in_obstacle'"))
    rule: Literal["learned", "baseline"] = Field(description="the map's rule: 'learned' (its model) or 'baseline'")
    time: float | None = Field(None, description="the step the rule answered at: the request's time, else the "
                                                 "service clock's for a timed rule; null for a static rule "
                                                 "asked without one")
    period: int | None = Field(None, description="the timed rule's cycle, in steps (phase = time mod period); "
                                                 "null for a static rule")

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"velocities": [[0.0, 0.2], [0.19, 0.03], [0.0, 0.0]], "status": ["ok", "ok", "at_goal"],
         "rule": "learned", "time": None, "period": None}]})


# Simulations -----------------------------------------------------------------------------------

class SimulationIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"policy": "baseline", "runs": 1, "seed": 0, "steps": 50}]})

    policy: str = Field("baseline", max_length=100, description="'baseline', 'expert' or a model id")
    runs: int = Field(1, ge=1, description="seeded runs, simulated as one batch (run k uses seed + k)")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of run 0 (agent spawns)")
    steps: int | None = Field(None, ge=1, description="horizon, in simulation steps; default: the scenario's")


class TrialIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"candidates": ["rl", "rl_timed"], "runs": 4, "seed": 100000, "margin": 0.02}]})

    candidates: list[Annotated[str, Field(max_length=100)]] = Field(
        min_length=1, max_length=4, description="policies to try, simplest first: 'baseline', 'expert' or model "
                                                "ids; ties and maps where none is scored go to the first")
    runs: int = Field(4, ge=1, description="trial seeds per candidate (all candidates share them)")
    seed: int = Field(TRIAL_SEED, ge=0, le=2**31 - 1, description="first trial seed; keep trial seeds apart from "
                                                               "the seeds you judge the choice on")
    margin: float = Field(0.02, ge=0, le=1, description="a later candidate must beat the pick so far by more "
                                                        "than this mean R_inf")
    steps: int | None = Field(None, ge=1, description="horizon, in simulation steps; default: the scenario's")


class TrialScoreOut(BaseModel):
    policy: str = Field(description="the candidate")
    Rinf: float | None = Field(description="mean R_inf over the scored trial episodes; null when none is scored")
    R0: float | None = Field(description="mean R_0 over the scored trial episodes")
    delivered_per_1k: float = Field(description="mean agents delivered per 1,000 steps")
    scored: int = Field(description="trial episodes with a finite R (of runs)")


class TrialOut(BaseModel):
    map: str = Field(description="the map's id")
    chosen: str = Field(description="the candidate to serve on this map")
    scores: list[TrialScoreOut] = Field(description="one per candidate, in the order given")
    seeds: list[int] = Field(description="the trial seeds every candidate ran with")
    steps: int = Field(description="simulated steps per run")
    margin: float = Field(description="the margin a later candidate had to clear, in R_inf")


class TrajectoryOut(BaseModel):
    positions: list[list[list[Vec2]]] = Field(description="[steps + 1][runs][agent slots] positions (x, y), in blocks")
    alive: list[list[list[bool]]] = Field(description="[steps + 1][runs][agent slots]: whether the slot holds an agent")
    group: list[list[list[int]]] = Field(description="[steps + 1][runs][agent slots] group index, -1 when empty")


class CountsOut(BaseModel):
    alive: list[list[int]] = Field(description="[steps + 1][runs] agents alive at each step")
    delivered: list[list[int]] = Field(description="[steps + 1][runs] agents delivered up to each step")
    stuck: list[list[int]] = Field(description="[steps + 1][runs] agents stuck at each step (no progress in "
                                               "the last 100 steps, as the stuck metric)")


class SimulationOut(BaseModel):
    map: str = Field(description="the map's id")
    policy: str = Field(description="the policy that moved the agents")
    steps: int = Field(description="simulated steps")
    seeds: list[int] = Field(description="one per run")
    metrics: list[dict[str, float | int | None]] = Field(description="per run: R0, Rinf, delivered, stuck, ...")
    trajectory: TrajectoryOut = Field(description="every step of every run")
    counts: CountsOut = Field(description="alive, delivered so far and stuck, per run and step")
    wall_s: float = Field(description="time the simulation took, in seconds")


# Models ----------------------------------------------------------------------------------------

class ModelOut(BaseModel):
    id: str = Field(description="the model's id (MapIn.model, SimulationIn.policy)")
    name: str = Field(description="a label")
    source: str = Field(description="'shipped', 'upload' or 'job:<id>'")
    meta: dict[str, Any] = Field(description="the model.json sidecar (agent radius in blocks, v_max in blocks per "
                                             "step); without the token, absolute server paths in it are shortened")
    created: float = Field(description="registration time, Unix seconds")
    period: int | None = Field(None, description="a timed rule's cycle, in steps (meta.architecture.period); "
                                                 "null for a static rule, the same at every time")

    model_config = ConfigDict(json_schema_extra={"examples": [{
        "id": "il", "name": "il", "source": "shipped", "created": 1765750000.0, "period": None,
        "meta": {"architecture": {"k": 6, "aggregate": "concat", "hidden": 32}, "agent": {"radius": 0.3, "v_max": 0.2}}}]})


# Jobs ------------------------------------------------------------------------------------------

class ILConfig(BaseModel):
    """Overrides of the DAgger settings (see model.imitation.DaggerConfig); omitted ones keep their defaults."""

    model_config = _IN
    rounds: int | None = Field(None, ge=1, le=1000, description="DAgger rounds")
    scenarios_per_round: int | None = Field(None, ge=1, le=1000, description="scenarios rolled out per round")
    iterations: int | None = Field(None, ge=1, le=100_000, description="optimiser steps per round")
    runs_per_scenario: int | None = Field(None, ge=1, le=64, description="seeded rollouts per scenario")
    horizon: int | None = Field(None, ge=1, le=100_000, description="steps per rollout")
    lr: float | None = Field(None, gt=0, le=1, description="learning rate")
    seed: int | None = Field(None, ge=0, le=2**31 - 1, description="seed of the run")
    validation_count: int | None = Field(None, ge=1, le=1000, description="validation scenarios scored per round")


class RLJobConfig(BaseModel):
    """Overrides of the ES settings (see model.rl.RLConfig); omitted ones keep their defaults."""

    model_config = _IN
    iterations: int | None = Field(None, ge=1, le=1_000_000, description="ES iterations (generations)")
    population: int | None = Field(None, ge=2, le=1000, multiple_of=2, description="mirrored pairs: even")
    scenarios_per_iteration: int | None = Field(None, ge=1, le=100, description="fitness averages over these")
    horizon: int | None = Field(None, ge=1, le=100_000, description="steps per rollout")
    seed: int | None = Field(None, ge=0, le=2**31 - 1, description="seed of the run")
    validation_count: int | None = Field(None, ge=1, le=1000, description="validation scenarios scored")
    validation_runs: int | None = Field(None, ge=1, le=64, description="seeds per validation scenario")
    init: Literal["pass-through", "random"] | None = Field(None, description="warm start; never the expert")
    period: int | None = Field(None, ge=2, le=100_000,
                               description="train a timed rule: its phase input cycles every this many steps")


class ILJobIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "kind": "il", "config": {"rounds": 2, "scenarios_per_round": 4, "iterations": 200},
        "scenarios": "scenarios/il_train", "validation": "scenarios/validation"}]})

    kind: Literal["il"] = Field(description="imitation learning (DAgger) from the road-rule expert")
    config: ILConfig = Field(ILConfig(), description="overrides of the DAgger settings")
    scenarios: str = Field("scenarios/il_train", max_length=500, description="scenario folder below the scenarios root")
    validation: str = Field("scenarios/validation", max_length=500, description="validation folder below the scenarios root")


class RLJobIn(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "kind": "rl", "config": {"iterations": 100}, "scenarios": "scenarios/rl_train",
        "validation": "scenarios/validation"}]})

    kind: Literal["rl"] = Field(description="reinforcement learning by evolution strategies")
    config: RLJobConfig = Field(RLJobConfig(), description="overrides of the ES settings")
    scenarios: str = Field("scenarios/rl_train", max_length=500, description="scenario folder below the scenarios root")
    validation: str = Field("scenarios/validation", max_length=500,
                            description="validation folder below the scenarios root, apart from the training set")


JobIn = Annotated[ILJobIn | RLJobIn, Field(discriminator="kind")]


JobState = Literal["running", "succeeded", "failed", "cancelled", "interrupted"]


class JobOut(BaseModel):
    id: str = Field(description="the job's id")
    kind: str = Field(description="'il' or 'rl'")
    state: JobState = Field(description="'running', then 'succeeded', 'failed', 'cancelled' or 'interrupted' "
                                         "(the server stopped while it ran; resumable)")
    pid: int | None = Field(description="the worker's process id (the latest one, for a resumed job)")
    request: dict[str, Any] = Field(description="the submitted JobIn; with the token also the resolved folders")
    progress: dict[str, Any] = Field(description="IL: {'round', 'rounds', 'status': last log line}; "
                                                 "RL: {'iteration', 'iterations', 'status', 'last': its report}")
    history: list[dict[str, Any]] = Field(description="IL: one report per completed DAgger round; RL: one validation "
                                                      "score per validate_every iterations (from history.json)")
    model: str | None = Field(description="the registered model once the job has succeeded")
    error: str | None = Field(description="why it failed; with the token also the log's tail")
    created: float = Field(description="submission time, Unix seconds")
    updated: float = Field(description="last change, Unix seconds")

"""``/maps``: upload (validate, build blocks, compute hidden states), list, read, delete, rules."""

from fastapi import APIRouter, Depends, Query, Response

from server.deps import Services, get_services, map_row, require_admin
from server.schemas import MAX_TIME, TIME_DOC, BlockRule, MapDetail, MapIn, MapOut, RulesOut, errors
from server.services.models import ModelRegistry

router = APIRouter(prefix="/maps", tags=["maps"])


def map_out(row: dict, models: ModelRegistry) -> MapOut:
    spec = row["spec"]
    return MapOut(id=row["id"], name=row["name"], kind=row["kind"], width=spec["width"], height=spec["height"],
                  blocks=row["blocks"], model=row["model_id"], rule="learned" if row["model_id"] else "baseline",
                  radius=row["radius"], v_max=row["v_max"], hidden_state_ms=row["hidden_state_ms"],
                  created=row["created"], reused=row.get("reused", False), period=models.period(row["model_id"]))


@router.post("", status_code=201, dependencies=[Depends(require_admin)],
             responses=errors(401, 403, 413, 422, 503, 507))
def create_map(body: MapIn, response: Response, services: Services = Depends(get_services)) -> MapOut:
    """Validate a map or scenario, compute its hidden states with the model, store both.

    Without any registered model the map is stored without hidden states and its rule is the
    baseline (velocities are the clamped tentative velocity); the response says ``"rule": "baseline"``.
    A map already stored with the same content and model is not stored again: the answer is
    its row, with status 200 and ``"reused": true``.
    """
    row = services.maps.create(body.map, body.model)
    if row.get("reused"):
        response.status_code = 200
    return map_out(row, services.models)


@router.get("")
def list_maps(services: Services = Depends(get_services)) -> list[MapOut]:
    return [map_out(row, services.models) for row in services.maps.list()]


@router.get("/{map_id}", responses=errors(404))
def get_map(row: dict = Depends(map_row), services: Services = Depends(get_services)) -> MapDetail:
    return MapDetail(**map_out(row, services.models).model_dump(), map=row["spec"])


@router.delete("/{map_id}", status_code=204, dependencies=[Depends(require_admin)],
               responses=errors(401, 403, 404, 503))
def delete_map(map_id: str, services: Services = Depends(get_services)) -> Response:
    services.maps.delete(map_id)
    return Response(status_code=204)


@router.get("/{map_id}/rules", responses=errors(404, 422))
def get_rules(map_id: str, policy: str | None = Query(None, max_length=100, description=(
                  "whose rule: 'baseline' or a model id; default the map's own model (the expert has none)")),
              time: float | None = Query(None, ge=0, le=MAX_TIME, allow_inf_nan=False, description=TIME_DOC),
              services: Services = Depends(get_services)) -> RulesOut:
    """Per free block: its centre and the rule's velocity for v̄ = v_max·heading, headings E, N, W, S.

    A timed rule is drawn at ``time`` (the service clock's step when omitted); the answer says
    the ``time`` and ``period`` it used. A static rule is the same at every time.
    """
    r = services.maps.rules(map_id, policy, time)
    blocks = [BlockRule(centre=tuple(c), velocities=[tuple(v) for v in vs])
              for c, vs in zip(r.centres.tolist(), r.velocities.tolist())]
    return RulesOut(map=r.map.id, model=r.model_id, rule="learned" if r.model_id else "baseline",
                    v_max=r.map.world.v_max, blocks=blocks, time=r.time, period=r.period)

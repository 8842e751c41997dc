"""``POST /maps/{id}/simulations``: run a stored scenario server-side and return its trajectory;
``POST /maps/{id}/trial``: roll candidate rules out there and say which one the map should get."""

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse

from server.deps import Services, get_services, is_admin, loaded_map
from server.schemas import SimulationIn, SimulationOut, TrialIn, TrialOut, errors
from server.services.maps import LoadedMap
from server.services.simulations import check_budget, check_trial, run_simulation, run_trial
from server.settings import Settings, get_settings

router = APIRouter(prefix="/maps", tags=["simulations"])


@router.post("/{map_id}/simulations", response_model=SimulationOut,
             responses=errors(404, 413, 422, 429, 503))
async def simulate(body: SimulationIn, request: Request, m: LoadedMap = Depends(loaded_map),
                   services: Services = Depends(get_services), settings: Settings = Depends(get_settings),
                   admin: bool = Depends(is_admin)) -> JSONResponse:
    """Roll out the scenario ``runs`` times (seeds ``seed + k``) with a policy, in the worker pool.

    Bounded by ``runs × max_agents × steps``; beyond the limit the answer is 413. Without the
    token a client (by address) may have ``max_simulations_per_client`` queued or running; 429 beyond.
    """
    horizon = check_budget(m.spec, body.runs, body.steps, settings)
    client = None if admin else (request.client.host if request.client else "unknown")
    result = await services.in_pool(run_simulation, m.spec, body.policy, body.runs, body.seed, horizon,
                                    services.models, client=client, client_limit=settings.max_simulations_per_client)
    # Already plain JSON values: skip re-validating a trajectory of up to a million numbers.
    return JSONResponse({"map": m.id, **result})


@router.post("/{map_id}/trial", response_model=TrialOut, responses=errors(404, 413, 422, 429, 503))
async def trial(body: TrialIn, request: Request, m: LoadedMap = Depends(loaded_map),
                services: Services = Depends(get_services), settings: Settings = Depends(get_settings),
                admin: bool = Depends(is_admin)) -> TrialOut:
    """A site trial (``sim.trial``): every candidate rolled out on this scenario with the same trial
    seeds, and the one to serve here: the best mean R_inf, a later candidate only when it beats
    the pick so far by more than ``margin``. Robots then ask ``/velocities`` with that model.

    Bounded like a simulation, for all candidates together (413 beyond); queued in the same pool
    and under the same per-client limit.
    """
    horizon = check_trial(m.spec, body.candidates, body.runs, body.steps, settings, services.models)
    client = None if admin else (request.client.host if request.client else "unknown")
    result = await services.in_pool(run_trial, m.spec, body.candidates, body.runs, body.seed, horizon, body.margin,
                                    services.models, client=client, client_limit=settings.max_simulations_per_client)
    return TrialOut(map=m.id, **result)

"""``GET /maps/{id}/export``: the map's rule as VDA 5050 zones, a Nav2 route graph + speed mask, or RMF lanes.

The answer is always a zip of the files ``traffic-rules export`` writes (``model.export``), byte for
byte the same for the same options; the VDA 5050 message's ``timestamp`` is the request's time
unless one is given. A timed rule has no single field: it is exported at the ``time`` given (a
snapshot of that phase, said in ``summary.json``), and refused with a 422 naming ``time`` without one;
or, with ``phases=N``, as a phase plan of its whole cycle from ``time`` (default 0): ``phase-KK/``
folders and ``schedule.json``, in seconds at the service clock's steps per second.
"""

from typing import Literal

from fastapi import APIRouter, Depends, Query, Response

from model.export import FORMATS, MAX_PHASES, ExportOptions, PlanError, export, phase_plan, read_rule, zipped
from server.deps import loaded_map
from server.errors import Invalid
from server.schemas import MAX_TIME, ErrorOut
from server.services.maps import LoadedMap
from server.settings import Settings, get_settings

router = APIRouter(prefix="/maps", tags=["exports"])


@router.get("/{map_id}/export", response_class=Response,
            responses={200: {"content": {"application/zip": {}}, "description": "a zip of the format's files"},
                       404: {"model": ErrorOut}, 422: {"model": ErrorOut}})
def get_export(m: LoadedMap = Depends(loaded_map),
               format: Literal[FORMATS] = Query(description="vda5050, nav2 or rmf"),
               block_size: float = Query(1.0, gt=0, le=1000, description="metres per block"),
               max_speed: float = Query(1.0, gt=0, le=100, description="the robots' full speed, m/s"),
               fleet_map_id: str | None = Query(None, max_length=200,
                                                description="VDA 5050 mapId (default the map's name)"),
               timestamp: str | None = Query(None, max_length=40,
                                             pattern=r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z$"),
               time: float | None = Query(None, ge=0, le=MAX_TIME, allow_inf_nan=False, description=(
                   "a timed rule's step (since the map's upload) to export its field at; required for a "
                   "timed rule without phases, ignored by a static one; with phases, the plan's start step")),
               phases: int | None = Query(None, description=(
                   f"a timed rule's whole cycle as a phase plan of this many equal windows (2 to min(period, "
                   f"{MAX_PHASES})), each exported at its middle step: phase-KK/ folders and schedule.json")),
               settings: Settings = Depends(get_settings)) -> Response:
    """The map's rule (its model's, or the baseline's) exported; see docs/EXPORTS.md."""
    options = ExportOptions(block_size=block_size, max_speed=max_speed, map_id=fleet_map_id, timestamp=timestamp)
    if phases is not None:
        try:
            files = phase_plan(m.world, m.policy, format, options, phases=phases, start=time or 0.0,
                               seconds_per_step=1 / settings.steps_per_second, rule=m.model_id or "baseline")
        except PlanError as err:
            raise Invalid([({"start": "time"}.get(err.field, err.field), str(err))]) from None
        return _zip(files, f"{m.spec.name}-{format}-{phases}-phases.zip")
    if m.period is not None and time is None:
        # Not the service clock: an export is a file a site installs, so the phase it holds is chosen.
        raise Invalid([("time", f"the map's rule is timed (period {m.period} steps) and has no single field: "
                                "give time, the step to export its field at, or phases for a plan of "
                                "its whole cycle")])
    field = read_rule(m.world, m.policy, rule=m.model_id or "baseline", step=time)  # a loaded map is never mutated
    return _zip(export(field, format, options), f"{m.spec.name}-{format}.zip")


def _zip(files: dict[str, bytes], name: str) -> Response:
    name = name.replace('"', "")
    return Response(zipped(files), media_type="application/zip",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})

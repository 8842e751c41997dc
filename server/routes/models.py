"""``/models``: list, read, upload (multipart ``weights`` + ``sidecar``; validated, never unpickled)."""

from pathlib import Path

from fastapi import APIRouter, Depends, File, Form, UploadFile
from fastapi.concurrency import run_in_threadpool

from model import SIDECAR_FILE, WEIGHTS_FILE
from server.access import strip_server_paths
from server.deps import Services, get_services, is_admin, model_row, require_admin
from server.schemas import ModelOut, errors
from server.services.models import period_of
from server.settings import Settings, get_settings

router = APIRouter(prefix="/models", tags=["models"])


def model_out(row: dict, public_root: Path | None = None) -> ModelOut:
    """The model; with ``public_root`` (callers without the token) its sidecar's absolute paths
    are made relative to that root (a job's model records where its training set lay)."""
    meta = row["meta"] if public_root is None else strip_server_paths(row["meta"], public_root)
    return ModelOut(id=row["id"], name=row["name"], source=row["source"], meta=meta, created=row["created"],
                    period=period_of(row["meta"]))


def _root(admin: bool, settings: Settings) -> Path | None:
    return None if admin else Path(settings.scenarios_root).resolve()


@router.get("")
def list_models(services: Services = Depends(get_services), admin: bool = Depends(is_admin),
                settings: Settings = Depends(get_settings)) -> list[ModelOut]:
    return [model_out(row, _root(admin, settings)) for row in services.models.list()]


@router.get("/{model_id}", responses=errors(404))
def get_model(row: dict = Depends(model_row), admin: bool = Depends(is_admin),
              settings: Settings = Depends(get_settings)) -> ModelOut:
    return model_out(row, _root(admin, settings))


@router.post("", status_code=201, dependencies=[Depends(require_admin)],
             responses=errors(401, 403, 413, 422, 503, 507))
async def upload_model(weights: UploadFile = File(..., description=f"the {WEIGHTS_FILE} file"),
                       sidecar: UploadFile = File(..., description=f"the {SIDECAR_FILE} file"),
                       name: str = Form("", max_length=200, description="a label (default: the id)"),
                       services: Services = Depends(get_services)) -> ModelOut:
    """Register a model after ``model.weights.load`` accepted the pair; 422 names the file and the reason."""
    files = {WEIGHTS_FILE: await weights.read(), SIDECAR_FILE: await sidecar.read()}
    return model_out(await run_in_threadpool(services.models.install, files, name=name))

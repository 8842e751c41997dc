"""``/models``: list, read, upload (multipart ``weights`` + ``sidecar``; validated, never unpickled)."""

from fastapi import APIRouter, Depends, File, Form, UploadFile
from fastapi.concurrency import run_in_threadpool

from model import SIDECAR_FILE, WEIGHTS_FILE
from server.deps import Services, get_services, model_row, require_admin
from server.schemas import ErrorOut, ModelOut

router = APIRouter(prefix="/models", tags=["models"])


def model_out(row: dict) -> ModelOut:
    return ModelOut(id=row["id"], name=row["name"], source=row["source"], meta=row["meta"], created=row["created"])


@router.get("")
def list_models(services: Services = Depends(get_services)) -> list[ModelOut]:
    return [model_out(row) for row in services.models.list()]


@router.get("/{model_id}", responses={404: {"model": ErrorOut}})
def get_model(row: dict = Depends(model_row)) -> ModelOut:
    return model_out(row)


@router.post("", status_code=201, dependencies=[Depends(require_admin)],
             responses={401: {"model": ErrorOut}, 403: {"model": ErrorOut}, 413: {"model": ErrorOut},
                        422: {"model": ErrorOut}})
async def upload_model(weights: UploadFile = File(..., description=f"the {WEIGHTS_FILE} file"),
                       sidecar: UploadFile = File(..., description=f"the {SIDECAR_FILE} file"),
                       name: str = Form("", max_length=200), services: Services = Depends(get_services)) -> ModelOut:
    """Register a model after ``model.weights.load`` accepted the pair; 422 names the file and the reason."""
    files = {WEIGHTS_FILE: await weights.read(), SIDECAR_FILE: await sidecar.read()}
    return model_out(await run_in_threadpool(services.models.install, files, name=name))

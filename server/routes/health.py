"""Liveness and what this server is."""

from fastapi import APIRouter, Depends

from server.deps import Services, get_services

router = APIRouter(prefix="/health", tags=["health"])


@router.get("")
def health(services: Services = Depends(get_services)) -> dict:
    """Always open: the counts show the database answers."""
    return {"status": "ok", "maps": len(services.maps.list()), "models": len(services.models.list()),
            "default_model": services.models.default_id()}

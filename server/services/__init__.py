"""The service layer: what the routes call. No FastAPI here, so it is usable and testable alone."""

from server.services.maps import MapService
from server.services.models import ModelRegistry
from server.services.simulations import run_simulation

__all__ = ["MapService", "ModelRegistry", "run_simulation"]

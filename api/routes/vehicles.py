"""The vehicles this service may upload to: names and descriptions, never their connection strings."""
from __future__ import annotations

from fastapi import APIRouter, Depends

from ..auth import require
from ..deps import SettingsDep
from ..schemas import VehiclePublic

router = APIRouter(prefix="/v1/vehicles", tags=["vehicles"])


@router.get("", response_model=list[VehiclePublic], dependencies=[Depends(require("viewer"))])
def list_vehicles(settings: SettingsDep) -> list[VehiclePublic]:
    # The URLs stay on the server: who may view must not learn where the aircraft are reached.
    return [VehiclePublic(name=v.name, description=v.description) for v in settings.vehicles]

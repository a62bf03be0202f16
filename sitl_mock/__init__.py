"""A mock fixed-wing MAVLink vehicle that stores and flies missions like ArduPlane."""
from .vehicle import MockVehicle, VehicleConfig

__all__ = ["MockVehicle", "VehicleConfig"]

"""A mock fixed-wing MAVLink vehicle that stores and flies missions like ArduPlane."""
from .vehicle import SITL_CALIBRATION, MockVehicle, VehicleConfig

__all__ = ["MockVehicle", "SITL_CALIBRATION", "VehicleConfig"]

"""gcs: minimum-time interception planning for a fixed-wing UAV, MAVLink missions and session logs."""
__version__ = "0.1.0"

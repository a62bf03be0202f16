"""ArduPlane SITL flight harness (see harness.py)."""

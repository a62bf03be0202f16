"""The wind triangle, shared by the planner (timing paths over the ground) and the mission
builder (sizing loiters for the widening a crab angle adds): on a ground course chi, a wind of
W / Va = k blowing toward psi_w gives, with phi = chi - psi_w,

    Vg / Va = k cos(phi) + sqrt(1 - (k sin(phi))^2),   cos(beta) = sqrt(1 - (k sin(phi))^2),

beta being the drift angle between the air velocity and the ground track (docs/planner.md "Wind").
"""
from __future__ import annotations

import numpy as np


def drift_cos(k: float, phi):
    """cos(beta) for wind ratio k at phi = course - wind's toward-direction (float or array)."""
    return np.sqrt(1.0 - (k * np.sin(phi)) ** 2)


def ground_factor(k: float, phi):
    """Vg / Va for wind ratio k at phi = course - wind's toward-direction (float or array)."""
    return k * np.cos(phi) + drift_cos(k, phi)

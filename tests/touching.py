"""The earliest intercept over every touching direction of one minimum-radius circle tangent to a
small airspace: gcs's own search with that one circle added, scanned over the whole circle in
1-degree steps and refined by golden section about the best. A reference for the planner's own
choice of touching directions (gcs/planning/turns.py), not for the search itself."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs.errors import InfeasibleError
from gcs.planning.graph import Problem
from gcs.planning.search import earliest_intercept
from gcs.planning.turns import tangent_circle


def best_touching(prob: Problem, about: tuple, rho: float, name: str) -> float:
    """`about` = (cx, cy, radius, None) of the airspace; inf when no direction gives an intercept."""
    def with_circle(psi: float) -> float:
        try:
            return earliest_intercept(replace(prob, turns=[tangent_circle(about, rho, psi, name, 0)])).time
        except InfeasibleError:
            return math.inf

    grid = np.radians(np.arange(0, 360, 1.0))
    best = min(grid, key=with_circle)
    a, b = best - math.radians(1), best + math.radians(1)
    g = (math.sqrt(5) - 1) / 2
    for _ in range(30):
        c, d = b - g * (b - a), a + g * (b - a)
        a, b = (a, d) if with_circle(c) < with_circle(d) else (c, b)
    return with_circle((a + b) / 2)

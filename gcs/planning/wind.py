"""A steady wind: ground speeds, flight times over ground lines and ground circles, the radius rule.

Paths stay ground lines and ground circles (what ArduPlane's L1 controller tracks); the
aircraft flies them at true airspeed Va through an air mass moving at W towards psi_w. On a
ground course chi the wind triangle gives the ground speed

    Vg(chi) = W cos(chi - psi_w) + sqrt(Va^2 - (W sin(chi - psi_w))^2),

and an arc of radius r from course chi0 to chi1 takes r |int dchi / Vg|, in closed form with
the incomplete elliptic integral of the second kind (phi = chi - psi_w, k = W / Va; scipy's
ellipeinc(phi, k^2)):

    int dphi / Vg = (Va E(phi, k) - W sin phi) / (Va^2 - W^2).

The planner compares costs, not times: a piece's cost is Va times its flight time (the
still-air length of the same duration), so with no wind every cost is the length itself,
computed by the same expressions as before, and V_P T stays the budget at time T.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ellipeinc

from gcs.airmass import ground_factor

RULE = "R_min ((Va + W) / Va)^2"


@dataclass(frozen=True)
class Wind:
    """A wind as a fraction of the airspeed, so it scales with the plane's speeds."""

    ratio: float  # W / Va, in [0, 1)
    toward: float  # psi_w: radians counter-clockwise from +x, where the wind blows to

    def ground_factor(self, chi):
        """Vg / Va on ground course chi (float or array)."""
        g = ground_factor(self.ratio, np.asarray(chi, dtype=float) - self.toward)
        return float(g) if g.ndim == 0 else g

    def _course_integral(self, phi):
        # Va times int_0^phi dphi' / Vg(phi'), per unit radius
        k = self.ratio
        return (ellipeinc(phi, k * k) - k * np.sin(phi)) / (1.0 - k * k)

    def course_integral(self, chi):
        """Va int_0^(chi - psi_w) dphi / Vg per unit radius: an arc's cost is r d times its
        difference between the arc's end and start courses (unwrapped)."""
        return self._course_integral(np.asarray(chi, dtype=float) - self.toward)

    def turn(self) -> float:
        """The cost of a whole turn per unit radius, from any start: 4 E(k) / (1 - k^2)."""
        return float(self._course_integral(2 * math.pi) - self._course_integral(0.0))

    def arc_cost(self, r, heading0, d, sweep):
        """Va x time of a ground arc: radius r, starting course heading0, direction d, sweep >= 0
        (floats or broadcastable arrays)."""
        if all(isinstance(v, (float, int)) for v in (r, heading0, d, sweep)):
            # one arc (the root finders' trials): scalar maths, without array overhead
            k = self.ratio
            phi0 = heading0 - self.toward
            phi1 = phi0 + d * sweep
            e = float(ellipeinc(phi1, k * k)) - float(ellipeinc(phi0, k * k))
            return r * d * (e - k * (math.sin(phi1) - math.sin(phi0))) / (1.0 - k * k)
        phi0 = np.asarray(heading0, dtype=float) - self.toward
        phi1 = phi0 + np.asarray(d) * np.asarray(sweep)
        out = np.asarray(r) * np.asarray(d) * (self._course_integral(phi1) - self._course_integral(phi0))
        return float(out) if np.ndim(out) == 0 else out

    def line_cost(self, length, heading):
        """Va x time of a ground line of this length and course."""
        out = np.asarray(length) / self.ground_factor(heading)
        return float(out) if np.ndim(out) == 0 else out

    def radius_factor(self) -> float:
        """The flyable ground circle's radius over the still-air R_min: ((Va + W) / Va)^2.

        At the highest ground speed on a ground circle, Va + W, the bank it needs is
        tan(bank) = Vg^2 / (g r); it stays within the still-air bank at R_min (tan = Va^2 / (g R_min))
        when r >= R_min ((Va + W) / Va)^2."""
        return (1.0 + self.ratio) ** 2


def wind_of(speed: float, toward: float, airspeed: float) -> Wind | None:
    """The planner's wind for a wind speed and airspeed in the same units; None in still air."""
    if speed <= 0:
        return None
    return Wind(speed / airspeed, toward % (2 * math.pi))


# --- costs of path pieces: the length when there is no wind -------------------------

def arc_cost(wind: Wind | None, r, heading0, d, sweep):
    if wind is None:
        return r * sweep
    return wind.arc_cost(r, heading0, d, sweep)


def line_cost(wind: Wind | None, length, heading):
    if wind is None:
        return length
    return wind.line_cost(length, heading)


def piece_cost(wind: Wind | None, piece) -> float:
    """Va x flight time of one Arc or Line (its length with no wind). Scalar maths: the root
    finders call this for every trial path."""
    if wind is None:
        return piece.length
    if hasattr(piece, "circle"):
        c = piece.circle
        return wind.arc_cost(float(c.r), float(piece.start_heading), int(c.d), float(piece.sweep))
    if piece.length == 0:
        return 0.0
    return piece.length / float(ground_factor(wind.ratio, piece.heading - wind.toward))


def path_cost(wind: Wind | None, pieces) -> float:
    return sum(piece_cost(wind, p) for p in pieces)

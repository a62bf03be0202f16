"""What the planner must know about the aircraft it plans for: `VehicleLimits`.

Built by the vehicle profiles (`gcs.mavlink.profiles.Profile.limits`) and passed to
`plan_scenario(..., limits=...)`, so planning knows the aircraft without importing
MAVLink. None in a field means "no limit known".
"""
from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

# The airframe's turn (docs/mavlink.md "Turn deficit"), as the operator measured it; unset: a
# coordinated turn, ArduPlane's NAVL1_PERIOD, no roll limit checked. One declaration for every
# model that carries them (upload options, a configured vehicle).
AIRFRAME_OPTIONS = ("turn_gain", "l1_period_s", "roll_limit_deg")  # build_mission's names
TurnGain = Annotated[float | None, Field(ge=0.3, le=1.0, description="lateral acceleration the airframe achieves "
                                         "over g tan(roll) (measured); below 1 loiters are commanded tighter")]
L1Period = Annotated[float | None, Field(ge=1.0, le=60.0, description="the vehicle's NAVL1_PERIOD")]
RollLimit = Annotated[float | None, Field(ge=5.0, le=89.0, description="the vehicle's ROLL_LIMIT_DEG: missions "
                                          "with turns needing more bank are refused")]


def airframe_of(options: Any) -> dict[str, float]:
    """The airframe options set on `options` (any object with those attributes), by build_mission's names."""
    return {k: v for k in AIRFRAME_OPTIONS if (v := getattr(options, k)) is not None}


def turn_limits(airframe: dict[str, float], scenario: Any) -> dict[str, float]:
    """The planning limits' airframe arguments (`Profile.limits` / `upload_limits`): the turn gain and
    NAVL1_PERIOD, with the scenario's true airspeed when the airframe turns short (the limits then
    carry the loiter widening)."""
    out = {k: v for k, v in airframe.items() if k in ("turn_gain", "l1_period_s")}
    return {**out, "speed_mps": scenario.airspeed_mps()} if out.get("turn_gain", 1.0) < 1.0 else out


class RadiusStep(BaseModel):
    """Loiter radii up to `up_to_m` are stored in whole multiples of `step_m`."""

    model_config = ConfigDict(frozen=True)
    step_m: float = Field(gt=0)
    up_to_m: float = Field(gt=0)


class VehicleLimits(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    profile: str
    loiter_radius_steps: tuple[RadiusStep, ...] | None = Field(
        None, description="how loiter radii are stored, finest first; None = any radius is stored as sent")
    loiter_radius_scale: float = Field(
        1.0, gt=0, description="flown / commanded loiter radius at the planned altitude (ArduPlane: EAS2TAS^2 "
        "unless NAVL1_LIM_BANK > 0)")
    loiter_widening_m2: float = Field(
        0.0, ge=0, description="c of the airframe's turn deficit: a loiter flown at R (after the scale) settles at "
        "(R + sqrt(R^2 + 4c)) / 2 (docs/mavlink.md \"Turn deficit\"); 0 = on its circle")
    mission_items: int | None = Field(None, gt=0, description="mission items the vehicle stores, home included")
    fence_items: int | None = Field(None, gt=0, description="fence items the vehicle stores (a circle is one, "
                                    "a polygon one per vertex)")
    fence_bytes: int | None = Field(None, gt=0, description="bytes of fence storage (ArduPilot: a polygon takes "
                                    "2 + 8 per vertex, a circle 13, the fence 5 more)")
    airspeed_min_mps: float | None = Field(None, gt=0, description="AIRSPEED_MIN")
    airspeed_max_mps: float | None = Field(None, gt=0, description="AIRSPEED_MAX")

    @property
    def max_loiter_radius_m(self) -> float | None:
        return self.loiter_radius_steps[-1].up_to_m if self.loiter_radius_steps else None

    def storable_radius(self, radius_m: float) -> bool:
        """Whether a loiter radius (metres, either sign) is stored exactly."""
        r = abs(radius_m)
        if r == 0 or not math.isfinite(r):
            return False
        if self.loiter_radius_steps is None:
            return True
        for s in self.loiter_radius_steps:
            if r <= s.up_to_m:
                return math.isclose(r / s.step_m, round(r / s.step_m), rel_tol=0, abs_tol=1e-9)
        return False

    def planned_radius(self, radius_m: float) -> float | None:
        """The smallest radius >= radius_m (metres, flown) that the vehicle flies as a stored loiter.

        The vehicle flies a commanded radius times `loiter_radius_scale`, so the flown radius is
        scale x (a storable radius), widened by `loiter_widening_m2`. None when even the largest
        storable radius is too small; radius_m itself when any radius is stored as sent.
        """
        if self.loiter_radius_steps is None:
            return radius_m
        k, c = self.loiter_radius_scale, self.loiter_widening_m2
        # the scaled radius that settles at radius_m: r0 = r - c / r
        commanded = (radius_m - c / radius_m) / k if radius_m > 0 else radius_m / k
        for s in self.loiter_radius_steps:
            # a hair below a step counts as on it: 150.0000000001 m must not become 151 m
            n = math.ceil(commanded / s.step_m - 1e-9)
            if n * s.step_m <= s.up_to_m + 1e-9:
                r0 = n * s.step_m * k
                return max(radius_m, 0.5 * (r0 + math.sqrt(r0 * r0 + 4.0 * c)))
        return None

    def note(self) -> str:
        """One line for a plan's `notes`: which limits it was planned for."""
        parts = []
        if self.loiter_radius_steps:
            steps = ", ".join(f"{s.step_m:g} m steps to {s.up_to_m:,.0f} m" for s in self.loiter_radius_steps)
            parts.append(f"loiter radii stored in {steps}, flown x{self.loiter_radius_scale:.4f}")
        else:
            parts.append("loiter radii stored as sent")
        if self.mission_items:
            parts.append(f"{self.mission_items} mission items")
        if self.fence_items:
            parts.append(f"{self.fence_items} fence items")
        lo, hi = self.airspeed_min_mps, self.airspeed_max_mps
        if lo is not None or hi is not None:
            parts.append(f"airspeed {'' if lo is None else f'{lo:g}'}..{'' if hi is None else f'{hi:g}'} m/s")
        else:
            parts.append("airspeed not bounded")
        return f"planned for the {self.profile} vehicle's limits: " + "; ".join(parts)

    def airspeed_issue(self, speed_mps: float) -> str | None:
        """Why the vehicle would not hold this airspeed, or None if it would."""
        lo, hi = self.airspeed_min_mps, self.airspeed_max_mps
        if lo is not None and speed_mps < lo:
            return f"{speed_mps:g} m/s is below the vehicle's AIRSPEED_MIN of {lo:g} m/s"
        if hi is not None and speed_mps > hi:
            return f"{speed_mps:g} m/s is above the vehicle's AIRSPEED_MAX of {hi:g} m/s"
        return None

"""The target estimate: a constant-velocity Kalman filter on a local plane, adaptive to manoeuvres.

State x = [e, n, ve, vn] (metres, m/s) on a stereographic plane about the first fix.
Motion: constant velocity driven by white acceleration noise of spectral density q
(m^2/s^3), so over dt the process noise per axis is q [[dt^3/3, dt^2/2], [dt^2/2, dt]]
(Bar-Shalom, Li & Kirubarajan, "Estimation with Applications to Tracking", 6.2.2).
Measurement: the fix's position with variance sigma^2 on each axis.

Manoeuvres: every update's normalised innovation squared (NIS = y' S^-1 y) is chi-square
with 2 degrees of freedom while the target flies straight. When one NIS, or the sum of
the last `window` NIS, exceeds its chi-square gate, the target is manoeuvring: the update
is redone from the same prior with the process noise multiplied by `boost`, and the
boost is kept for `hold_s` after the last gate crossing (the adjustable-process-noise
scheme of the same book, 11.2). filterpy is not used: it is unmaintained and not in this
environment's package cache; the filter is twenty lines of numpy.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from gcs.frame import GEOD, Frame
from gcs.live.observations import Observation

H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])


def chi2_quantile_even(p: float, dof: int) -> float:
    """The p-quantile of chi-square with an even number of degrees of freedom (closed-form CDF)."""
    if dof <= 0 or dof % 2:
        raise ValueError(f"dof must be a positive even number, got {dof}")

    def cdf(x: float) -> float:
        h, term, total = x / 2.0, 1.0, 1.0
        for i in range(1, dof // 2):
            term *= h / i
            total += term
        return 1.0 - math.exp(-h) * total

    lo, hi = 0.0, 10.0 * dof + 100.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Predicted:
    """The target at time t: plane position and velocity, their covariance, and lat/lon/course."""

    t: float
    x: np.ndarray  # e, n, ve, vn
    P: np.ndarray
    lat: float
    lon: float
    heading_deg: float  # compass course
    speed_mps: float

    @property
    def position_sigma_m(self) -> float:
        """Root of the larger eigenvalue of the position covariance."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.P[:2, :2]))))


@dataclass
class FilterOptions:
    q: float = 0.02  # m^2/s^3: a target flying straight, gusts and small corrections
    # While manoeuvring q = 2 m^2/s^3: velocity may change by about 1.4 m/s in a second, what a
    # rate-one turn at 25 m/s (1.3 m/s^2) or a brisk speed change needs.
    boost: float = 100.0
    hold_s: float = 5.0
    gate_p: float = 0.999  # one false alarm in a thousand fixes per test
    window: int = 3
    initial_speed_sigma_mps: float = 50.0  # velocity uncertainty when the first fix has no velocity
    default_sigma_m: float = 10.0


class TargetEstimate:
    """Kalman filter of the target's plane state; `update` with fixes, `predict` at any time."""

    def __init__(self, first: Observation, options: FilterOptions | None = None, frame: Frame | None = None):
        self.opt = options or FilterOptions()
        self.frame = frame or Frame.stereographic(first.lat, first.lon, 0.0)
        self.t = first.time
        e, n = self._en(first)
        r = self._sigma(first) ** 2
        v = self.opt.initial_speed_sigma_mps ** 2
        ve = vn = 0.0
        if first.heading_deg is not None and first.speed_mps is not None:
            th = self.frame.plane_angle(first.lat, first.lon, first.heading_deg)
            ve, vn = first.speed_mps * math.cos(th), first.speed_mps * math.sin(th)
            v = max(first.speed_mps * 0.2, 2.0) ** 2
        self.x = np.array([e, n, ve, vn])
        self.P = np.diag([r, r, v, v])
        self.updates = 1
        self.nis: float | None = None
        self._recent: deque[float] = deque(maxlen=self.opt.window)
        self.manoeuvre_until = -math.inf
        self.manoeuvres = 0  # gate crossings
        self._gate1 = chi2_quantile_even(self.opt.gate_p, 2)
        self._gate_n = chi2_quantile_even(self.opt.gate_p, 2 * self.opt.window)

    def _en(self, obs: Observation) -> tuple[float, float]:
        e, n = self.frame.forward(obs.lat, obs.lon)
        return float(e), float(n)

    def _sigma(self, obs: Observation) -> float:
        return obs.sigma_m or self.opt.default_sigma_m

    def manoeuvring(self, t: float) -> bool:
        return t < self.manoeuvre_until

    def _prior(self, dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
        F, Q = _transition(dt, q)
        return F @ self.x, F @ self.P @ F.T + Q

    def update(self, obs: Observation) -> bool:
        """Fuse a fix newer than the estimate; True if it showed a manoeuvre."""
        dt = obs.time - self.t
        if dt <= 0:
            raise ValueError(f"observation at {obs.time} is not newer than the estimate ({self.t})")
        z = np.array(self._en(obs))
        R = np.eye(2) * self._sigma(obs) ** 2
        boosted = self.manoeuvring(obs.time)
        q = self.opt.q * (self.opt.boost if boosted else 1.0)
        x, P, y, S, nis = self._innovate(dt, q, z, R)
        self._recent.append(nis)
        crossing = nis > self._gate1 or (len(self._recent) == self._recent.maxlen
                                         and sum(self._recent) > self._gate_n)
        if crossing:
            self.manoeuvres += 1
            self.manoeuvre_until = obs.time + self.opt.hold_s
            self._recent.clear()
            if not boosted:
                x, P, y, S, _ = self._innovate(dt, self.opt.q * self.opt.boost, z, R)
        K = P @ H.T @ np.linalg.inv(S)
        self.x = x + K @ y
        I_KH = np.eye(4) - K @ H
        self.P = I_KH @ P @ I_KH.T + K @ R @ K.T  # Joseph form: stays symmetric positive definite
        self.t = obs.time
        self.nis = nis
        self.updates += 1
        return crossing

    def _innovate(self, dt, q, z, R):
        x, P = self._prior(dt, q)
        y = z - H @ x
        S = H @ P @ H.T + R
        return x, P, y, S, float(y @ np.linalg.solve(S, y))

    def predict(self, t: float, nominal: bool = False) -> Predicted:
        """The state at `t` (before or after the last fix), with the process noise of the moment
        (boosted while manoeuvring), or the nominal one: the spread of a target that flies on
        as estimated, without a manoeuvre to come."""
        q = self.opt.q * (self.opt.boost if self.manoeuvring(self.t) and not nominal else 1.0)
        x, P = self._prior(t - self.t, q)
        lat, lon = self.frame.latlon((x[0], x[1]))
        speed = float(math.hypot(x[2], x[3]))
        # Course on the ground: step along the plane velocity and measure the compass bearing.
        lat2, lon2 = self.frame.latlon((x[0] + x[2], x[1] + x[3]))
        az, _, _ = GEOD.inv(lon, lat, lon2, lat2)
        return Predicted(t, x, P, lat, lon, float(az % 360.0), speed)


def _transition(dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the constant-velocity model over dt (Q grows with |dt|, backwards too)."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    a = abs(dt)
    q11, q12, q22 = q * a ** 3 / 3.0, q * a ** 2 / 2.0, q * a
    Q = np.array([[q11, 0, q12, 0], [0, q11, 0, q12], [q12, 0, q22, 0], [0, q12, 0, q22]])
    return F, Q

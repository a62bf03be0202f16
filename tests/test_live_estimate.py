"""The target estimate against closed-form cases, and its manoeuvre adaptation."""
import math

import numpy as np
import pytest

from gcs.frame import Frame
from gcs.live.estimate import FilterOptions, TargetEstimate, chi2_quantile_even
from gcs.live.observations import Observation

FRAME = Frame.stereographic(23.7, 90.4, 0.0)


def fix(t, e, n, sigma=10.0):
    lat, lon = FRAME.latlon((e, n))
    return Observation(time=t, lat=lat, lon=lon, sigma_m=sigma)


def test_chi2_quantiles_match_tables():
    assert chi2_quantile_even(0.99, 2) == pytest.approx(9.2103, abs=1e-3)
    assert chi2_quantile_even(0.99, 6) == pytest.approx(16.8119, abs=1e-3)
    assert chi2_quantile_even(0.95, 4) == pytest.approx(9.4877, abs=1e-3)


def test_noise_free_straight_line_converges_to_exact_velocity():
    ve, vn = 12.0, -7.5
    est = TargetEstimate(fix(0.0, 0.0, 0.0, sigma=0.01), FilterOptions(q=1e-6), frame=FRAME)
    for k in range(1, 40):
        est.update(fix(float(k), ve * k, vn * k, sigma=0.01))
    assert est.x[2] == pytest.approx(ve, abs=1e-3) and est.x[3] == pytest.approx(vn, abs=1e-3)
    p = est.predict(60.0)  # 21 s ahead of the last fix
    assert p.x[0] == pytest.approx(ve * 60, abs=0.05) and p.x[1] == pytest.approx(vn * 60, abs=0.05)
    assert p.speed_mps == pytest.approx(math.hypot(ve, vn), abs=1e-3)
    assert p.heading_deg == pytest.approx((90 - math.degrees(math.atan2(vn, ve))) % 360, abs=0.05)
    assert est.manoeuvres == 0


def test_static_target_covariance_is_least_squares_closed_form():
    """q = 0 and an uninformative velocity prior: the filter is the least-squares line fit,
    whose covariance at the last time is sigma^2 [1/n + (t_n - tbar)^2 / Sxx] for position
    and sigma^2 / Sxx for velocity."""
    sigma, rng = 10.0, np.random.default_rng(4)
    times = np.arange(0.0, 20.0, 1.0)
    est = TargetEstimate(fix(0.0, *rng.normal(0, sigma, 2), sigma), FilterOptions(q=0.0, initial_speed_sigma_mps=1e5,
                                                                                 gate_p=1 - 1e-12), frame=FRAME)
    for t in times[1:]:
        est.update(fix(float(t), *rng.normal(0, sigma, 2), sigma))
    n, tbar = len(times), times.mean()
    sxx = float(((times - tbar) ** 2).sum())
    tn = times[-1]
    assert est.P[0, 0] == pytest.approx(sigma ** 2 * (1 / n + (tn - tbar) ** 2 / sxx), rel=1e-6)
    assert est.P[2, 2] == pytest.approx(sigma ** 2 / sxx, rel=1e-6)
    assert est.P[0, 2] == pytest.approx(sigma ** 2 * (tn - tbar) / sxx, rel=1e-6)
    assert est.P[0, 1] == pytest.approx(0.0, abs=1e-9)


def _turning_track(boost, seed=1):
    """20 m/s east, then a 60 degree left turn at 3 deg/s from t = 30 s; 10 m noise at 1 Hz."""
    rng = np.random.default_rng(seed)
    e = n = 0.0
    psi = 0.0
    est = None
    flagged, errors = [], []
    for k in range(0, 61):
        t = float(k)
        if k > 0:
            if 30 <= k < 50:
                psi += math.radians(3.0)
            e += 20 * math.cos(psi)
            n += 20 * math.sin(psi)
        f = fix(t, e + rng.normal(0, 10), n + rng.normal(0, 10))
        if est is None:
            est = TargetEstimate(f, FilterOptions(boost=boost), frame=FRAME)
        elif est.update(f):
            flagged.append(k)
        if k >= 35:
            errors.append(math.hypot(est.x[2] - 20 * math.cos(psi), est.x[3] - 20 * math.sin(psi)))
    return flagged, errors


def test_manoeuvre_is_detected_and_the_filter_adapts():
    flagged, errors = _turning_track(boost=400.0)
    _, errors_fixed = _turning_track(boost=1.0)
    assert flagged and 30 < flagged[0] <= 40  # found during the turn, not before
    assert errors[-1] < 3.0  # 11 s after the turn the velocity is back
    rms, rms_fixed = (float(np.sqrt(np.mean(np.square(e)))) for e in (errors, errors_fixed))
    assert rms < 0.6 * rms_fixed  # and it followed the turn: without the boost it lags (about half)


def test_update_refuses_an_older_fix():
    est = TargetEstimate(fix(10.0, 0, 0), frame=FRAME)
    with pytest.raises(ValueError, match="not newer"):
        est.update(fix(9.0, 0, 0))

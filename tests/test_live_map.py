"""The map page's live layer in headless Chromium: a running interception's plan, track and target estimate.

Needs chromium and chromedriver, as tests/test_map_page.py (skips without them).
"""
from __future__ import annotations

import math
import re

import httpx

from live_cases import HOME, ICAO, offset
from sitl_mock import MockVehicle
from sitl_mock.traffic import TargetScript
from test_api_e2e import _gcs, server, vehicles
from test_map_page import browser, pytestmark, wait_for  # noqa: F401 (the fixture and the skip)


def test_the_map_follows_an_interception_with_the_targets_estimate(tmp_path, browser):  # noqa: F811
    from selenium.webdriver.common.by import By

    auth = str(tmp_path / "auth.json")
    token = _gcs("token", "add", "--role", "operator", "--auth-file", auth).splitlines()[-1]
    bearer = {"Authorization": f"Bearer {token}"}
    lat, lon = offset(3000.0, 2500.0)
    script = TargetScript(lat, lon, 270.0, 12.0, noise_m=10.0, latency_s=1.0, icao=ICAO, alt_m=100.0)
    with MockVehicle("udpin:127.0.0.1:0", home=HOME, speedup=2.0, target=script, seed=4) as v, \
            server(tmp_path / "data", args=("--auth-file", auth),
                   GCS_VEHICLES=vehicles(mock=f"udpout:127.0.0.1:{v.port}")) as srv:
        r = httpx.post(f"{srv.url}/v1/intercepts", headers=bearer, timeout=30,
                       json={"vehicle": "mock", "target": {"adsb_icao": f"{ICAO:X}"}})
        assert r.status_code == 201, r.text
        iid = r.json()["id"]

        browser.get(f"{srv.url}/")
        css = lambda sel: browser.find_elements(By.CSS_SELECTOR, sel)  # noqa: E731
        browser.find_element(By.ID, "token").send_keys(token)
        browser.find_element(By.ID, "token-use").click()
        wait_for("the intercept in the list", lambda: css(f"#intercepts li[data-id='{iid}']"))[0].click()

        updates = lambda: int(browser.find_element(By.ID, "estimate").get_attribute("data-updates") or 0)  # noqa
        first = wait_for("the target's estimate", lambda: updates() >= 3 and updates())
        for cls in ("gcs-estimate", "gcs-estimate-ellipse", "gcs-estimate-velocity"):
            assert len(css(f"path.{cls}")) == 1, cls
        wait_for("the mission's plan", lambda: css("path.gcs-path"))
        wait_for("the vehicle's track", lambda: css("path.gcs-track"))
        wait_for("more estimates", lambda: updates() > first)

        # The ellipse is the 95 % one of the sigma the page states; the arrow is 30 s of the velocity.
        sigma = float(re.search(r"σ (\d+) m", browser.find_element(By.ID, "estimate").text).group(1))
        got = browser.execute_script("""
            const c = estimate.marker.getLatLng();
            const ring = estimate.ellipse.getLatLngs()[0].map((p) => map.distance(c, p));
            const arrow = estimate.velocity.getLatLngs();
            return [Math.max(...ring), map.distance(arrow[0], arrow[1])];""")
        assert abs(got[0] / math.sqrt(5.991) - sigma) <= 0.6 + 0.01 * sigma, (got, sigma)
        assert abs(got[1] / 30.0 - 12.0) < 4.0  # about the target's 12 m/s
        assert "flying" in browser.find_element(By.ID, "intercept-facts").text
        browser.save_screenshot(str(tmp_path / "live-map.png"))

        browser.find_element(By.ID, "intercept-abort").click()
        wait_for("the abort", lambda: "aborted" in browser.find_element(By.ID, "intercept-facts").text, timeout=60)
        state = httpx.get(f"{srv.url}/v1/intercepts/{iid}", headers=bearer, timeout=10).json()
        assert state["phase"] == "aborted"

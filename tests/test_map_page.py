"""The map page in a real headless Chromium, against `gcs serve` with tokens and the mock vehicle.

Needs Debian's chromium and chromium-driver (.ci/run installs them); skips without them.
The screenshot is kept under the test's tmp dir (docs/img/map.png is one of these).
"""
from __future__ import annotations

import json
import shutil
import time

import httpx
import pytest

from sitl_mock import MockVehicle
from test_api_e2e import BANGLADESH_HOME, EXAMPLES, _gcs, scenario, server, vehicles

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER),
                                reason="needs chromium and chromedriver (apt-get install chromium chromium-driver)")


@pytest.fixture
def browser(tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path / 'chromium-profile'}", "--window-size=1400,900"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


def wait_for(what, check, timeout=60.0):
    deadline = time.monotonic() + timeout
    while True:
        got = check()
        if got:
            return got
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def test_map_page_draws_the_plan_and_the_live_track(tmp_path, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    auth = str(tmp_path / "auth.json")
    token = _gcs("token", "add", "--role", "operator", "--auth-file", auth).splitlines()[-1]
    bearer = {"Authorization": f"Bearer {token}"}
    lat, lon, alt = map(float, BANGLADESH_HOME.split(","))
    with MockVehicle("udpin:127.0.0.1:0", home=(lat, lon, alt), speedup=40) as vehicle, \
            server(tmp_path / "data", args=("--auth-file", auth),
                   GCS_VEHICLES=vehicles(mock=f"udpout:127.0.0.1:{vehicle.port}")) as srv:
        plan = httpx.post(f"{srv.url}/v1/plans", json=scenario("bangladesh"), headers=bearer, timeout=60).json()
        assert plan["status"] == "ok"
        assert httpx.get(f"{srv.url}/static/map.js", timeout=10).status_code == 200  # public, no token

        browser.get(f"{srv.url}/")
        css = lambda sel: browser.find_elements(By.CSS_SELECTOR, sel)  # noqa: E731
        msg = wait_for("the 401 message", lambda: browser.find_element(By.ID, "message").text)
        assert "token" in msg.lower()
        assert not css("path.gcs-airspace")  # nothing is drawn without a token
        browser.find_element(By.ID, "token").send_keys(token)
        browser.find_element(By.ID, "token-use").click()
        wait_for("the plan's features", lambda: css("path.gcs-segment"))
        assert browser.execute_script("return sessionStorage.getItem('gcs-token')") == token

        # Every feature of the plan is on the map, as many as the plan has.
        with_latlon = [s for s in plan["segments"] if s.get("start_latlon")]
        counts = {cls: len(css(f"path.{cls}")) for cls in ("gcs-airspace", "gcs-margin", "gcs-path", "gcs-segment",
                                                          "gcs-target", "gcs-exit", "gcs-loiter", "gcs-intercept")}
        assert counts == {"gcs-airspace": 2, "gcs-margin": 2, "gcs-path": 1, "gcs-segment": len(with_latlon),
                          "gcs-target": 1, "gcs-exit": 1, "gcs-loiter": 1, "gcs-intercept": 1}
        assert len(css("path.leaflet-interactive")) >= sum(counts.values()) - 1  # the path itself is not
        land = browser.execute_script(
            "return document.querySelectorAll('path:not(.leaflet-interactive)').length")
        assert land >= 10  # the coastline and the graticule
        assert browser.find_element(By.ID, "plan-title").text == "bangladesh"
        assert plan["route"] in browser.find_element(By.ID, "plan-facts").text

        # Hovering a segment names its l-index and length.
        seg = next(s for s in with_latlon if s["type"] == "line" and s["length"] > 50_000)
        index = with_latlon.index(seg)
        ActionChains(browser).move_to_element(css("path.gcs-segment")[index]).perform()
        tooltip = wait_for("the segment's tooltip", lambda: css(".leaflet-tooltip:not(.gcs-label)"))[0].text
        assert f"ℓ{seg['ell']} = {seg['length'] / 1000:.1f} km" in tooltip, tooltip

        # An upload with start from the page's form; the track grows while the mock flies.
        assert browser.find_element(By.ID, "vehicle").get_attribute("value") == "mock"  # from GET /v1/vehicles
        browser.find_element(By.ID, "start").click()
        track = browser.find_element(By.ID, "track")
        track.clear()
        track.send_keys("12")
        browser.find_element(By.CSS_SELECTOR, "#upload-form button").click()
        points = lambda: int(browser.find_element(By.ID, "track-count").get_attribute("data-points") or 0)  # noqa
        first = wait_for("positions on the map", lambda: points() >= 5 and points())
        d_first = len(css("path.gcs-track")[0].get_attribute("d"))
        time.sleep(2.0)
        second = wait_for("more positions", lambda: points() > first and points())
        assert second > first and len(css("path.gcs-track")[0].get_attribute("d")) > d_first
        assert len(css("path.gcs-vehicle")) == 1
        ActionChains(browser).move_by_offset(0, 0).perform()

        stage = wait_for("the upload's end", lambda: browser.find_element(By.ID, "stage").text.startswith(
            ("done", "failed")) and browser.find_element(By.ID, "stage").text, timeout=90)
        assert stage.startswith("done") and "verified" in stage and "started" in stage, stage
        uploads = httpx.get(f"{srv.url}/v1/plans/{plan['id']}/uploads", headers=bearer, timeout=10).json()
        assert [u["state"] for u in uploads] == ["done"]
        assert browser.find_element(By.CSS_SELECTOR, "#uploads li .state-done").text.startswith(
            f"{uploads[0]['items_acked']} items")
        shot = tmp_path / "map.png"
        browser.save_screenshot(str(shot))
        assert shot.stat().st_size > 20_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        print(f"screenshot: {shot}")

        # The form plans a pasted scenario; a bad one is refused with the field named.
        browser.find_element(By.CSS_SELECTOR, "#new-box summary").click()
        bad = scenario("bangladesh")
        bad["pursuer"]["lat"] = 100
        for doc in (bad, scenario("bangladesh")):
            browser.execute_script("document.getElementById('scenario').value = arguments[0]", json.dumps(doc))
            browser.find_element(By.ID, "mode").send_keys("avoid")
            browser.find_element(By.CSS_SELECTOR, "#plan-form button").click()
            if doc is bad:
                msg = wait_for("the 422", lambda: "422" in browser.find_element(By.ID, "message").text
                               and browser.find_element(By.ID, "message").text)
                assert "pursuer.lat" in msg, msg
        wait_for("the new plan in the list", lambda: len(css("#plans li")) == 2)
        wait_for("the new plan selected", lambda: "selected" in css("#plans li")[0].get_attribute("class"))
        assert "planned" in browser.find_element(By.ID, "message").text
        total = httpx.get(f"{srv.url}/v1/plans", headers=bearer, timeout=10).json()["items"]
        assert len(total) == 2 and total[1]["id"] == css("#plans li")[0].get_attribute("data-id")
        assert total[1]["route"] in browser.find_element(By.ID, "plan-facts").text


def test_map_page_draws_polygon_zones(tmp_path, browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    zones_dir = EXAMPLES / "zones"
    body = {**json.loads((zones_dir / "dhaka.json").read_text()),
            "zones": json.loads((zones_dir / "dhaka-zones.geojson").read_text())}
    auth = str(tmp_path / "auth.json")
    token = _gcs("token", "add", "--role", "planner", "--auth-file", auth).splitlines()[-1]
    with server(tmp_path / "data", args=("--auth-file", auth)) as srv:
        plan = httpx.post(f"{srv.url}/v1/plans", json=body, headers={"Authorization": f"Bearer {token}"},
                          timeout=120).json()
        assert plan["status"] == "ok", plan
        browser.get(f"{srv.url}/")
        css = lambda sel: browser.find_elements(By.CSS_SELECTOR, sel)  # noqa: E731
        browser.find_element(By.ID, "token").send_keys(token)
        browser.find_element(By.ID, "token-use").click()
        wait_for("the plan's features", lambda: css("path.gcs-segment"))
        polygons = [a for a in plan["airspaces"] if a.get("polygon_latlon")]
        assert len(css("path.gcs-airspace")) == len(plan["airspaces"])
        assert len(css("path.gcs-polygon")) == len(polygons) > 0
        assert len(css("path.gcs-margin")) == len(plan["airspaces"]) - len(polygons)  # circles only
        assert len(css("path.gcs-ignored")) == len(plan["ignored_airspaces"]) == 3
        # a polygon's tooltip names it, with its vertical limits from the scenario
        first = next(i for i, a in enumerate(plan["airspaces"]) if a.get("polygon_latlon"))
        name = plan["airspaces"][first]["name"]
        index = [a["name"] for a in plan["airspaces"] if a.get("polygon_latlon")].index(name)
        ActionChains(browser).move_to_element(css("path.gcs-polygon")[index]).perform()
        tip = wait_for("the zone's tooltip", lambda: [t.text for t in css(".leaflet-tooltip:not(.gcs-label)")
                                                       if name in t.text])
        assert "AMSL" in tip[0] or "AGL" in tip[0], tip

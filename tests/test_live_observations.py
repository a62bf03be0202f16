"""Target observations: files, ADS-B messages, and the gate that drops bad fixes."""
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from gcs.errors import InputError
from gcs.live.observations import Gate, Observation, from_adsb, read_track


def test_json_lines_and_csv_give_the_same_fixes(tmp_path):
    jl = tmp_path / "t.jsonl"
    jl.write_text('{"time": "2026-01-01T00:00:00Z", "lat": 23.7, "lon": 90.4, "sigma_m": 8}\n\n'
                  '{"time": 1767225601.5, "lat": 23.7001, "lon": 90.4, "heading_deg": 10, "speed_mps": 12}\n')
    cs = tmp_path / "t.csv"
    cs.write_text("time,lat,lon,heading_deg,speed_mps,sigma_m\n2026-01-01T00:00:00+00:00,23.7,90.4,,,8\n"
                  "1767225601.5,23.7001,90.4,10,12,\n")
    a, b = read_track(jl), read_track(cs)
    assert a == b
    assert a[0].time == 1767225600.0 and a[0].sigma_m == 8 and a[0].heading_deg is None
    assert a[1].time == 1767225601.5 and a[1].speed_mps == 12


@pytest.mark.parametrize("text, where", [
    ('{"time": 1, "lat": 95, "lon": 0}\n', "t.jsonl:1.lat"),
    ('{"time": 1, "lat": 0, "lon": 0}\n{"time": "yesterday", "lat": 0, "lon": 0}\n', "t.jsonl:2.time"),
    ('{"time": "2026-01-01T00:00:00", "lat": 0, "lon": 0}\n', "t.jsonl:1.time"),
    ('{"time": 1, "lat": 0, "lon": 0}\n{oops\n', "t.jsonl:2"),
    ("time,lat\n1,2\n", "t.csv:1"),
    ("time,lat,lon\n1,2,east\n", "t.csv:2.lon"),
])
def test_bad_track_files_name_the_line_and_field(tmp_path, text, where):
    path = tmp_path / where.split(":")[0]
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_track(path)
    assert err.value.issues[0][0] == f"{path}:{where.split(':')[1]}"


def test_adsb_vehicle_becomes_an_observation_for_its_icao_only():
    flags = mav.ADSB_FLAGS_VALID_COORDS | mav.ADSB_FLAGS_VALID_HEADING | mav.ADSB_FLAGS_VALID_VELOCITY
    msg = mav.MAVLink_adsb_vehicle_message(0xABC123, 237000000, 904000000, 0, 120000, 9050, 1500, 0,
                                           b"TGT", 0, 2, flags, 0)
    obs = from_adsb(msg, 0xABC123, receipt_time=100.0)
    assert obs == Observation(time=98.0, lat=23.7, lon=90.4, heading_deg=90.5, speed_mps=15.0)
    assert from_adsb(msg, 0xABC124, 100.0) is None
    no_coords = mav.MAVLink_adsb_vehicle_message(0xABC123, 0, 0, 0, 0, 0, 0, 0, b"", 0, 0, 0, 0)
    assert from_adsb(no_coords, 0xABC123, 100.0) is None


def test_gate_drops_and_counts_without_raising():
    g = Gate(max_speed_mps=100.0, max_age_s=20.0)
    o = lambda t, lat=23.7, lon=90.4: Observation(time=t, lat=lat, lon=lon, sigma_m=10)  # noqa: E731
    assert g.check(o(10.0), now=10.5) is None
    assert g.check(o(10.0), now=11.0) == "duplicate"
    assert g.check(o(9.0), now=11.0) == "out_of_order"
    assert g.check(o(11.0), now=40.0) == "stale"
    # 0.01 degree of latitude in 1 s is 1.1 km: 1 km/s is absurd for a 100 m/s bound
    assert g.check(o(11.0, lat=23.71), now=11.5) == "absurd"
    assert g.check(o(11.0, lat=23.7001), now=11.5) is None  # 11 m in 1 s
    assert g.counts() == {"accepted": 2, "duplicate": 1, "out_of_order": 1, "stale": 1, "absurd": 1}

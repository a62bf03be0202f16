"""Fault injection (sans-IO) and the vehicle's parameter and reboot handling."""
from __future__ import annotations

import random

import pytest

from sitl_mock import MockVehicle
from sitl_mock.faults import HOLD_MAX_S, Faults, FaultyPipe
from sitl_mock.storage import Item
from sitl_mock.testing import GroundClient
from sitl_mock.wire import mavlink as C


def _run(faults: Faults, n: int = 2000, seed: int = 3) -> list[int]:
    pipe = FaultyPipe(faults, random.Random(seed))
    out: list[int] = []
    for i in range(n):
        pipe.push(i, now=i * 0.001)
        out += pipe.due(i * 0.001)
    out += pipe.due(n * 0.001 + 10.0)
    return out


def test_clean_pipe_passes_everything_in_order():
    assert _run(Faults()) == list(range(2000))


def test_loss_drops_about_the_given_share_and_is_repeatable_with_a_seed():
    out = _run(Faults(loss=0.25))
    assert 0.22 < 1 - len(out) / 2000 < 0.28
    assert out == sorted(out)
    assert out == _run(Faults(loss=0.25))
    assert out != _run(Faults(loss=0.25), seed=4)


def test_duplicate_sends_some_datagrams_twice():
    out = _run(Faults(duplicate=0.1))
    assert sorted(set(out)) == list(range(2000))
    assert 150 < len(out) - 2000 < 250


def test_reorder_swaps_a_datagram_with_the_next_one():
    out = _run(Faults(reorder=0.1))
    assert sorted(out) == list(range(2000))
    swaps = [i for i in range(len(out) - 1) if out[i] > out[i + 1]]
    assert swaps and all(out[i] == out[i + 1] + 1 for i in swaps)


def test_a_held_datagram_nothing_follows_is_released_late_not_lost():
    pipe = FaultyPipe(Faults(reorder=1.0), random.Random(1))
    pipe.push("last", now=0.0)
    assert pipe.due(0.0) == []
    assert pipe.due(HOLD_MAX_S + 0.01) == ["last"]


def test_delay_holds_each_datagram_back():
    pipe = FaultyPipe(Faults(delay_s=0.05), random.Random(1))
    pipe.push("a", now=1.0)
    assert pipe.due(1.049) == []
    assert pipe.due(1.05) == ["a"]


def test_bad_probabilities_are_refused():
    with pytest.raises(ValueError, match="duplicate: probability 2 is outside 0..1"):
        Faults(duplicate=2)


def test_params_can_be_listed_and_set_over_mavlink():
    with MockVehicle("udpin:127.0.0.1:0") as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        g.send(C.MAVLink_param_request_list_message(1, 1))
        names = set()
        for _ in range(7):
            m = g.recv("PARAM_VALUE")
            assert m is not None
            names.add(m.param_id)
        assert {"WP_RADIUS", "NAVL1_LIM_BANK", "SIM_TURN_RAD"} <= names
        g.send(C.MAVLink_param_set_message(1, 1, b"NAVL1_LIM_BANK", 45.0, C.MAV_PARAM_TYPE_REAL32))
        echo = g.recv("PARAM_VALUE", where=lambda m: m.param_id == "NAVL1_LIM_BANK")
        assert echo is not None and echo.param_value == 45.0
        assert v.nav.l1.lim_bank_deg == 45.0


def test_reboot_command_keeps_the_mission_and_restarts_the_clock():
    with MockVehicle("udpin:127.0.0.1:0", speedup=20) as v, GroundClient(v.port) as g:
        assert g.hello() is not None
        items = [Item(0, 16, 0), Item(1, 16, 3, x=10, y=10, z=50.0)]
        assert g.upload(items) == C.MAV_MISSION_ACCEPTED
        before = g.recv("GLOBAL_POSITION_INT", where=lambda m: m.time_boot_ms > 3000)
        assert before is not None
        assert g.command(C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == C.MAV_RESULT_ACCEPTED
        g.drain()
        after = g.recv("GLOBAL_POSITION_INT")
        assert after is not None and after.time_boot_ms < before.time_boot_ms
        assert len(g.download()) == 2

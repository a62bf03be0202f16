"""Mission protocol state machines against a scripted vehicle and a stepped clock."""
from __future__ import annotations

import random

import pytest

from gcs.mavlink import transfer as tr
from gcs.errors import TransferError, TransferFailure
from gcs.mavlink.items import MissionItem


class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class FakeVehicle:
    """Vehicle side of the protocol, with optional loss; re-requests after 1 s of silence."""

    def __init__(self, loss: float = 0.0, seed: int = 1, refuse_until: float = 0.0, silent=False):
        self.rng = random.Random(seed)
        self.loss = loss
        self.refuse_until = refuse_until
        self.silent = silent
        self.stored: list[MissionItem] = []
        self.staging: list[MissionItem] | None = None
        self.count = 0
        self.asked_at = 0.0
        self.requests: list[int] = []

    def lost(self) -> bool:
        return self.rng.random() < self.loss

    def handle(self, m, now: float) -> list:
        if self.silent or self.lost():
            return []
        out = []
        if isinstance(m, tr.Count):
            if now < self.refuse_until:
                out.append(tr.Ack(tr.MISSION_NO_SPACE, m.mission_type))
            elif m.count == 0:
                self.stored = []
                out.append(tr.Ack(0))
            else:
                self.staging, self.count = [], m.count
                out.append(self._ask(now))
        elif isinstance(m, tr.Item) and self.staging is not None:
            if m.item.seq == len(self.staging):
                self.staging.append(m.item)
                if len(self.staging) == self.count:
                    self.stored, self.staging = self.staging, None
                    out.append(tr.Ack(0))
                else:
                    out.append(self._ask(now))
        elif isinstance(m, tr.RequestList):
            out.append(tr.Count(len(self.stored)))
        elif isinstance(m, tr.Request):
            out.append(tr.Item(self.stored[m.seq]))
        elif isinstance(m, tr.ClearAll):
            self.stored = []
            out.append(tr.Ack(0))
        elif isinstance(m, tr.Command):
            out.append(tr.CommandAck(m.command, 0))
        return [o for o in out if not self.lost()]

    def _ask(self, now: float):
        self.asked_at = now
        self.requests.append(len(self.staging))
        return tr.Request(len(self.staging))

    def tick(self, now: float) -> list:
        if self.silent or self.staging is None or now - self.asked_at < 1.0:
            return []
        r = self._ask(now)
        return [] if self.lost() else [r]


def drive(op: tr.Operation, vehicle: FakeVehicle, clock: FakeClock, step: float = 0.05,
          limit_s: float = 600.0) -> tr.Operation:
    inbox = list(op.start())
    end = clock.t + limit_s
    while not op.done and clock.t < end:
        replies = []
        for m in inbox:
            replies += vehicle.handle(m, clock.t)
        replies += vehicle.tick(clock.t)
        inbox = []
        for r in replies:
            inbox += op.on_message(r)
        clock.t += step
        inbox += op.tick()
    return op


def items(n: int, mission_type: int = 0) -> list[MissionItem]:
    return [MissionItem(i, 16, 6, 0.0, 5.0, 0.0, 0.0, 100 + i, 200 + i, 100.0, mission_type=mission_type)
            for i in range(n)]


def test_upload_completes_and_vehicle_holds_the_items():
    clock, v = FakeClock(), FakeVehicle()
    op = drive(tr.Upload(items(5), clock), v, clock)
    assert op.result is tr.Result.SUCCESS and op.retries == 0
    assert v.stored == items(5)


def test_upload_resends_count_on_timeout_then_fails_in_bounded_time():
    clock, v = FakeClock(), FakeVehicle(silent=True)
    t0 = clock.t
    op = drive(tr.Upload(items(3), clock), v, clock)
    assert op.result is tr.Result.TIMEOUT
    assert "MISSION_COUNT" in op.detail
    assert op.retries == tr.Timing().count_retries + 1
    assert clock.t - t0 < 15.0
    with pytest.raises(TransferError, match="mission upload failed"):
        raise op.error()


def test_upload_survives_heavy_loss_both_ways():
    for seed in range(5):
        clock, v = FakeClock(), FakeVehicle(loss=0.3, seed=seed)
        op = drive(tr.Upload(items(12), clock), v, clock)
        # A lost final ACK leaves the upload unconfirmed; the vehicle still has it all.
        assert op.result in (tr.Result.SUCCESS, tr.Result.UNCONFIRMED), (seed, op.detail)
        assert v.stored == items(12)


def test_upload_retries_no_space_with_backoff_until_vehicle_is_ready():
    clock = FakeClock()
    v = FakeVehicle(refuse_until=clock.t + 12.0)
    op = drive(tr.Upload(items(2), clock), v, clock)
    assert op.result is tr.Result.SUCCESS
    assert op.retries >= 3


def test_upload_reports_no_space_name_when_the_vehicle_stays_busy():
    clock = FakeClock()
    v = FakeVehicle(refuse_until=clock.t + 1e6)
    op = drive(tr.Upload(items(2), clock), v, clock)
    assert op.result is tr.Result.NO_SPACE
    assert "MAV_MISSION_NO_SPACE" in op.detail


def test_upload_fails_with_the_nack_name():
    clock = FakeClock()
    op = tr.Upload(items(3), clock)
    op.start()
    op.on_message(tr.Request(0))
    op.on_message(tr.Ack(8))
    assert op.result is tr.Result.INVALID_PARAM
    assert "MAV_MISSION_INVALID_PARAM3 after item 0" in op.detail


def test_invalid_sequence_for_a_duplicated_item_keeps_the_transfer_open():
    clock = FakeClock()
    op = tr.Upload(items(2), clock)
    op.start()
    op.on_message(tr.Request(0))
    op.on_message(tr.Ack(13))
    assert not op.done and op.retries == 1
    op.on_message(tr.Request(1))
    op.on_message(tr.Ack(0))
    assert op.result is tr.Result.SUCCESS


def test_upload_refuses_a_request_beyond_the_count():
    clock = FakeClock()
    op = tr.Upload(items(3), clock)
    op.start()
    op.on_message(tr.Request(7))
    assert op.result is tr.Result.PROTOCOL_ERROR and "item 7 of a 3-item" in op.detail


def test_repeated_request_counts_as_a_retry_and_is_bounded():
    clock = FakeClock()
    op = tr.Upload(items(3), clock)
    op.start()
    out = op.on_message(tr.Request(0))
    assert out == [tr.Item(items(3)[0])]
    for _ in range(tr.Timing().item_retries):
        assert op.on_message(tr.Request(0)) == [tr.Item(items(3)[0])]
    assert op.retries == tr.Timing().item_retries and not op.done
    op.on_message(tr.Request(0))
    assert op.result is tr.Result.TIMEOUT and "re-requesting item 0" in op.detail


def test_vehicle_falling_silent_mid_upload_times_out_with_reason():
    clock = FakeClock()
    op = tr.Upload(items(4), clock)
    op.start()
    op.on_message(tr.Request(0))
    op.on_message(tr.Request(1))
    while not op.done:
        clock.t += 0.1
        op.tick()
    assert op.result is tr.Result.TIMEOUT
    assert "stopped requesting items after 2 of 4" in op.detail


def test_stale_accept_before_the_last_item_is_ignored():
    clock = FakeClock()
    op = tr.Upload(items(2), clock)
    op.start()
    op.on_message(tr.Ack(0))
    assert not op.done
    op.on_message(tr.Request(0))
    op.on_message(tr.Request(1))
    op.on_message(tr.Ack(0))
    assert op.result is tr.Result.SUCCESS


def test_messages_of_another_mission_type_are_ignored():
    clock = FakeClock()
    op = tr.Upload(items(1, mission_type=1), clock, mission_type=1)
    op.start()
    assert op.on_message(tr.Request(0, mission_type=0)) == []
    assert op.on_message(tr.Request(0, mission_type=1)) == [tr.Item(items(1, 1)[0])]


def test_upload_checks_inputs_before_sending():
    with pytest.raises(TransferError, match="item 1 has seq 5"):
        tr.Upload([items(1)[0], items(6)[5]], FakeClock())
    with pytest.raises(TransferError, match="mission type 1"):
        tr.Upload(items(2, mission_type=1), FakeClock(), mission_type=0)


def test_empty_upload_is_accepted_by_the_count_ack():
    clock, v = FakeClock(), FakeVehicle()
    v.stored = items(2)
    op = drive(tr.Upload([], clock), v, clock)
    assert op.result is tr.Result.SUCCESS and v.stored == []


def test_download_under_loss_returns_items_in_order():
    clock, v = FakeClock(), FakeVehicle(loss=0.3, seed=4)
    v.stored = items(9)
    op = drive(tr.Download(clock), v, clock)
    assert op.result is tr.Result.SUCCESS and op.items == items(9) and op.retries > 0


def test_download_ignores_duplicates_and_out_of_order_items():
    clock = FakeClock()
    op = tr.Download(clock)
    op.start()
    assert op.on_message(tr.Count(2)) == [tr.Request(0)]
    assert op.on_message(tr.Item(items(2)[1])) == []
    assert op.on_message(tr.Item(items(2)[0])) == [tr.Request(1)]
    assert op.on_message(tr.Item(items(2)[0])) == []
    assert op.on_message(tr.Item(items(2)[1])) == [tr.Ack(0)]
    assert op.result is tr.Result.SUCCESS


def test_clear_and_command_complete_and_time_out():
    clock, v = FakeClock(), FakeVehicle()
    v.stored = items(3)
    assert drive(tr.Clear(clock), v, clock).result is tr.Result.SUCCESS and v.stored == []
    assert drive(tr.CommandOp(400, (1,), clock), v, clock).result is tr.Result.SUCCESS
    silent = FakeVehicle(silent=True)
    op = drive(tr.CommandOp(400, (1,), clock, label="arm"), silent, clock)
    assert op.result is tr.Result.TIMEOUT
    assert "arm failed (timeout)" in str(op.error())


def test_command_denied_carries_mav_result_name():
    op = tr.CommandOp(400, (1,), FakeClock(), label="arm")
    op.start()
    op.on_message(tr.CommandAck(400, 5))  # in progress: keep waiting
    assert not op.done
    op.on_message(tr.CommandAck(400, 2))
    assert op.result is tr.Result.DENIED and "MAV_RESULT_DENIED" in op.detail


def test_every_mission_result_code_is_in_the_table():
    assert sorted(tr.MISSION_RESULTS) == list(range(16))
    assert tr.mission_result_name(4) == "MAV_MISSION_NO_SPACE"


def test_upload_starts_again_when_the_vehicle_cancels_a_stalled_transfer():
    clock = FakeClock()
    op = tr.Upload(items(2), clock)
    op.start()
    op.on_message(tr.Request(0))
    assert op.on_message(tr.Ack(15)) == [tr.Count(2)]
    assert op.on_message(tr.Ack(15)) == []  # a late copy of the same NACK
    op.on_message(tr.Request(0))
    op.on_message(tr.Request(1))
    op.on_message(tr.Ack(0))
    assert op.result is tr.Result.SUCCESS and op.retries == 1


def test_upload_gives_up_after_bounded_cancellations():
    op = tr.Upload(items(2), FakeClock())
    op.start()
    for _ in range(tr.UPLOAD_RESTARTS + 1):
        op.on_message(tr.Request(0))
        op.on_message(tr.Ack(15))
    assert op.result is tr.Result.CANCELLED and "MAV_MISSION_OPERATION_CANCELLED" in op.detail


@pytest.mark.parametrize("field", ["x", "y", "z"])
def test_download_refuses_an_item_with_a_non_finite_position(field):
    from dataclasses import replace
    clock = FakeClock()
    op = tr.Download(clock)
    op.start()
    op.on_message(tr.Count(2))
    assert op.on_message(tr.Item(replace(items(2)[0], **{field: float("nan")}))) == []
    assert op.done and op.result is tr.Result.PROTOCOL_ERROR
    assert op.detail == f"item 0 has a non-finite {field} (nan)" and op.items == []


def test_each_way_a_transfer_fails_has_its_typed_failure():
    clock = FakeClock()
    busy = drive(tr.Upload(items(2), clock), FakeVehicle(refuse_until=clock.t + 1e6), clock).error()
    assert (busy.failure, busy.mission_result) == (TransferFailure.NACK, "MAV_MISSION_NO_SPACE")
    silent = drive(tr.Upload(items(2), clock), FakeVehicle(silent=True), clock).error()
    assert (silent.failure, silent.mission_result) == (TransferFailure.TIMEOUT, None)

    op = tr.Upload(items(3), clock)
    op.start()
    op.on_message(tr.Request(7))  # beyond the upload
    assert (op.error().failure, op.error().mission_result) == (TransferFailure.SEQUENCE, None)
    with pytest.raises(TransferError) as bad:
        tr.Upload([items(1)[0], items(6)[5]], clock)
    assert bad.value.failure is TransferFailure.SEQUENCE

    op = tr.Upload(items(3), clock)
    op.start()
    op.on_message(tr.Ack(15))  # MAV_MISSION_OPERATION_CANCELLED before any item
    assert (op.error().failure, op.error().mission_result) == (TransferFailure.CANCELLED,
                                                               "MAV_MISSION_OPERATION_CANCELLED")
    op = tr.Download(clock)
    op.start()
    op.on_message(tr.Ack(14))
    assert (op.error().failure, op.error().mission_result) == (TransferFailure.NACK, "MAV_MISSION_DENIED")
    op = tr.Clear(clock)
    op.start()
    op.on_message(tr.Ack(1))
    assert (op.error().failure, op.error().mission_result) == (TransferFailure.NACK, "MAV_MISSION_ERROR")
    op = tr.CommandOp(400, (1,), clock, label="arm")
    op.start()
    op.on_message(tr.CommandAck(400, 2))  # MAV_RESULT_DENIED: a refusal, but no MAV_MISSION_RESULT
    assert (op.error().failure, op.error().mission_result) == (TransferFailure.NACK, None)
    assert "MAV_RESULT_DENIED" in op.error().reason


# --- the connection's deadline and the profile's capacity ---------------------------------
def test_a_download_count_above_the_capacity_is_refused_at_once():
    clock = FakeClock()
    op = tr.Download(clock, capacity=655)
    op.start()
    assert op.on_message(tr.Count(65535)) == []  # no MISSION_REQUEST for item 0
    assert op.result is tr.Result.PROTOCOL_ERROR and clock.t == 1000.0
    err = op.error()
    assert err.failure is TransferFailure.SEQUENCE and "reports 65535 items, more than the 655" in err.reason


def test_a_slow_vehicle_cannot_stretch_a_download_past_the_deadline():
    # 600 items, each answered 1.4 s after it is asked for: always just in time, so the
    # download's own bound (60 s + 3 s per item) would let it run for 14 minutes.
    clock = FakeClock()
    op = tr.Download(clock, capacity=655)
    op.deadline = clock.t + 120.0
    op.start()
    out = op.on_message(tr.Count(600))
    while not op.done:
        assert out and isinstance(out[-1], tr.Request)
        clock.t += 1.4
        assert op.tick() == []  # never silent long enough to re-request
        out = op.on_message(tr.Item(MissionItem(out[-1].seq, 16, 3, 0, 0, 0, 0, 0, 0, 0)))
        out += op.tick()
    assert op.result is tr.Result.TIMEOUT and "deadline" in op.detail
    assert 80 <= len(op.items) <= 86 and clock.t <= 1000.0 + 120.0 + 1.4


def test_an_upload_to_a_slow_vehicle_ends_at_the_deadline():
    # 300 items requested one by one, 1.4 s apart: progress every time, so neither the
    # retries nor the upload's own bound (60 s + 3 s per item = 960 s) end it early.
    items = [MissionItem(i, 16, 3, 0, 0, 0, 0, 0, 0, 0) for i in range(300)]
    clock = FakeClock()
    op = tr.Upload(items, clock)
    op.deadline = clock.t + 120.0
    op.start()
    seq = 0
    while not op.done:
        clock.t += 1.4
        assert op.on_message(tr.Request(seq)) == [tr.Item(items[seq])]
        seq += 1
        op.tick()
    assert op.result is tr.Result.TIMEOUT and op.detail == "the upload's deadline passed"
    assert op.error().failure is TransferFailure.TIMEOUT and 80 <= op.items_acked <= 87


def test_without_a_deadline_the_operations_own_bound_applies():
    clock = FakeClock()
    op = tr.Clear(clock)
    op.deadline = clock.t + 1e6
    op.start()
    clock.t += 61.0
    op.tick()
    assert op.result is not None  # its own retries and 60 s bound, not the distant deadline

"""Background uploads' bookkeeping: the index rows and the in-memory event history."""
from __future__ import annotations

import asyncio
import json
import threading
from types import SimpleNamespace

import pytest

from api import uploading
from api.store import Store
from api.uploading import BackgroundUploads, LiveUpload
from gcs.errors import NotFoundError, OverloadedError


def test_upload_rows_are_read_one_by_one_as_the_plan_lists_them(tmp_path):
    # An index written before uploads had a state: one ok and one failed row.
    store = Store(tmp_path)
    with store._lock:
        store._db.execute("INSERT INTO uploads (plan_id, created, ok, result) VALUES ('p', 1.0, 1, ?)",
                          (json.dumps({"items_acked": 3}),))
        store._db.execute("INSERT INTO uploads (plan_id, created, ok, result) VALUES ('p', 2.0, 0, ?)",
                          (json.dumps({"error": "link_error", "status": 504}),))
    listed = store.list_uploads("p")
    assert [(u["state"], u["ok"]) for u in listed] == [("done", True), ("failed", False)]
    assert [store.get_upload(u["id"]) for u in listed] == listed
    # Written ahead: "started" while this process runs it, "interrupted" once nothing does.
    store.claim_upload("p")
    uid, _ = store.begin_upload("p", {"vehicle": "mock"})
    assert (store.get_upload(uid)["state"], store.get_upload(uid)["vehicle"]) == ("started", "mock")
    store.release_upload("p")
    assert store.get_upload(uid)["state"] == "interrupted"
    store.finish_upload(uid, True, {"items_acked": 5, "id": "ignored"})
    got = store.get_upload(uid)
    assert (got["id"], got["plan_id"], got["state"], got["ok"], got["items_acked"], got["vehicle"]) == \
        (uid, "p", "done", True, 5, "mock")
    with pytest.raises(NotFoundError, match="no upload with id 99"):
        store.get_upload(99)
    store.close()


def test_events_reach_a_waiting_reader_from_another_thread_and_resume_after_an_id():
    async def go():
        live = LiveUpload(1, "p", asyncio.get_running_loop())
        assert await live.wait(0, 0.05) == []  # nothing yet: the wait times out empty
        worker = threading.Thread(target=lambda: [live.progress("connect", 0, 1), live.progress("connect", 0, 1),
                                                  live.progress("upload mission", 1, 3),
                                                  live.publish("done", {"ok": True})])
        got = []
        worker.start()
        while not got or got[-1].kind != "done":
            got += await live.wait(got[-1].seq if got else 0, 5.0)
        worker.join()
        assert [(e.seq, e.kind) for e in got] == [(1, "progress"), (2, "progress"), (3, "done")]  # no repeat
        assert [e.seq for e in live.since(1)] == [2, 3]
        live.publish("progress", {"stage": "late"})  # nothing after the end
        assert live.finished and len(live.since(0)) == 3
    asyncio.run(go())


def test_positions_are_thinned_and_the_history_is_bounded(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(uploading, "time", SimpleNamespace(monotonic=lambda: now[0]))  # this module's clock only
    monkeypatch.setattr(uploading, "MAX_EVENTS", 10)

    async def go():
        live = LiveUpload(1, "p", asyncio.get_running_loop())
        for i in range(100):  # 12.5 s of positions at 8/s
            now[0] = i * 0.125
            live.position({"lat": i, "lon": 0.0})
        kept = live.since(0)
        assert [e.data["lat"] for e in kept] == list(range(80, 100, 2))  # every other one; the newest ten
        assert kept[-1].seq == 50
    asyncio.run(go())


def test_stream_slots_are_counted():
    runner = BackgroundUploads(1, max_streams=2)
    runner.open_stream()
    runner.open_stream()
    with pytest.raises(OverloadedError, match="2 event streams are already open"):
        runner.open_stream()
    runner.close_stream()
    runner.open_stream()
    runner.close()

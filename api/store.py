"""Persistence under the data dir: an SQLite index (WAL) and one MCAP session file per plan.

Every write commits before the request is answered, with synchronous=FULL, so a plan
that got its 201 survives the process being killed. One connection is shared behind a
lock: SQLite serialises writers anyway and the statements are short.

The index is checked when the store opens (`PRAGMA quick_check`; an existing zero-length
index is refused too, as it means lost data rather than a new one), and listings read the
summary columns only, never the plan documents. Schema versions are `PRAGMA user_version`:
1 added `intercept_time_s` (filled from the stored plans when an older data dir opens).
Live interceptions are rows of `intercepts` (state, plans, log path), rewritten whenever
their phase, re-plan count or error changes; the table is created in an older data dir
when it opens (no version step: nothing existing changes).
"""
from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.errors import NotFoundError, StorageError, UploadBusyError
from gcs.session.log import being_written, remove_stale_parts
from gcs.plan import Plan

from .schemas import PlanSummary

_SCHEMA = """
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    name TEXT,
    status TEXT NOT NULL,
    route TEXT,
    scenario TEXT NOT NULL,
    plan TEXT NOT NULL,
    intercept_time_s REAL
);
CREATE INDEX IF NOT EXISTS plans_created ON plans (created);
CREATE TABLE IF NOT EXISTS uploads (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    plan_id TEXT NOT NULL REFERENCES plans (id),
    created REAL NOT NULL,
    ok INTEGER NOT NULL,
    result TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS intercepts (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    updated REAL NOT NULL,
    vehicle TEXT NOT NULL,
    phase TEXT NOT NULL,
    state TEXT NOT NULL,
    plans TEXT NOT NULL,
    log TEXT
);
CREATE INDEX IF NOT EXISTS intercepts_created ON intercepts (created);
"""


SCHEMA_VERSION = 1


def _migrate(db: sqlite3.Connection) -> None:
    version = db.execute("PRAGMA user_version").fetchone()[0]
    if version < 1:
        columns = {r[1] for r in db.execute("PRAGMA table_info(plans)")}
        with db:  # one transaction: a data dir is migrated whole or not at all
            db.execute("BEGIN")
            if "intercept_time_s" not in columns:
                db.execute("ALTER TABLE plans ADD COLUMN intercept_time_s REAL")
            db.execute("UPDATE plans SET intercept_time_s = CASE WHEN json_valid(plan) "
                       "THEN json_extract(plan, '$.intercept.time_s') END")
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")


def open_index(data_dir: Path) -> sqlite3.Connection:
    """The data dir's index, checked and migrated; StorageError (one line) if it cannot be used."""
    path = Path(data_dir) / "index.sqlite3"
    if path.exists() and path.stat().st_size == 0:
        raise StorageError(f"{path.name} in the data dir is empty (0 bytes): restore it from a backup, "
                           "or move it away to start a new index")
    try:
        db = sqlite3.connect(path, check_same_thread=False, isolation_level=None, timeout=30)
        check = db.execute("PRAGMA quick_check").fetchall()
        if check != [("ok",)]:
            db.close()
            found = [ln for r in check for ln in str(r[0]).splitlines() if ln and not ln.startswith("***")]
            more = f", and {len(found) - 1} more problems" if len(found) > 1 else ""
            raise StorageError(f"{path.name} in the data dir is corrupt ({found[0] if found else check[0][0]}"
                               f"{more}): restore it from a backup")
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=FULL")
        db.executescript(_SCHEMA)
        _migrate(db)
    except sqlite3.DatabaseError as err:
        raise StorageError(f"{path.name} in the data dir cannot be used ({err})") from None
    return db


@dataclass(frozen=True)
class PlanRow:
    id: str
    created: float
    name: str | None
    status: str
    route: str | None
    plan: Plan


class Store:
    def __init__(self, data_dir: Path, stale_part_age_s: float = 1.0):
        self.data_dir = Path(data_dir)
        self.sessions = self.data_dir / "sessions"
        try:
            self.sessions.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise StorageError(f"data dir {self.data_dir} cannot be used: {err.strerror}") from None
        # A part file nobody holds is a session that was being rewritten when its process
        # died; the finished file next to it is the last good version, so it is dropped.
        # (Live part files of other server processes are locked and kept.)
        remove_stale_parts(self.sessions, min_age_s=stale_part_age_s)
        self._db = open_index(self.data_dir)
        self._lock = threading.Lock()
        self._uploading: set[str] = set()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def session_path(self, plan_id: str) -> Path:
        return self.sessions / f"{plan_id}.mcap"

    @staticmethod
    def new_id() -> str:
        return uuid.uuid4().hex

    def add_plan(self, plan_id: str, plan: Plan) -> PlanRow:
        doc = plan.model_dump(mode="json")
        row = PlanRow(plan_id, time.time(), plan.name, plan.status, plan.route, plan)
        with self._lock:
            self._db.execute(
                "INSERT INTO plans (id, created, name, status, route, scenario, plan, intercept_time_s) "
                "VALUES (?,?,?,?,?,?,?,?)",
                (row.id, row.created, row.name, row.status, row.route,
                 json.dumps(plan.scenario or {}), json.dumps(doc), plan.intercept.time_s if plan.intercept else None))
        return row

    def get_plan(self, plan_id: str) -> PlanRow:
        with self._lock:
            r = self._db.execute("SELECT id, created, name, status, route, plan FROM plans WHERE id = ?",
                                 (plan_id,)).fetchone()
        if r is None:
            raise NotFoundError(f"no plan with id {plan_id!r}")
        return PlanRow(r[0], r[1], r[2], r[3], r[4], Plan.model_validate_json(r[5]))

    def list_plans(self, offset: int, limit: int) -> tuple[int, list[PlanSummary]]:
        with self._lock:
            total = self._db.execute("SELECT COUNT(*) FROM plans").fetchone()[0]
            rows = self._db.execute(
                "SELECT id, created, name, status, route, intercept_time_s FROM plans "
                "ORDER BY created, id LIMIT ? OFFSET ?", (limit, offset)).fetchall()
        return total, [PlanSummary(id=r[0], created=r[1], name=r[2], status=r[3], route=r[4], intercept_time_s=r[5])
                       for r in rows]

    def begin_upload(self, plan_id: str, started: dict[str, Any]) -> tuple[int, float]:
        """The write-ahead row of an upload (state "started"), committed before the vehicle is contacted."""
        created = time.time()
        with self._lock:
            cur = self._db.execute("INSERT INTO uploads (plan_id, created, ok, result) VALUES (?,?,?,?)",
                                   (plan_id, created, 0, json.dumps({**started, "state": "started"})))
        return int(cur.lastrowid), created

    def finish_upload(self, upload_id: int, ok: bool, result: dict[str, Any]) -> None:
        """The outcome of an upload begun with begin_upload (state "done" or "failed")."""
        with self._lock:
            row = self._db.execute("SELECT result FROM uploads WHERE id = ?", (upload_id,)).fetchone()
            kept = {k: v for k, v in json.loads(row[0]).items() if k in ("vehicle", "options")} if row else {}
            self._db.execute("UPDATE uploads SET ok = ?, result = ? WHERE id = ?",
                             (int(ok), json.dumps({**kept, **result, "state": "done" if ok else "failed"}),
                              upload_id))

    def _upload_doc(self, r: tuple, running: bool) -> dict[str, Any]:
        doc = {**json.loads(r[4]), "id": r[0], "plan_id": r[1], "created": r[2], "ok": bool(r[3])}
        doc.setdefault("state", "done" if doc["ok"] else "failed")  # rows written before states
        # A "started" one that is not running here or in another process (none writes its
        # session) was interrupted: the service stopped before it ended.
        if doc["state"] == "started" and not (running or being_written(self.session_path(doc["plan_id"]))):
            doc["state"] = "interrupted"
        return doc

    def get_upload(self, upload_id: int) -> dict[str, Any]:
        with self._lock:
            r = self._db.execute("SELECT id, plan_id, created, ok, result FROM uploads WHERE id = ?",
                                 (upload_id,)).fetchone()
            running = r is not None and r[1] in self._uploading
        if r is None:
            raise NotFoundError(f"no upload with id {upload_id}")
        return self._upload_doc(r, running)

    def list_uploads(self, plan_id: str) -> list[dict[str, Any]]:
        """Every upload of a plan, oldest first."""
        with self._lock:
            rows = self._db.execute("SELECT id, plan_id, created, ok, result FROM uploads WHERE plan_id = ? "
                                    "ORDER BY id", (plan_id,)).fetchall()
            running = plan_id in self._uploading
        return [self._upload_doc(r, running) for r in rows]

    # --- live interceptions --------------------------------------------------------------
    def save_intercept(self, intercept_id: str, created: float, vehicle: str, state: dict[str, Any],
                       plans: list[dict[str, Any]], log: str | None) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO intercepts (id, created, updated, vehicle, phase, state, plans, log) "
                "VALUES (?,?,?,?,?,?,?,?) ON CONFLICT (id) DO UPDATE SET updated = excluded.updated, "
                "phase = excluded.phase, state = excluded.state, plans = excluded.plans",
                (intercept_id, created, time.time(), vehicle, state["phase"], json.dumps(state, default=str),
                 json.dumps(plans), log))

    def get_intercept(self, intercept_id: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        """(state, plans) as last saved."""
        with self._lock:
            r = self._db.execute("SELECT state, plans, created, updated, log FROM intercepts WHERE id = ?",
                                 (intercept_id,)).fetchone()
        if r is None:
            raise NotFoundError(f"no intercept {intercept_id!r}")
        return {**json.loads(r[0]), "created": r[2], "updated": r[3], "log": r[4]}, json.loads(r[1])

    def list_intercepts(self, offset: int, limit: int) -> tuple[int, list[dict[str, Any]]]:
        with self._lock:
            total = self._db.execute("SELECT COUNT(*) FROM intercepts").fetchone()[0]
            rows = self._db.execute(
                "SELECT id, created, updated, vehicle, phase, json_extract(state, '$.replans'), log FROM intercepts "
                "ORDER BY created, id LIMIT ? OFFSET ?", (limit, offset)).fetchall()
        return total, [{"id": r[0], "created": r[1], "updated": r[2], "vehicle": r[3], "phase": r[4],
                        "replans": r[5], "log": r[6]} for r in rows]

    def claim_upload(self, plan_id: str) -> None:
        """One upload per session at a time: the session file is rewritten while it runs."""
        with self._lock:
            if plan_id in self._uploading:
                raise UploadBusyError(f"plan {plan_id} already has an upload in progress")
            self._uploading.add(plan_id)

    def release_upload(self, plan_id: str) -> None:
        with self._lock:
            self._uploading.discard(plan_id)

"""Persistence under the data dir: an SQLite index (WAL) and one MCAP session file per plan.

Every write commits before the request is answered, with synchronous=FULL, so a plan
that got its 201 survives the process being killed. One connection is shared behind a
lock: SQLite serialises writers anyway and the statements are short.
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

from gcs.errors import NotFoundError, UploadBusyError
from gcs.session.log import remove_stale_parts
from gcs.plan import Plan

_SCHEMA = """
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    name TEXT,
    status TEXT NOT NULL,
    route TEXT,
    scenario TEXT NOT NULL,
    plan TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS plans_created ON plans (created);
CREATE TABLE IF NOT EXISTS uploads (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    plan_id TEXT NOT NULL REFERENCES plans (id),
    created REAL NOT NULL,
    ok INTEGER NOT NULL,
    result TEXT NOT NULL
);
"""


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
        self.sessions.mkdir(parents=True, exist_ok=True)
        # A part file nobody holds is a session that was being rewritten when its process
        # died; the finished file next to it is the last good version, so it is dropped.
        # (Live part files of other server processes are locked and kept.)
        remove_stale_parts(self.sessions, min_age_s=stale_part_age_s)
        self._db = sqlite3.connect(self.data_dir / "index.sqlite3", check_same_thread=False,
                                   isolation_level=None, timeout=30)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.executescript(_SCHEMA)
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
                "INSERT INTO plans (id, created, name, status, route, scenario, plan) VALUES (?,?,?,?,?,?,?)",
                (row.id, row.created, row.name, row.status, row.route,
                 json.dumps(plan.scenario or {}), json.dumps(doc)))
        return row

    def get_plan(self, plan_id: str) -> PlanRow:
        with self._lock:
            r = self._db.execute("SELECT id, created, name, status, route, plan FROM plans WHERE id = ?",
                                 (plan_id,)).fetchone()
        if r is None:
            raise NotFoundError(f"no plan with id {plan_id!r}")
        return PlanRow(r[0], r[1], r[2], r[3], r[4], Plan.model_validate_json(r[5]))

    def list_plans(self, offset: int, limit: int) -> tuple[int, list[PlanRow]]:
        with self._lock:
            total = self._db.execute("SELECT COUNT(*) FROM plans").fetchone()[0]
            rows = self._db.execute(
                "SELECT id, created, name, status, route, plan FROM plans "
                "ORDER BY created, id LIMIT ? OFFSET ?", (limit, offset)).fetchall()
        return total, [PlanRow(r[0], r[1], r[2], r[3], r[4], Plan.model_validate_json(r[5])) for r in rows]

    def add_upload(self, plan_id: str, ok: bool, result: dict[str, Any]) -> tuple[int, float]:
        created = time.time()
        with self._lock:
            cur = self._db.execute("INSERT INTO uploads (plan_id, created, ok, result) VALUES (?,?,?,?)",
                                   (plan_id, created, int(ok), json.dumps(result)))
        return int(cur.lastrowid), created

    def list_uploads(self, plan_id: str) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute("SELECT id, created, ok, result FROM uploads WHERE plan_id = ? "
                                    "ORDER BY id", (plan_id,)).fetchall()
        return [{"id": r[0], "created": r[1], "ok": bool(r[2]), **json.loads(r[3])} for r in rows]

    def claim_upload(self, plan_id: str) -> None:
        """One upload per session at a time: the session file is rewritten while it runs."""
        with self._lock:
            if plan_id in self._uploading:
                raise UploadBusyError(f"plan {plan_id} already has an upload in progress")
            self._uploading.add(plan_id)

    def release_upload(self, plan_id: str) -> None:
        with self._lock:
            self._uploading.discard(plan_id)

"""Service settings from the environment (prefix GCS_), read once through get_settings()."""
from __future__ import annotations

import os
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from gcs.errors import LinkError
from gcs.vehicle import L1Period, RollLimit, TurnGain, airframe_of


class VehicleConfig(BaseModel):
    """A vehicle the service may upload to: clients name it, only the operator's config holds its URL."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$",
                      description="what upload bodies name (letters, digits, . _ -; at most 64)")
    connect: str = Field(description="connection string (gcs.mavlink.endpoint): udpout:, udpin:, udp:, tcp:, serial:")
    description: str = Field("", max_length=200)
    # The airframe's turn (docs/mavlink.md "Turn deficit"): the operator's measurement, never a client's.
    turn_gain: TurnGain = None
    l1_period_s: L1Period = None
    roll_limit_deg: RollLimit = None

    def airframe(self) -> dict[str, float]:
        """The airframe options set, by the upload options' names."""
        return airframe_of(self)

    @field_validator("connect")
    @classmethod
    def _connect(cls, v: str) -> str:
        from gcs.mavlink.endpoint import parse_url  # pymavlink: only when vehicles are configured
        try:
            parse_url(v)
        except LinkError as err:
            raise ValueError(err.reason) from None
        return v


def read_vehicles_file(path: Path) -> list[VehicleConfig]:
    """`[[vehicle]]` tables (name, connect, description, and the airframe's turn_gain, l1_period_s,
    roll_limit_deg) of a TOML file; ValueError naming the problem."""
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ValueError(f"vehicles file {path}: {err.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"vehicles file {path} is not TOML: {err}") from None
    unknown = sorted(set(doc) - {"vehicle"})
    if unknown or not isinstance(doc.get("vehicle", []), list):
        raise ValueError(f"vehicles file {path}: expected [[vehicle]] tables only, found {', '.join(unknown)}")
    out = []
    for i, entry in enumerate(doc.get("vehicle", [])):
        try:
            out.append(VehicleConfig.model_validate(entry))
        except ValidationError as err:
            e = err.errors()[0]
            raise ValueError(f"vehicles file {path}, vehicle {i + 1}: {'.'.join(map(str, e['loc'])) or 'entry'}: "
                             f"{e['msg'].removeprefix('Value error, ')}") from None
    return out


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GCS_")

    data_dir: Path = Field(Path("gcs-data"), description="SQLite index and MCAP session files")
    # 4 MiB fits a scenario at the scenario bounds (1,000 airspaces, 20,000 polygon vertices,
    # 200-character names, active windows) pretty-printed with an indent of 4: 3.1 MB
    max_body_bytes: int = Field(4 << 20, gt=0, description="larger request bodies get 413")
    # Planning is CPU-bound: processes plan in parallel on every core, threads share the
    # interpreter lock (see api/planning.py and docs/api.md).
    plan_executor: Literal["thread", "process"] = "process"
    plan_workers: int = Field(default_factory=lambda: os.cpu_count() or 2, ge=1, le=64)
    max_time_budget_s: float = Field(10.0, gt=0, le=60, description="cap on a scenario's time_budget_s")
    plan_grace_s: float = Field(5.0, ge=0, description="wait this long past the budget before 503")
    max_uploads: int = Field(8, ge=1, le=256, description="uploads in progress at once; more get 503")
    max_event_streams: int = Field(16, ge=1, le=1024, description="upload event streams open at once; more get 503")
    max_stream_s: float = Field(900.0, gt=0, description="an event stream ends after this long (reconnect to resume)")
    max_track_s: float = Field(600.0, ge=0, description="cap on an upload's flight-tracking time")
    link_timeout_s: float = Field(10.0, gt=0, le=120, description="heartbeat wait when connecting")
    # Bounds on what one request or one client can cost (docs/api.md "Bounds").
    client_plans: int = Field(1, ge=1, le=64, description="plans in flight per client; more get 429")
    max_plans_queued: int = Field(default_factory=lambda: 4 * (os.cpu_count() or 2), ge=1, le=1024,
                                  description="plans in flight in all; more get 503")
    render_workers: int = Field(2, ge=1, le=16, description="threads that draw plots")
    max_renders: int = Field(4, ge=1, le=256, description="plots being drawn or waiting; more get 503")
    max_mission_items: int = Field(2000, ge=10, le=65535, description="largest mission /mission and /export return")
    body_timeout_s: float = Field(30.0, gt=0, le=600, description="time to receive a request body; then 408")
    limit_concurrency: int = Field(256, ge=8, le=100000, description="uvicorn: connections at once; then 503")
    keep_alive_s: float = Field(5.0, gt=0, le=300, description="uvicorn: idle keep-alive connection timeout")

    connect_timeout_s: float = Field(5.0, gt=0, le=60, description="TCP connect to a vehicle")
    upload_deadline_s: float = Field(300.0, gt=0, le=3600,
                                     description="connect, transfers, verify and start of one upload end by then")
    # Vehicles are configured here, never sent: an upload names one (README "Security").
    vehicles: list[VehicleConfig] = Field(default_factory=list, description="JSON list in GCS_VEHICLES")
    vehicles_file: Path | None = Field(None, description="TOML file of [[vehicle]] tables, added to vehicles")

    @model_validator(mode="after")
    def _vehicles(self):
        if self.vehicles_file is not None:
            self.vehicles = [*self.vehicles, *read_vehicles_file(self.vehicles_file)]
            self.vehicles_file = None  # read once: a copy of the settings does not add them again
        names = [v.name for v in self.vehicles]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"vehicle {', '.join(twice)} is configured more than once")
        return self

    def vehicle(self, name: str) -> VehicleConfig | None:
        return next((v for v in self.vehicles if v.name == name), None)
    # Security (README "Security"): without an auth file every route is open, which
    # `gcs serve` allows on a loopback address only.
    auth_file: Path | None = Field(None, description="tokens and roles written by `gcs token add`")
    allowed_hosts: list[str] = Field(["localhost", "127.0.0.1", "::1"], min_length=1,
                                     description="Host header names served; others get 400")

    @field_validator("allowed_hosts")
    @classmethod
    def _hosts(cls, v: list[str]) -> list[str]:
        from .hosts import normalise_host
        hosts = [normalise_host(h) for h in v]
        if not all(hosts):
            raise ValueError("a host name must not be empty")
        return hosts

    @model_validator(mode="after")
    def _fair(self):
        if self.client_plans >= self.max_plans_queued:
            raise ValueError("client_plans must be below max_plans_queued (one client never fills the queue)")
        return self


@lru_cache
def get_settings() -> Settings:
    return Settings()

"""Service settings from the environment (prefix GCS_), read once through get_settings()."""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GCS_")

    data_dir: Path = Field(Path("gcs-data"), description="SQLite index and MCAP session files")
    max_body_bytes: int = Field(1 << 20, gt=0, description="larger request bodies get 413")
    # Planning is CPU-bound: processes plan in parallel on every core, threads share the
    # interpreter lock (see api/planning.py and docs/api.md).
    plan_executor: Literal["thread", "process"] = "process"
    plan_workers: int = Field(default_factory=lambda: os.cpu_count() or 2, ge=1, le=64)
    max_time_budget_s: float = Field(10.0, gt=0, le=60, description="cap on a scenario's time_budget_s")
    plan_grace_s: float = Field(5.0, ge=0, description="wait this long past the budget before 503")
    max_uploads: int = Field(8, ge=1, le=256, description="uploads in progress at once; more get 503")
    max_track_s: float = Field(600.0, ge=0, description="cap on an upload's flight-tracking time")
    link_timeout_s: float = Field(10.0, gt=0, le=120, description="heartbeat wait when connecting")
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


@lru_cache
def get_settings() -> Settings:
    return Settings()

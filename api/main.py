"""The FastAPI application: `create_app(settings)`; run with `gcs serve` or
`python -m uvicorn api.main:create_app --factory`."""
from __future__ import annotations

import importlib
from contextlib import asynccontextmanager

from fastapi import FastAPI

from gcs import __version__

from . import errors
from .auth import TokenSet, undeclared_routes
from .config import Settings, get_settings
from .hosts import AllowedHosts
from .limits import BodyLimit
from .planning import PlanRunner
from .routes.intercepts import Intercepts
from .routes.page import mount_static
from .store import Store
from .uploading import BackgroundUploads, UploadRunner

# One module per resource under api/routes/, each exposing `router`. Add one here.
ROUTERS = ("health", "plans", "uploads", "vehicles", "outputs", "schema", "page", "intercepts", "zones")


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        app.state.store = Store(settings.data_dir)
        app.state.runner = PlanRunner(settings.plan_executor, settings.plan_workers,
                                      per_client=settings.client_plans, max_queued=settings.max_plans_queued)
        app.state.uploads = BackgroundUploads(settings.max_uploads, settings.max_event_streams)
        app.state.renders = UploadRunner(settings.max_renders, "renders", settings.render_workers)
        app.state.intercepts = Intercepts()
        try:
            yield
        finally:
            app.state.intercepts.close()
            app.state.renders.close()
            app.state.uploads.close()
            app.state.runner.close()
            app.state.store.close()

    app = FastAPI(title="gcs", version=__version__, lifespan=lifespan,
                  description="Minimum-time interception plans, MAVLink missions, uploads and MCAP session logs.")
    app.state.settings = settings
    # None: the open service; gcs serve allows that on loopback only. A bad file fails here.
    app.state.tokens = TokenSet(settings.auth_file) if settings.auth_file else None
    errors.install(app)
    for name in ROUTERS:
        app.include_router(importlib.import_module(f"api.routes.{name}").router)
    mount_static(app)
    missing = undeclared_routes(app)
    if missing:  # every route declares its role (api.auth.require) or is public
        raise RuntimeError(f"routes without a role: {', '.join(missing)}")
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, timeout_s=settings.body_timeout_s)
    app.add_middleware(AllowedHosts, hosts=settings.allowed_hosts)  # outermost: before any body is read
    return app

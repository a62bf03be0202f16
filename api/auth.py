"""Bearer tokens with roles: the auth file (`gcs token`) and the route dependency (`require`).

A token is `gcs_` + 32 random bytes (`secrets.token_urlsafe`), shown once when added; the
file keeps only its SHA-256. A fast hash is enough here because the token is not a password:
with 256 bits of entropy there is nothing to guess, so slowing each guess down buys nothing,
and a leaked file lets nobody recover a token. (Slow hashes like scrypt exist for low-entropy
secrets a person chose.)

Roles are ranked: each includes the ones before it.
"""
from __future__ import annotations

import fcntl
import hashlib
import hmac
import logging
import os
import secrets
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from gcs.errors import AuthFileError, ForbiddenError, UnauthorizedError

log = logging.getLogger("gcs.api")

ROLES = ("viewer", "planner", "operator")
Role = Literal["viewer", "planner", "operator"]
TOKEN_PREFIX = "gcs_"
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
# Routes anyone may call: liveness, the API's own description and the map page with its
# static files (no data in any of them; the page calls the API with the operator's token).
PUBLIC_PATHS = frozenset({"/healthz", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json",
                          "/", "/static"})


class TokenRecord(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    name: str = Field(pattern=NAME_PATTERN)
    role: Role
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$", description="hex SHA-256 of the token")
    created: float


class AuthFile(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    version: Literal[1] = 1
    tokens: list[TokenRecord] = Field(default_factory=list)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


def read_auth_file(path: Path) -> AuthFile:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise AuthFileError(f"no auth file {path} (create it with `gcs token add`)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise AuthFileError(f"cannot read auth file {path}: {getattr(err, 'strerror', None) or err}") from None
    try:
        doc = AuthFile.model_validate_json(text)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(map(str, first["loc"])) or "file"
        raise AuthFileError(f"auth file {path} is malformed ({where}: {first['msg']})") from None
    names = [t.name for t in doc.tokens]
    if len(set(names)) != len(names):
        raise AuthFileError(f"auth file {path} names a token twice")
    return doc


def write_auth_file(path: Path, doc: AuthFile) -> None:
    """Replace the file atomically with one of mode 0600 (readers see the old or the new file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")  # mode 0600
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(doc.model_dump_json(indent=2) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


@contextmanager
def _locked(path: Path):
    """Serialise read-modify-write of the file between `gcs token` processes (a lock on its folder,
    because the file itself is replaced)."""
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError as err:
        raise AuthFileError(f"cannot use folder {path.parent}: {err.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _load_or_new(path: Path) -> AuthFile:
    return read_auth_file(path) if path.exists() else AuthFile()


def add_token(path: Path, role: str, name: str | None = None) -> tuple[TokenRecord, str]:
    """Add a token with this role; returns its record and the token itself (never stored)."""
    if role not in ROLES:
        raise AuthFileError(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    with _locked(path):
        doc = _load_or_new(path)
        taken = {t.name for t in doc.tokens}
        if name is None:
            name = next(f"{role}-{i}" for i in range(1, len(taken) + 2) if f"{role}-{i}" not in taken)
        if name in taken:
            raise AuthFileError(f"a token named {name!r} exists already (revoke it first)")
        token = TOKEN_PREFIX + secrets.token_urlsafe(32)
        try:
            record = TokenRecord(name=name, role=role, sha256=token_hash(token), created=time.time())
        except ValidationError:
            raise AuthFileError(f"token name {name!r}: 1-64 letters, digits, '.', '_' or '-', "
                                "starting with a letter or digit") from None
        doc.tokens.append(record)
        write_auth_file(path, doc)
    return record, token


def revoke_token(path: Path, name: str) -> TokenRecord:
    with _locked(path):
        doc = read_auth_file(path)
        gone = [t for t in doc.tokens if t.name == name]
        if not gone:
            raise AuthFileError(f"no token named {name!r} in {path}")
        doc.tokens = [t for t in doc.tokens if t.name != name]
        write_auth_file(path, doc)
    return gone[0]


class TokenSet:
    """The tokens of an auth file, re-read when the file changes, so `gcs token add/revoke`
    take effect on a running service without a restart."""

    def __init__(self, path: Path):
        self.path = path
        self._lock = threading.Lock()
        self._stamp: tuple | None = None
        self._records: list[tuple[bytes, TokenRecord]] = []
        self._broken: str | None = None
        self._refresh()
        if self._broken:  # at start a bad file is an error for the caller, not a 503 per request
            raise AuthFileError(self._broken)

    def _refresh(self) -> None:
        try:
            st = os.stat(self.path)
            stamp = (st.st_ino, st.st_mtime_ns, st.st_size)  # the file is replaced, never edited in place
        except OSError:
            stamp = None  # read_auth_file says why
        if stamp is not None and stamp == self._stamp:
            return
        try:
            doc = read_auth_file(self.path)
        except AuthFileError as err:
            if self._stamp is not None:  # it was good: say so once
                log.error("%s; refusing every token until it is fixed", err.reason)
            self._stamp, self._broken = None, err.reason
            return
        self._records = [(bytes.fromhex(t.sha256), t) for t in doc.tokens]
        self._stamp, self._broken = stamp, None

    def records(self) -> list[TokenRecord]:
        with self._lock:
            self._refresh()
            return [r for _, r in self._records]

    def lookup(self, token: str) -> TokenRecord | None:
        with self._lock:
            self._refresh()
            if self._broken:  # the client is told a fixed sentence (api.errors.SERVER_SIDE)
                raise AuthFileError(self._broken)
            records = self._records
        digest = bytes.fromhex(token_hash(token))
        found = None
        for stored, record in records:  # every entry compared in constant time, no early exit
            if hmac.compare_digest(stored, digest):
                found = record
        return found


@dataclass(frozen=True)
class Client:
    """Who is calling: the token's name and role, or (open service) the peer address."""

    key: str
    role: str | None


bearer = HTTPBearer(auto_error=False, scheme_name="bearer",
                    description="a token from `gcs token add` (roles: viewer, planner, operator)")
BearerCredentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]


@lru_cache
def require(role: str):
    """The dependency that admits callers holding `role` or a stronger one."""
    rank = ROLES.index(role)

    async def dependency(request: Request, credentials: BearerCredentials) -> Client:
        tokens: TokenSet | None = request.app.state.tokens
        if tokens is None:  # open service, on a loopback address only (gcs serve enforces it)
            client = Client(f"address:{request.client.host if request.client else '?'}", None)
        else:
            if credentials is None:
                raise UnauthorizedError("this route needs a bearer token (Authorization: Bearer TOKEN)")
            record = tokens.lookup(credentials.credentials)
            if record is None:
                raise UnauthorizedError("unknown or revoked token", 'Bearer error="invalid_token"')
            if ROLES.index(record.role) < rank:
                raise ForbiddenError(f"this route needs the {role} role; token {record.name!r} "
                                     f"has {record.role}")
            client = Client(f"token:{record.name}", record.role)
        request.state.client = client
        return client

    dependency.role = role  # read by route_role()
    dependency.__name__ = f"require_{role}"
    return dependency


def app_routes(app) -> list:
    """Every route of the app with its full path and dependencies. Recent FastAPI keeps included
    routers as lazy entries in `app.routes`; `iter_route_contexts` flattens them."""
    try:
        from fastapi.routing import iter_route_contexts
    except ImportError:
        return list(app.routes)
    return list(iter_route_contexts(app.routes))


def route_role(route) -> str | None:
    """The role a route declares through `require`, searched through its dependencies."""
    dependant = getattr(route, "dependant", None)
    stack = list(dependant.dependencies) if dependant is not None else []
    while stack:
        dep = stack.pop()
        if getattr(dep.call, "role", None):
            return dep.call.role
        stack.extend(dep.dependencies)
    return None


def undeclared_routes(app) -> list[str]:
    """Routes that neither declare a role nor are public: must be none."""
    out = []
    for route in app_routes(app):
        path = getattr(route, "path", "")
        if path in PUBLIC_PATHS:
            continue
        if route_role(route) is None:
            out.append(f"{','.join(sorted(getattr(route, 'methods', None) or []))} {path}")
    return out

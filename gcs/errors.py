"""Every error class of gcs, and the table of CLI exit codes.

The CLI maps errors to exit codes with `EXIT_CODES` below; the service maps them to HTTP
statuses with `api.errors.STATUS`. Both are keyed by class and looked up along the error's
MRO, and a test checks that every class here has an entry in both. sitl_mock, an
independent model of the vehicle, keeps its own errors.
"""
from __future__ import annotations

import enum


class GcsError(Exception):
    """Base of every error gcs raises on purpose."""

    code = "error"

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


# --- the scenario and the plan ----------------------------------------------------------

class ScenarioError(GcsError):
    """The scenario is malformed; `issues` lists (field path, reason) pairs."""

    code = "invalid_scenario"

    def __init__(self, issues: list[tuple[str, str]]):
        self.issues = list(issues)
        super().__init__("; ".join(f"{loc}: {msg}" if loc else msg for loc, msg in self.issues))


class InputError(ScenarioError):
    """A plan, scenario or session file given to plot/export cannot be read."""

    code = "invalid_input"


class UsageError(GcsError):
    """A command line that cannot work as given (an option without the one it needs, a bad
    connection string); the CLI's usage errors, exit 2 like argparse's own."""

    code = "usage"


class InfeasibleError(GcsError):
    """The scenario is well formed but no admissible intercept exists."""

    code = "infeasible"


class PlanningTimeout(GcsError):
    """Planning exceeded its time budget."""

    code = "timeout"


class SolverError(GcsError):
    """The NLP did not converge to the geometric solution."""

    code = "solver_failed"


class VerificationError(GcsError):
    """A computed path failed the independent verifier; it is never returned as ok."""

    code = "verification_failed"


# --- the vehicle ------------------------------------------------------------------------

class LinkError(GcsError):
    """Talking to the vehicle failed (no heartbeat, socket error, bad connection string)."""

    code = "link_error"


class TransferFailure(str, enum.Enum):
    """How a transfer failed: the vehicle went silent (TIMEOUT, NO_HEARTBEAT) or answered
    and refused (NACK, with its MAV_MISSION_RESULT), asked out of order (SEQUENCE), or
    cancelled the operation (CANCELLED)."""

    TIMEOUT = "timeout"
    NACK = "nack"
    NO_HEARTBEAT = "no_heartbeat"
    SEQUENCE = "sequence"
    CANCELLED = "cancelled"


class TransferError(LinkError):
    """A mission transfer or command failed; `failure` says how, `mission_result` is the
    MAV_MISSION_RESULT name of a NACK (e.g. "MAV_MISSION_NO_SPACE")."""

    code = "transfer_failed"

    def __init__(self, reason: str, failure: TransferFailure,
                 mission_result: str | None = None):
        super().__init__(reason)
        self.failure = TransferFailure(failure)
        self.mission_result = mission_result


# --- files, outputs and the service -----------------------------------------------------

class LogError(GcsError):
    """A session log cannot be read or written."""

    code = "log_error"


class SessionBusyError(LogError):
    """Another writer (another process) holds the session's part file."""

    code = "busy"


class ExportError(GcsError):
    """A plan cannot be exported in the requested form."""

    code = "export_failed"


class PlotError(GcsError):
    """The input cannot be drawn (not an ok plan, unknown axes or format)."""

    code = "plot_failed"


class DemoError(GcsError):
    """The demo could not complete (a bad speedup, or the flight never reached the intercept)."""

    code = "demo_failed"


class NotFoundError(GcsError):
    """The service has no such plan (or no such part of one)."""

    code = "not_found"


class UploadBusyError(GcsError):
    """An upload of this plan is already running."""

    code = "busy"


class ConfigError(GcsError):
    """The service's configuration (flags, GCS_* settings, the vehicles file) is invalid."""

    code = "invalid_config"


class SessionDamagedError(GcsError):
    """A plan's session log cannot be read: it is kept as it is and nothing is appended to it."""

    code = "session_damaged"


class OverloadedError(GcsError):
    """The job waited for a planning worker past its budget: the service, not the input, is at fault."""

    code = "overloaded"


class TooManyRequestsError(GcsError):
    """This client already has as many jobs in flight as it may; others are served meanwhile."""

    code = "too_many_requests"


class StorageError(GcsError):
    """The service's data dir or its index cannot be used (corrupt, empty, not a directory)."""

    code = "storage_error"


class AuthFileError(GcsError):
    """The service's auth file is missing, unreadable or malformed, or a `gcs token` operation
    on it is invalid (an unknown name, a name taken)."""

    code = "auth_file"


class UnauthorizedError(GcsError):
    """A request to the service has no bearer token, or one the auth file does not hold;
    `challenge` is its WWW-Authenticate header."""

    code = "unauthorized"

    def __init__(self, reason: str, challenge: str = "Bearer"):
        super().__init__(reason)
        self.challenge = challenge


class ForbiddenError(GcsError):
    """The request's token has a weaker role than the route needs."""

    code = "forbidden"


# --- CLI exit codes ---------------------------------------------------------------------

EXIT_CODES: dict[type[GcsError], int] = {
    GcsError: 1,
    ScenarioError: 2,
    InputError: 2,
    UsageError: 2,
    InfeasibleError: 3,
    PlanningTimeout: 4,
    SolverError: 5,
    VerificationError: 5,
    LinkError: 6,
    TransferError: 6,
    LogError: 1,
    SessionBusyError: 1,
    ExportError: 1,
    PlotError: 1,
    DemoError: 1,
    # Raised by the service only; listed so that every class has a code.
    NotFoundError: 1,
    UploadBusyError: 1,
    OverloadedError: 1,
    TooManyRequestsError: 1,
    StorageError: 2,  # `gcs serve` with a bad data dir: a usage error, like a bad argument
    ConfigError: 2,
    SessionDamagedError: 1,
    UnauthorizedError: 1,
    ForbiddenError: 1,
    AuthFileError: 2,  # like a bad input file: `gcs serve --auth-file`, `gcs token`
}
EXIT_INTERNAL = 1  # an exception that is not a GcsError: a bug


def lookup(table: dict, err: BaseException, default):
    """The entry of `err`'s most specific class in `table`."""
    for cls in type(err).__mro__:
        if cls in table:
            return table[cls]
    return default


def exit_code(err: BaseException) -> int:
    return lookup(EXIT_CODES, err, EXIT_INTERNAL)

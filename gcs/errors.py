"""One error hierarchy for the whole tool.

The CLI maps these to exit codes and the API to HTTP statuses, each in one place
(`gcs.cli.EXIT_CODES`, `api.errors`).
"""
from __future__ import annotations


class GcsError(Exception):
    """Base of every error gcs raises on purpose."""

    code = "error"

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class ScenarioError(GcsError):
    """The scenario is malformed; `issues` lists (field path, reason) pairs."""

    code = "invalid_scenario"

    def __init__(self, issues: list[tuple[str, str]]):
        self.issues = list(issues)
        super().__init__("; ".join(f"{loc}: {msg}" if loc else msg for loc, msg in self.issues))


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


class LinkError(GcsError):
    """Talking to the vehicle failed (no heartbeat, socket error, bad connection string)."""

    code = "link_error"


class TransferError(LinkError):
    """A mission transfer failed (NACK, timeout, wrong sequence)."""

    code = "transfer_failed"

"""Planning off the event loop: a thread pool (default) or a process pool.

Jobs return plain data so they cross a process boundary: gcs errors do not pickle with
their fields (ScenarioError's issues), so a job returns (error class name, payload) and
the parent raises the error again.
"""
from __future__ import annotations

import asyncio
import logging
import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from gcs import errors
from gcs.plan import Plan

from .errors import OverloadedError

log = logging.getLogger("gcs.api")
_ERRORS = {cls.__name__: cls for cls in (errors.InfeasibleError, errors.PlanningTimeout,
                                         errors.SolverError, errors.VerificationError, errors.GcsError)}


def plan_job(data: dict[str, Any]) -> tuple[str, Any]:
    """Validate and plan one scenario; never raises a gcs error (returns it instead)."""
    from gcs.planner import plan_scenario
    from gcs.scenario import parse_scenario
    try:
        plan = plan_scenario(parse_scenario(data))
    except errors.ScenarioError as err:
        return "ScenarioError", err.issues
    except errors.GcsError as err:
        name = type(err).__name__
        return (name if name in _ERRORS else "GcsError"), err.reason
    except (ArithmeticError, ValueError) as err:
        # Extreme but schema-valid numbers (a 1e307 m turn radius, a 5e-324 m/s speed) overflow inside the
        # search; that is the input's magnitude, not a service fault, so it is a 422.
        log.warning("planner arithmetic failure", exc_info=True)
        return "SolverError", f"numbers out of range for the planner ({type(err).__name__}: {err})"
    return "ok", plan.model_dump(mode="json")


def _warm() -> None:
    import gcs.planner  # noqa: F401  (first import of casadi/pyproj costs about a second)


class PlanRunner:
    def __init__(self, kind: str = "thread", workers: int = 2):
        self.kind = kind
        if kind == "process":
            # spawn, not fork: the server has threads, and a forked child inherits their locks.
            self.pool: Executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        else:
            self.pool = ThreadPoolExecutor(workers, thread_name_prefix="plan")
        self._warmup = [self.pool.submit(_warm) for _ in range(workers)]

    async def plan(self, data: dict[str, Any], timeout_s: float) -> Plan:
        loop = asyncio.get_running_loop()
        fut = loop.run_in_executor(self.pool, plan_job, data)
        try:
            kind, payload = await asyncio.wait_for(fut, timeout_s)
        except asyncio.TimeoutError:
            raise OverloadedError(f"no planning result within {timeout_s:.1f} s: the service is overloaded") from None
        if kind == "ok":
            return Plan.model_validate(payload)
        if kind == "ScenarioError":
            raise errors.ScenarioError([tuple(i) for i in payload])
        raise _ERRORS[kind](payload)

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)

"""Planning off the event loop: a process pool (default) or a thread pool.

Planning is CPU-bound Python and numpy: threads keep the event loop free but share one
interpreter lock, while the process pool runs one planner per process in parallel on
every core (see docs/api.md for the measurements). A process pool is rebuilt if a
worker dies.

Fairness: a client (its token's id when auth is on, else its address) has at most
`per_client` plans in flight, and the runner at most `max_queued`; past the first the
client gets 429, past the second everyone gets 503. So one client posting 64-airspace
scenarios with long budgets holds `per_client` workers and the others keep being served.

Jobs return plain data so they cross a process boundary: gcs errors do not pickle with
their fields (ScenarioError's issues), so a job returns (error class name, payload) and
the parent raises the error again.
"""
from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import signal
import sys
from collections import Counter
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from gcs import errors
from gcs.plan import Plan

log = logging.getLogger("gcs.api")
_ERRORS = {cls.__name__: cls for cls in (errors.InfeasibleError, errors.PlanningTimeout,
                                         errors.SolverError, errors.VerificationError, errors.GcsError)}


def plan_job(data: dict[str, Any], vehicle: dict[str, Any] | None = None) -> tuple[str, Any]:
    """Validate and plan one scenario; never raises a gcs error (returns it instead).

    `vehicle` ({profile, lim_bank_deg, home_amsl_m}, and the airframe's turn_gain and l1_period_s when
    given) plans for that vehicle's limits (with a turn gain below 1, the loiter widening at the
    pursuer's true airspeed).
    """
    from gcs.mavlink.profiles import get_profile
    from gcs.planning.planner import plan_scenario
    from gcs.scenario import parse_scenario
    try:
        scn = parse_scenario(data)
        turn = {k: vehicle[k] for k in ("turn_gain", "l1_period_s") if vehicle and vehicle.get(k) is not None}
        limits = None if vehicle is None else get_profile(
            vehicle["profile"], lim_bank_deg=vehicle["lim_bank_deg"],
            home_amsl_m=vehicle["home_amsl_m"], **turn).limits(scn.altitude_m(), speed_mps=scn.airspeed_mps())
        plan = plan_scenario(scn, limits=limits)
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


def _die_with_parent(parent_pid: int) -> None:
    """Pool initializer: a worker ends when the server does, even one killed with SIGKILL,
    instead of lingering as an orphan (Linux PR_SET_PDEATHSIG; elsewhere shutdown only)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:  # the server died before the signal was armed
        os._exit(0)


def _warm() -> None:
    import gcs.planning.planner  # noqa: F401  (first import of casadi/pyproj costs about a second)


class PlanRunner:
    def __init__(self, kind: str = "process", workers: int = 2, per_client: int = 1, max_queued: int = 8,
                 job: Callable[[dict[str, Any]], tuple[str, Any]] = plan_job):
        self.kind = kind
        self.workers = workers
        self.per_client = per_client
        self.max_queued = max_queued
        self.job = job  # tests inject one that blocks until released
        self.in_flight: Counter[str] = Counter()
        self.pool = self._make_pool()

    def _make_pool(self) -> Executor:
        if self.kind == "process":
            # spawn, not fork: the server has threads, and a forked child inherits their locks.
            pool: Executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                 initializer=_die_with_parent, initargs=(os.getpid(),))
        else:
            pool = ThreadPoolExecutor(self.workers, thread_name_prefix="plan")
        for _ in range(self.workers):
            pool.submit(_warm)
        return pool

    def _admit(self, client: str) -> None:
        # Counted on the event loop only, so no lock; released when the job really ends (a
        # worker keeps running a job whose request timed out).
        if self.in_flight[client] >= self.per_client:
            raise errors.TooManyRequestsError(f"this client already has {self.per_client} plan(s) in flight; "
                                       "retry when one is answered")
        if sum(self.in_flight.values()) >= self.max_queued:
            raise errors.OverloadedError(f"{self.max_queued} plans are already in flight")
        self.in_flight[client] += 1

    def _release(self, client: str) -> None:
        self.in_flight[client] -= 1
        if self.in_flight[client] <= 0:
            del self.in_flight[client]

    async def plan(self, data: dict[str, Any], timeout_s: float, client: str = "",
                   vehicle: dict[str, Any] | None = None) -> Plan:
        loop = asyncio.get_running_loop()
        self._admit(client)
        fut = loop.run_in_executor(self.pool, self.job, *((data,) if vehicle is None else (data, vehicle)))
        fut.add_done_callback(lambda _: self._release(client))
        try:
            kind, payload = await asyncio.wait_for(asyncio.shield(fut), timeout_s)
        except BrokenProcessPool:
            log.error("a planning worker died; restarting the pool")
            self.pool = self._make_pool()
            raise errors.SolverError("the planner process crashed on this scenario") from None
        except asyncio.TimeoutError:
            raise errors.OverloadedError(f"no planning result within {timeout_s:.1f} s: the service is overloaded") from None
        if kind == "ok":
            return Plan.model_validate(payload)
        if kind == "ScenarioError":
            raise errors.ScenarioError([tuple(i) for i in payload])
        raise _ERRORS[kind](payload)

    def close(self) -> None:
        # Wait for the workers to exit (a running plan is bounded by its time budget):
        # without it the server exits first, the workers die of PR_SET_PDEATHSIG holding
        # the pool's semaphores, and multiprocessing warns about leaked semaphores.
        self.pool.shutdown(wait=True, cancel_futures=True)

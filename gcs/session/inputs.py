"""What a command is pointed at: a plan document, a scenario (planned here) or an MCAP
session log (its last plan and the flown track)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from gcs.errors import InputError, ScenarioError
from gcs.plan import Plan
from gcs.scenario import read_json


@dataclass(frozen=True)
class PlanInput:
    """What a plot or export reads from one file: a plan, and a flown track if logged."""

    plan: Plan
    flown: list[tuple[float, float]] | None = None  # (lat, lon) degrees
    source: str = "plan"  # "plan", "scenario" or "session"


def load_input(path: str | Path) -> PlanInput:
    """A plan document, a scenario (planned here) or an MCAP session log (plan + flown track)."""
    path = Path(path)
    if path.suffix == ".mcap":
        return _from_session(path)
    try:
        data = read_json(path)
    except ScenarioError as err:
        raise InputError(err.issues) from None
    if isinstance(data, dict) and ("segments" in data or "status" in data):
        return PlanInput(parse_plan(data, str(path)))
    from gcs.planning.planner import plan_scenario  # the planner pulls in casadi; only load it when needed
    from gcs.scenario import parse_scenario
    return PlanInput(plan_scenario(parse_scenario(data)), source="scenario")


def parse_plan(data: dict, where: str = "plan") -> Plan:
    try:
        return Plan.model_validate(data)
    except ValidationError as err:
        issues = [(where + ":" + ".".join(str(p) for p in e["loc"]), e["msg"]) for e in err.errors()]
        raise InputError(issues) from None


def _from_session(path: Path) -> PlanInput:
    from gcs.session.log import read_session
    log = read_session(path)
    plan = log.last("/plan")
    if plan is None:
        raise InputError([(str(path), "session log holds no /plan message")])
    fixes = [(m["latitude"], m["longitude"]) for m in log.all("/vehicle/fix")]
    return PlanInput(parse_plan(plan, f"{path}:/plan"), fixes or None, "session")



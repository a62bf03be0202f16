"""Re-record the reference sessions in tests/data after an intended change of the planner.

    python tests/regenerate_data.py tests/data

One session per examples/*.json scenario, plus one with an upload flown on the mock
vehicle. It lives in tests/ because it drives gcs against a vehicle (sitl_mock), which
no gcs module may import.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def record(scenario_path: str | Path, out: str | Path, upload_url: str | None = None, **upload) -> Path:
    """Plan a scenario file and write its session (optionally with an upload) to `out`."""
    from gcs.planning.planner import plan_scenario
    from gcs.scenario import load_scenario
    from gcs.session.recorder import UploadOptions, record_plan, record_upload

    plan = plan_scenario(load_scenario(scenario_path))
    record_plan(out, plan)
    if upload_url:
        record_upload(out, plan, UploadOptions(connect=upload_url, **upload))
    return Path(out)


def regenerate(out_dir: Path, examples: Path) -> list[Path]:
    """Re-record tests/data: every example scenario, and one upload flown on the mock vehicle."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [record(p, out_dir / f"{p.stem}.mcap") for p in sorted(examples.glob("*.json"))]
    from sitl_mock import MockVehicle
    from gcs.scenario import load_scenario
    pursuer = load_scenario(examples / "bangladesh.json").pursuer
    # The mock starts at the scenario's start point so the recorded flight follows the plan.
    with MockVehicle(listen="udpin:127.0.0.1:0", speedup=50, home=(pursuer.lat, pursuer.lon, 10.0),
                     heading_deg=pursuer.heading_deg) as vehicle:
        written.append(record(examples / "bangladesh.json", out_dir / "bangladesh-upload.mcap",
                              upload_url=f"udpout:127.0.0.1:{vehicle.port}", start=True, track_s=5.0))
    return written


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tests/regenerate_data.py")
    p.add_argument("out_dir", type=Path, nargs="?", default=ROOT / "tests" / "data")
    p.add_argument("--examples", type=Path, default=ROOT / "examples")
    args = p.parse_args(argv)
    for path in regenerate(args.out_dir, args.examples):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

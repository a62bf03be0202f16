"""The layer contracts of pyproject.toml hold (README "Layout"): import-linter, as CI runs it."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_import_contracts_are_kept():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    assert exe, "lint-imports (import-linter, in the test extra) is not installed"
    run = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "BROKEN" not in run.stdout and "KEPT" in run.stdout
    # Every layer named in the README is under contract.
    for name in ("planning imports neither", "mavlink sees the typed plan only", "sitl_mock is an independent",
                 "no import cycles anywhere"):
        assert name in run.stdout

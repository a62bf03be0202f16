"""Writing a command's output file: a path that cannot be written is one line, not a traceback."""
from __future__ import annotations

from pathlib import Path

from gcs.errors import GcsError


def write_output(path: str | Path, data: str | bytes) -> None:
    """Write `data` to `path`, creating its directory."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)
    except OSError as err:
        raise GcsError(f"cannot write {path}: {err.strerror or err}") from None


# Input suffixes dropped from a default output name, longest first: `gcs plan --out`
# writes NAME.plan.json, and `gcs export NAME.plan.json -f qgc` should give NAME.plan.
INPUT_SUFFIXES = (".plan.json", ".json", ".mcap")


def default_stem(input_path: str, name: str | None = None) -> str:
    """The default output name's stem: the input file's name without its suffix, or for
    stdin (-) the plan's own `name` (the scenario's), else "stdin"."""
    if input_path == "-":
        return Path(name).name if name else "stdin"  # a name is not a path
    base = Path(input_path).name
    for suffix in INPUT_SUFFIXES:
        if base.lower().endswith(suffix) and len(base) > len(suffix):
            return base[: -len(suffix)]
    return Path(base).stem or base

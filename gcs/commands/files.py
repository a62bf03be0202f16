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


def default_stem(input_path: str) -> str:
    """The default output name's stem for an input file ("stdin" for -)."""
    return "stdin" if input_path == "-" else Path(input_path).stem

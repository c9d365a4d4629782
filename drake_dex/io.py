"""Atomic writes: results and checkpoints are never left half-written."""

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np


def atomic_write(path: Path | str, write: Callable[[IO], None], binary: bool = False) -> Path:
    """Calls `write(file)` on a temporary file beside `path`, then renames it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    # Make the rename itself durable.
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    return path


def jsonable(value: Any) -> Any:
    """`value` with numpy types converted and NaN/inf as None, for JSON."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN or infinity
    return value


def write_json(path: Path | str, data: dict) -> Path:
    """Writes `data` (numpy values allowed) as indented JSON, atomically."""
    return atomic_write(path, lambda f: json.dump(jsonable(data), f, indent=2, sort_keys=False))


def write_text(path: Path | str, text: str) -> Path:
    return atomic_write(path, lambda f: f.write(text))


def write_rows_csv(path: Path | str, rows: list[dict], columns: list[str] | None = None) -> Path:
    """Numeric rows as CSV (%.6g), atomically; columns default to the first row's keys, and a
    row without a column writes nan there."""
    columns = columns or list(rows[0])
    lines = [",".join(f"{row.get(c, float('nan')):.6g}" for c in columns) for row in rows]
    return write_text(path, "\n".join([",".join(columns), *lines]) + "\n")


def write_png(path: Path | str, figure, dpi: int = 100) -> Path:
    """Saves a matplotlib figure as PNG, atomically, and closes it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda f: figure.savefig(f, format="png", dpi=dpi), binary=True)
    finally:
        plt.close(figure)

"""JSON cache of the references, one file per (task, variant), written atomically."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

DEFAULT_DIR = Path("runs") / "references"


def cache_path(task: str, variant: str, cache_dir: Path | None = None) -> Path:
    """The cache file of (task, variant); a task file outside the package (a path) is cached
    under its file name (its fingerprint tells copies apart)."""
    name = Path(task).stem if task.endswith(".toml") else task
    safe = "".join(c if c.isalnum() or c in "-_.=+" else "_" for c in f"{name}__{variant}")
    return Path(cache_dir or DEFAULT_DIR) / f"{safe}.json"


def load(task: str, variant: str, cache_dir: Path | None = None) -> dict | None:
    """The cached reference, or None if missing or unreadable."""
    path = cache_path(task, variant, cache_dir)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def save(record: dict, task: str, variant: str, cache_dir: Path | None = None) -> Path:
    """Write ``record`` to a temporary file in the cache folder, then ``os.replace`` it."""
    path = cache_path(task, variant, cache_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(record, fh, indent=1)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path

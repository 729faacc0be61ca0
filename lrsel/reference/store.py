"""Where the references live, one JSON file per (task, variant), written atomically.

* **Shipped**: the nominal tasks' references come inside the package
  (``lrsel/reference/data/TASK__nominal.json``), so every install has them.
* **Per-user cache**: references computed by ``lrsel reference TASK --variant V`` go to the
  platform's user cache folder (``$XDG_CACHE_HOME/lrsel/references``, by default
  ``~/.cache/lrsel/references`` on Linux; ``platformdirs.user_cache_path``), the same from
  any working directory.

A record is used only while its fingerprint matches the current model, task and method
(``lrsel.reference.compute.fingerprint``).
"""

from __future__ import annotations

import json
from pathlib import Path

SHIPPED_DIR = Path(__file__).resolve().parent / "data"


def user_cache_dir() -> Path:
    """The per-user cache folder of the references (not created here)."""
    from platformdirs import user_cache_path

    return user_cache_path("lrsel", appauthor=False) / "references"


def cache_path(task: str, variant: str, cache_dir: Path | None = None) -> Path:
    """The user cache file of (task, variant); a task file outside the package (a path) is
    cached under its file name (its fingerprint tells copies apart)."""
    return Path(cache_dir or user_cache_dir()) / _file_name(task, variant)


def _file_name(task: str, variant: str) -> str:
    name = Path(task).stem if task.endswith(".toml") else task
    return (
        "".join(c if c.isalnum() or c in "-_.=+" else "_" for c in f"{name}__{variant}") + ".json"
    )


def shipped_path(task: str, variant: str) -> Path:
    return SHIPPED_DIR / _file_name(task, variant)


def read(path: Path) -> dict | None:
    """The record in ``path``, or None if missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def load(task: str, variant: str, cache_dir: Path | None = None) -> dict | None:
    """The cached reference (``cache_dir`` or the user cache), or None."""
    return read(cache_path(task, variant, cache_dir))


def candidates(task: str, variant: str, cache_dir: Path | None = None) -> list[Path]:
    """Where to look for a reference, in order: ``cache_dir`` alone if given, else the user
    cache, then the shipped references."""
    if cache_dir is not None:
        return [cache_path(task, variant, cache_dir)]
    return [cache_path(task, variant), shipped_path(task, variant)]


def save(record: dict, task: str, variant: str, cache_dir: Path | None = None) -> Path:
    """Write ``record`` to the cache folder (``cache_dir`` or the user cache)."""
    return _write(record, cache_path(task, variant, cache_dir), indent=1)


def ship(record: dict) -> Path:
    """Write ``record`` (compact) among the shipped references, for a release: the nominal
    tasks' references are recomputed and shipped with
    ``python scripts/compute_references.py --ship`` when the model, task or method changes."""
    return _write(record, shipped_path(record["task"], record["variant"]), indent=None)


def _write(record: dict, path: Path, indent: int | None) -> Path:
    """Write strict JSON (``lrsel.records.write_json``: atomic, no NaN/Infinity)."""
    from lrsel.records import write_json

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, record, indent)
    return path

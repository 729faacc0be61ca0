"""Where the MJCF models and task specifications live.

In an installed wheel they are the subpackages ``lrsel/models`` and ``lrsel/tasks``; in a
source checkout they are the top-level ``models/`` and ``tasks/`` folders beside ``lrsel/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _folder(name: str) -> Path:
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"lrsel data folder {name!r} is missing from {_PACKAGE}")


def models_dir() -> Path:
    return _folder("models")


def tasks_dir() -> Path:
    return _folder("tasks")

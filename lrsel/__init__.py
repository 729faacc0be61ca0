"""lrsel: MuJoCo tasks and agents of "Learning Parameter Selection in Continuous RL"."""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["load", "__version__"]


def load(task: str, variant: str = "nominal", seed=None):
    """Return the dm_control ``control.Environment`` of ``task`` under ``variant``.

    Imported lazily so that the numerical building blocks do not pull in dm_control.
    """
    from lrsel.loading import load as _load

    return _load(task, variant=variant, seed=seed)

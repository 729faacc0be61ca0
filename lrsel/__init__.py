"""lrsel: MuJoCo tasks and agents of "Learning Parameter Selection in Continuous RL"."""

from __future__ import annotations

import os

# Nothing in lrsel renders with OpenGL. On a machine without a display, keep dm_control from
# probing GLFW (which only prints a warning); set MUJOCO_GL=egl yourself to render headless.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "disable"

__version__ = "0.1.0"
__all__ = ["load", "__version__"]


def load(task: str, variant: str = "nominal", seed=None):
    """Return the dm_control ``control.Environment`` of ``task`` under ``variant``.

    Imported lazily so that the numerical building blocks do not pull in dm_control.
    """
    from lrsel.loading import load as _load

    return _load(task, variant=variant, seed=seed)

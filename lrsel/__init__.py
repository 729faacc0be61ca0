"""lrsel: MuJoCo tasks and agents of "Learning Parameter Selection in Continuous RL"."""

from __future__ import annotations

import os

from lrsel.resources import tasks_dir

# Only rendering (``lrsel render``, ``lrsel.gym`` with ``render_mode``) uses OpenGL. On a
# machine without a display, keep dm_control from probing GLFW (which only prints a
# warning); ``lrsel.rendering`` switches to EGL when a rendering entry point asks for it
# before MuJoCo is imported, or set MUJOCO_GL=egl yourself to render headless.
GL_DISABLED_BY_LRSEL = "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY")
if GL_DISABLED_BY_LRSEL:
    os.environ["MUJOCO_GL"] = "disable"

__version__ = "0.1.0"

#: The task names ``load`` accepts (like dm_control's ``suite.ALL_TASKS``).
ALL_TASKS: tuple[str, ...] = tuple(sorted(p.stem for p in tasks_dir().glob("*.toml")))

__all__ = ["ALL_TASKS", "load", "__version__"]


def load(task: str, variant: str = "nominal", seed=None):
    """Return the dm_control ``control.Environment`` of ``task`` under ``variant``; ``seed``
    is an int, a ``numpy.random.Generator``, a ``numpy.random.RandomState`` or None
    (``lrsel.seeding.random_streams``).

    Imported lazily so that the numerical building blocks do not pull in dm_control.
    """
    from lrsel.loading import load as _load

    return _load(task, variant=variant, seed=seed)

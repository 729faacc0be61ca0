import os

import pytest

os.environ.setdefault("MUJOCO_GL", "disable")


@pytest.fixture(autouse=True)
def _private_user_cache(tmp_path_factory, monkeypatch):
    """Tests never read or write the real per-user cache (computed references)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))


@pytest.fixture(params=["compiled", "python"])
def kernel_loops(request, monkeypatch):
    """``run_as(module)``: the kernels of a ``lrsel.kernels*`` module compiled (numba, when
    installed) or replaced by their plain Python loops; returns the mode's name."""

    def run_as(module) -> str:
        if request.param == "python":
            for name in module.NAMES:
                fn = getattr(module, name)
                monkeypatch.setattr(module, name, getattr(fn, "py_func", fn))
        return request.param

    return run_as

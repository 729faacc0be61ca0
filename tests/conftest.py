import os

import pytest

os.environ.setdefault("MUJOCO_GL", "disable")


@pytest.fixture(autouse=True)
def _private_user_cache(tmp_path_factory, monkeypatch):
    """Tests never read or write the real per-user cache (computed references)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "xdg-cache"))

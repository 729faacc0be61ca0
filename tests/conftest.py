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


@pytest.fixture
def kernel_used_by(monkeypatch):
    """``check(module, name, agent, overrides)``: replace kernel ``name`` of ``module`` by a
    stub that raises and assert the stub is reached in the first pendulum trial of
    ``agent``, proof that the comparisons of the kernel with its reference exercised the
    kernel path."""
    from lrsel import kernels
    from lrsel.agents import agent_class
    from lrsel.experiment import RunConfig, run_repetition
    from lrsel.spec import load_spec

    class Called(Exception):
        pass

    def check(module, name: str, agent: str, overrides: dict | None = None) -> None:
        def stub(*args):
            raise Called(name)

        monkeypatch.setattr(kernels, "ENABLED", True)
        monkeypatch.setattr(module, name, stub)
        params = agent_class(agent).resolve_params(load_spec("pendulum-swingup"), overrides)
        with pytest.raises(Called):
            run_repetition(RunConfig("pendulum-swingup", agent, params, trials=1), 0)

    return check

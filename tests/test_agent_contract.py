"""The contract every registered agent keeps, on every task and on renamed copies of them."""

import copy
from pathlib import Path

import numpy as np
import pytest

import lrsel
from lrsel.agents import AGENTS, Agent, agent_class
from lrsel.experiment import RunConfig, run_repetition
from lrsel.resources import tasks_dir
from lrsel.spec import load_spec, task_names


def renamed_copy(folder: Path, task: str) -> str:
    """The task file saved under another name outside the package (model by file name)."""
    text = (tasks_dir() / f"{task}.toml").read_text()
    text = text.replace(f'name = "{task}"', f'name = "my-{task}"', 1)
    path = folder / f"my-{task}.toml"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def tasks(tmp_path_factory) -> list[str]:
    folder = tmp_path_factory.mktemp("tasks")
    return task_names() + [renamed_copy(folder, t) for t in task_names()]


CASES = [(a, i) for a in AGENTS for i in range(2 * len(task_names()))]


def trial(env, agent, record: list | None = None) -> None:
    ts = env.reset()
    s = ts.observation["state"]
    agent.begin_trial(s)
    while True:
        a = agent.act(s)
        if record is not None:
            record.append(np.array(a, dtype=float))
        ts = env.step(a)
        s2 = ts.observation["state"]
        agent.observe(s, a, ts.reward, s2, ts.last() and ts.discount == 0.0)
        s = s2
        if ts.last():
            break
    agent.end_trial()


def probe_states(spec, n: int = 5) -> np.ndarray:
    rng = np.random.default_rng(1)
    scale = np.where(np.isfinite(spec.observation_limit), spec.observation_limit, 1.0)
    return rng.uniform(-0.5, 0.5, (n, spec.state_dim)) * scale


@pytest.mark.parametrize("agent,task_index", CASES)
def test_agent_contract(agent, task_index, tasks, tmp_path):
    task = tasks[task_index]
    spec = load_spec(task)
    cls = agent_class(agent)

    # builds with no missing default, and one trial runs through the runner
    built = cls.build(spec, {}, rng=0)
    assert built.p == cls.resolve_params(spec)
    rows = run_repetition(RunConfig(task, agent, built.p, trials=1), 0)
    assert len(rows) == 1 and rows[0][3] >= 1 and np.isfinite(rows[0][1])

    env = lrsel.load(task, seed=0)
    a = cls.build(spec, {}, rng=0)
    trial(env, a)  # something learned, so the checks below see a non-trivial state
    probes = probe_states(spec)
    try:
        g1 = [a.greedy_action(s) for s in probes]
    except NotImplementedError:
        has_greedy = False
    else:
        has_greedy = True
        g2 = [a.greedy_action(s) for s in probes]
        np.testing.assert_array_equal(g1, g2)  # the same action twice

    # greedy_action leaves the agent unchanged: a twin that never called it acts the same
    twin = copy.deepcopy(a)
    if has_greedy:
        for s in probes:
            a.greedy_action(s)
    env_a, env_b = lrsel.load(task, seed=5), lrsel.load(task, seed=5)
    acts_a, acts_b = [], []
    trial(env_a, a, acts_a)
    trial(env_b, twin, acts_b)
    np.testing.assert_array_equal(np.array(acts_a), np.array(acts_b))

    # save -> load gives identical actions (random state included)
    path = tmp_path / "agent.pkl"
    a.save(path)
    loaded = Agent.load(path, task=spec)
    assert type(loaded) is cls
    for s in probes:
        np.testing.assert_array_equal(a.act(s), loaded.act(s))
        if has_greedy:
            np.testing.assert_array_equal(a.greedy_action(s), loaded.greedy_action(s))

    # what a viewer needs comes from the documented methods and has the documented shapes
    axes = [np.linspace(-1, 1, 3), np.linspace(-1, 1, 2)] + [0.0] * (spec.state_dim - 2)
    V = a.value_map(axes)
    if V is not None:
        assert V.shape == (3, 2) + (1,) * (spec.state_dim - 2) and np.isfinite(V).all()
    P = a.policy_map(axes)
    if P is not None:
        assert P.shape == (3, 2) + (1,) * (spec.state_dim - 2) + (spec.action_dim,)
    domain = a.state_domain()
    if domain is not None:
        assert all(np.shape(b) == (spec.state_dim,) for b in domain)
    for states in a.stored_samples().values():
        assert states.ndim == 2 and states.shape[1] == spec.state_dim


def test_every_agent_has_a_family_and_a_description():
    for name, cls in AGENTS.items():
        assert cls.name == name and cls.tags and cls.description()
        assert all(p.doc for p in cls.params.values())


def test_agent_files_are_checked_on_load(tmp_path):
    spec = load_spec("pendulum-swingup")
    agent = agent_class("vgbp-td").build(spec, {}, rng=0)
    path = tmp_path / "a.agent"
    agent.save(path)
    from lrsel.errors import UserError

    with pytest.raises(UserError, match="not on 'arm-regulator'"):
        Agent.load(path, task=load_spec("arm-regulator"))
    with pytest.raises(UserError, match="holds agent 'vgbp-td', not 'vgbp-lstd'"):
        agent_class("vgbp-lstd").load(path)
    (tmp_path / "junk").write_bytes(b"\x80\x04not a pickle")
    with pytest.raises(UserError, match="not an lrsel agent file"):
        Agent.load(tmp_path / "junk")

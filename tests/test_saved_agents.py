"""Agents saved before a per-step attribute existed keep loading and learning.

Speed work added derived attributes to blocks that agent files pickle (the process model's
wrapped components, the angle test's remembered norm, MLAC's policy neighbours). A file
written before them lacks them; such an agent must learn on exactly as a fresh copy does.
"""

import pickle

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, new_agent, repetition
from lrsel.spec import load_spec

TASK = "pendulum-swingup"


def strip(agent) -> None:
    """Remove what a file of the earlier code would not hold."""
    model = getattr(agent, "model", None)
    if model is not None:
        del model.__dict__["wrapped_indices"]
    angle = getattr(agent, "angle", None)
    if angle is not None:
        angle.__dict__.pop("_previous_norm", None)
    agent.__dict__.pop("_policy_near", None)


@pytest.mark.parametrize("name", ["vgbp-lstd", "mlac", "vac-lstd"])
def test_an_agent_without_the_new_attributes_learns_on_identically(name):
    params = agent_class(name).resolve_params(load_spec(TASK))
    config = RunConfig(TASK, name, params, trials=2)
    agent = new_agent(config, 0)
    repetition(config, 0, agent=agent)
    old = pickle.loads(pickle.dumps(agent))
    strip(old)
    old = pickle.loads(pickle.dumps(old))  # unpickled as an old file would be
    assert getattr(old, "model", None) is None or old.model.wrapped_indices == [0]
    rows = [np.array(repetition(config, 1, agent=a).rows)[:, [1, 2, 3]] for a in (agent, old)]
    np.testing.assert_array_equal(rows[0], rows[1])

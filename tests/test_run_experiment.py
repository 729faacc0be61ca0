"""run_experiment runs its repetitions and returns the summary it wrote."""

import json

from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, run_experiment
from lrsel.spec import load_spec


def test_run_experiment_writes_and_returns_the_summary(tmp_path):
    spec = load_spec("pendulum-swingup")
    params = agent_class("zero").resolve_params(spec)
    config = RunConfig("pendulum-swingup", "zero", params, trials=2, reps=2, seed=1)
    summary = run_experiment(config, tmp_path, workers=1, progress=False)
    assert summary["repetitions"] == [0, 1] and summary["trials"] == 2
    assert json.loads((tmp_path / "summary.json").read_text()) == summary

"""The models' visual elements (cameras, lights, materials, floor and backdrop) change no
trajectory, and the fixed cameras see the task."""

import json
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from dm_control.mujoco import wrapper

from lrsel.domains import PHYSICS
from lrsel.loading import discard_visuals, model_spec
from lrsel.spec import load_spec
from lrsel.variants import resolve_variant

CASES = [
    ("pendulum-swingup", "nominal"),
    ("pendulum-swingup", "setup"),
    ("arm-regulator", "nominal"),
    ("arm-regulator", "ideal"),
]


def _trajectory(model: mujoco.MjModel, task, start, actions, n_sub) -> np.ndarray:
    """[qpos, qvel, qacc] after every control step of ``actions`` held for ``n_sub`` steps."""
    physics = PHYSICS[task.domain].from_model(wrapper.MjModel(model))
    physics.set_task_state(start)
    d = physics.data
    rows = []
    for a in actions:
        physics.set_control(a)
        physics.step(n_sub)
        rows.append(np.concatenate([d.qpos, d.qvel, d.qacc]))
    return np.array(rows)


@pytest.mark.parametrize("task_name, variant", CASES)
def test_visual_elements_change_no_trajectory(task_name, variant):
    """The model as shipped against the same model with every visual element discarded:
    bit-identical states under a fixed swinging action sequence from each start."""
    task = load_spec(task_name)
    resolved = resolve_variant(task, variant)
    full = model_spec(task, resolved).compile()
    bare = discard_visuals(model_spec(task, resolved)).compile()
    assert full.ncam == 1 and full.nlight >= 1 and full.nmat >= 3 and full.ntex >= 1
    assert full.ngeom > 0
    # Nothing in these models collides, so every geom is visual: the bare model has none.
    assert (bare.ncam, bare.nlight, bare.nmat, bare.ntex, bare.ngeom) == (0, 0, 0, 0, 0)
    n_sub = int(round(task.control_period / full.opt.timestep))
    k = np.arange(120)[:, None]
    square = np.where((k // 7) % 2 == 0, task.action_high, task.action_low)
    actions = square * np.linspace(1.0, 0.4, 120)[:, None]
    for start in task.initial_states:
        a = _trajectory(full, task, start, actions, n_sub)
        b = _trajectory(bare, task, start, actions, n_sub)
        assert np.ptp(a[:, 0]) > 0.1  # the system really moved
        np.testing.assert_array_equal(a, b)


_RENDER = r"""
import json, sys
import numpy as np
import lrsel
from lrsel.render import render_frame

out = {}
for task, states, colour in [
    ("pendulum-swingup", {"right": [1.2, 0.0], "left": [-1.2, 0.0]}, "bob"),
    ("arm-regulator", {"up": [1.0, 0.0, 0.0, 0.0], "down": [-1.0, 0.0, 0.0, 0.0]}, "link2"),
]:
    env = lrsel.load(task)
    env.reset()
    m = env.physics.model
    rgb = m.mat_rgba[m.name2id(colour, "material"), :3] * 255
    for name, s in states.items():
        env.physics.set_task_state(s)
        img = render_frame(env.physics, 320, 240).astype(float)
        mask = np.abs(img - rgb).max(axis=2) < 60
        ys, xs = np.nonzero(mask)
        out[f"{task}/{name}"] = {
            "shape": img.shape, "std": float(img.std()),
            "colours": int(len(np.unique(img.reshape(-1, 3), axis=0))),
            "marked": int(mask.sum()), "x": float(xs.mean()), "y": float(ys.mean()),
        }
print(json.dumps(out))
"""


def test_rendered_frames_show_the_bodies_where_the_state_puts_them():
    """Headless EGL frames from the fixed cameras are not blank, and show the bob (pendulum)
    or link 2 (arm) on the side the state puts it: the pendulum is seen along its hinge axis
    with positive θ to the right, the arm from above with positive ψ1 upwards."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-c", _RENDER], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    frames = json.loads(proc.stdout)
    for f in frames.values():
        assert f["shape"] == [240, 320, 3]
        assert f["std"] > 20 and f["colours"] > 200  # a lit scene, not a blank frame
        assert f["marked"] > 50  # the coloured body is in view
    assert frames["pendulum-swingup/right"]["x"] > 160 + 30
    assert frames["pendulum-swingup/left"]["x"] < 160 - 30
    assert frames["arm-regulator/up"]["y"] < 120 - 20  # image rows grow downwards
    assert frames["arm-regulator/down"]["y"] > 120 + 20

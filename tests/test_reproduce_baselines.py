"""The C6.3 metrics of scripts/reproduce_baselines.py on curves whose answer is known."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_baselines.py"
_spec = importlib.util.spec_from_file_location("reproduce_baselines", _PATH)
rb = importlib.util.module_from_spec(_spec)
sys.modules["reproduce_baselines"] = rb  # dataclasses look their module up there
_spec.loader.exec_module(rb)


def test_steepest_rise_finds_the_step_of_a_step_curve():
    # flat at -4000 up to trial 30 (1-based), -1000 from trial 31 on: the 5-trial moving
    # mean attributed to trial k rises by 600 at each of trials 31..35; the first is the max
    curve = np.where(np.arange(1, 101) <= 30, -4000.0, -1000.0)
    assert rb.steepest_rise(curve) == 31


def test_steepest_rise_on_a_ramp_with_a_kink():
    # slope 1 per trial, then 10 per trial from trial 41: the moving mean's increments are
    # 1 until its window reaches trial 41 and grow to 10 once the window is past the kink
    k = np.arange(1, 81, dtype=float)
    curve = np.where(k <= 40, k, 40 + 10 * (k - 40))
    t = rb.steepest_rise(curve)
    assert 45 <= t <= 46
    moving = np.convolve(curve, np.ones(5) / 5, mode="valid")
    assert np.diff(moving)[t - 6] == np.diff(moving).max()

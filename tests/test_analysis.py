"""Per-repetition metrics of lrsel.analysis on flags whose answer is known by hand."""

import math

import numpy as np

from lrsel.analysis import first_trial_with


def test_first_trial_with_is_one_based_and_nan_when_never():
    flags = np.array([[0, 0, 1, 0, 1], [0, 0, 0, 0, 0], [1, 0, 0, 0, 0]], dtype=float)
    got = first_trial_with(flags)
    assert got[0] == 3 and math.isnan(got[1]) and got[2] == 1


def test_first_trial_with_treats_a_missing_metric_as_unset():
    # NaN: a trial without the metric (e.g. a task without a success region) never counts
    flags = np.array([[np.nan, np.nan, 1.0, 1.0], [np.nan, np.nan, np.nan, np.nan]])
    got = first_trial_with(flags)
    assert got[0] == 3 and math.isnan(got[1])

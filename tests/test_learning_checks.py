"""The repetition rule of the slow learning tests (tests/learning.py)."""

from fractions import Fraction

import learning
import pytest


@pytest.mark.parametrize(
    ("passed", "n"),
    [(20, 2), (19, 2), (18, 3), (16, 3), (15, 4), (12, 6), (7, 11), (5, 17)],
)
def test_repetitions_make_a_miss_less_likely_than_one_percent(passed, n):
    # by hand: (1 - 18/20)^2 = 0.01 is not below 0.01, so 18 of 20 needs 3; 5 of 20:
    # 0.75^16 = 0.01002, 0.75^17 = 0.0075
    assert learning.repetitions_for(passed) == n
    fail = Fraction(20 - passed, 20)
    assert fail**n < Fraction(1, 100) and (n == 2 or fail ** (n - 1) >= Fraction(1, 100))


def test_repetitions_are_tried_in_order_until_one_passes(monkeypatch):
    tried = []

    def passes_at_two(rep):
        tried.append(rep)
        return rep == 2, (rep,)

    monkeypatch.setitem(learning.CHECKS, "fake", (passes_at_two, 15))  # n = 4
    learning.assert_one_repetition_passes("fake")
    assert tried == [0, 1, 2]


def test_no_passing_repetition_fails_with_every_repetitions_figures(monkeypatch):
    monkeypatch.setitem(learning.CHECKS, "never", (lambda rep: (False, (rep * 10,)), 18))
    with pytest.raises(
        pytest.fail.Exception, match=r"first 3 .*\[\(0, \(0,\)\), \(1, \(10,\)\), \(2, \(20,\)\)\]"
    ):
        learning.assert_one_repetition_passes("never")

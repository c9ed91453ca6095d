"""The interval formulas, against their definitions on small samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from evaluation.statistics import Z95, mean_interval, sem, wilson


def test_sem_and_the_interval_by_hand():
    values = [9, 10, 12, 13]
    mean = 11.0
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 3)
    assert sem(values) == pytest.approx(sd / 2)
    assert mean_interval(values) == pytest.approx((mean, sd / 2, Z95 * sd / 2))
    assert math.isnan(sem([4.0])) and mean_interval([4.0]) == (4.0, pytest.approx(math.nan,
                                                                                nan_ok=True), 0.0)


@given(st.integers(0, 200), st.integers(1, 200))
def test_wilson_holds_the_rate_and_stays_in_zero_one(successes, n):
    successes = min(successes, n)
    lo, hi = wilson(successes, n)
    assert 0.0 <= lo <= successes / n <= hi <= 1.0


def test_wilson_by_its_formula():
    p, n, z = 0.8, 10, Z95
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson(8, 10) == pytest.approx((centre - half, centre + half))

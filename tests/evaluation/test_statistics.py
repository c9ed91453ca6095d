"""The interval formulas, against their definitions on small samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from evaluation.results.statistics import (
    Z95,
    bootstrap_interval,
    clip_interval,
    mean_bounds,
    mean_interval,
    sem,
    wilson,
)


def test_sem_and_the_interval_by_hand():
    values = [9, 10, 12, 13]
    mean = 11.0
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 3)
    assert sem(values) == pytest.approx(sd / 2)
    t3 = 3.182446305284263  # Student's t, 3 degrees of freedom, 97.5%
    assert mean_interval(values) == pytest.approx((mean, sd / 2, t3 * sd / 2))
    one = mean_interval([4.0])
    assert one[0] == 4.0 and math.isnan(one[1]) and math.isnan(one[2])


@given(st.lists(st.sampled_from([-1.0, 0.0, 1.0]), min_size=2, max_size=40),
       st.integers(0, 2**32 - 1))
def test_a_bootstrap_interval_of_paired_differences_stays_in_their_range(diffs, seed):
    lo, hi = bootstrap_interval(diffs, np.random.default_rng(seed), resamples=200)
    assert min(diffs) <= lo <= hi <= max(diffs)


def test_the_bootstrap_interval_covers_like_the_t_interval_on_a_large_sample():
    x = np.random.default_rng(0).normal(10.0, 2.0, size=400)
    mean, _, half = mean_interval(x)
    lo, hi = bootstrap_interval(x, np.random.default_rng(1))
    assert lo == pytest.approx(mean - half, abs=0.05) and hi == pytest.approx(mean + half,
                                                                               abs=0.05)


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


@given(st.lists(st.integers(0, 16), min_size=2, max_size=6))
def test_a_mean_interval_on_a_few_episodes_stays_within_zero_and_the_step_limit(steps):
    lo, hi = mean_bounds(steps, 0, 16)
    assert 0 <= lo <= np.mean(steps) <= hi <= 16


def test_a_clipped_interval_keeps_its_inside_and_its_nan():
    assert mean_bounds([0, 0, 16], 0, 16) == (0.0, 16.0)  # t: 5.33 +- 22.95
    mean, _, half = mean_interval([9, 10, 12, 13])
    assert mean_bounds([9, 10, 12, 13], 0, 16) == pytest.approx((mean - half, mean + half))
    assert clip_interval((-3.0, 20.0), 0, 16) == (0.0, 16.0)
    lo, hi = mean_bounds([5.0], 0, 16)
    assert math.isnan(lo) and math.isnan(hi)

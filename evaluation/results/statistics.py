"""The interval formulas every table uses: one definition each, so a success rate or a mean
carries the same interval in a run's summary, a sweep's and a report. Wilson for proportions,
Student's t for means, a percentile bootstrap for paired differences (which keeps a difference
of proportions inside [-1, 1])."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.stats import t as t_dist

#: the normal quantile of a two-sided 95% interval
Z95 = 1.96


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # the interval always holds p (exactly at 0 and 1, where rounding would put it outside)
    return (float(min(max(centre - half, 0.0), p)), float(max(min(centre + half, 1.0), p)))


def sem(values: Sequence[float] | np.ndarray) -> float:
    """Standard error of the mean (sample standard deviation / sqrt(n)); NaN below two
    values."""
    x = np.asarray(values, dtype=float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def mean_interval(values: Sequence[float] | np.ndarray, level: float = 0.95
                  ) -> tuple[float, float, float]:
    """The mean, its standard error and the half-width of its Student-t interval at
    ``level`` (NaN below two values)."""
    x = np.asarray(values, dtype=float)
    error = sem(x)
    if len(x) < 2:
        return float(x.mean()) if len(x) else float("nan"), error, float("nan")
    return float(x.mean()), error, float(t_dist.ppf(0.5 + level / 2, len(x) - 1) * error)


def mean_bounds(values: Sequence[float] | np.ndarray, low: float, high: float,
                level: float = 0.95) -> tuple[float, float]:
    """The Student-t interval of the mean of ``values`` cut to ``[low, high]``, the range
    their mean can take (steps lie between 0 and the step limit, and a t interval on a few
    episodes can reach beyond both); NaN below two values."""
    mean, _, half = mean_interval(values, level)
    return clip_interval((mean - half, mean + half), low, high)


def clip_interval(interval: tuple[float, float], low: float, high: float
                  ) -> tuple[float, float]:
    """An interval cut to what is possible, ``[low, high]`` (NaN ends stay NaN)."""
    lo, hi = interval
    return (float(min(max(lo, low), high)) if np.isfinite(lo) else float(lo),
            float(max(min(hi, high), low)) if np.isfinite(hi) else float(hi))


def bootstrap_interval(values: Sequence[float] | np.ndarray, rng: np.random.Generator,
                       resamples: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """A percentile bootstrap interval of the mean of ``values`` (paired differences, say):
    it lies within the values' range, so a difference of two proportions stays in [-1, 1].
    NaN below two values."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return (float("nan"), float("nan"))
    means = x[rng.integers(0, len(x), size=(resamples, len(x)))].mean(axis=1)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return (float(lo), float(hi))

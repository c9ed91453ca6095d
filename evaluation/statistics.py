"""The interval formulas every table uses: one definition each, so a success rate or a mean
carries the same interval in a run's summary, a sweep's and a report."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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


def mean_interval(values: Sequence[float] | np.ndarray, z: float = Z95
                  ) -> tuple[float, float, float]:
    """The mean, its standard error and the half-width of its normal interval (``z``
    standard errors; 0 below two values)."""
    x = np.asarray(values, dtype=float)
    error = sem(x)
    return float(x.mean()), error, 0.0 if np.isnan(error) else z * error

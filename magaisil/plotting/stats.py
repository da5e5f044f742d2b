"""Mean and Student-t interval over seeds, and the trailing moving average the learning curves smooth with.

The report's table and the figures' bands both come from :func:`mean_confidence_interval`, so a number in
the table can be read off its figure. The t quantile is scipy's.
"""

from __future__ import annotations

import numpy as np
from scipy import stats


def mean_confidence_interval(
    values: np.ndarray, confidence: float = 0.95, axis: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and Student-t confidence bounds along ``axis`` (e.g. over seeds), ignoring NaN entries.

    With one sample the band has zero width (there is no spread to estimate, and a NaN band would hide the
    curve); with none the result is NaN. 1-D input gives numpy scalars.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    v = np.moveaxis(np.asarray(values, dtype=np.float64), axis, 0)
    valid = ~np.isnan(v)
    n = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(valid, v, 0.0).sum(axis=0) / n
        dev = np.where(valid, v - mean, 0.0)
        var = np.where(n > 1, (dev**2).sum(axis=0) / np.maximum(n - 1, 1), 0.0)
        sem = np.sqrt(var / np.maximum(n, 1))
    tq = np.where(n > 1, stats.t.ppf(0.5 * (1.0 + confidence), np.maximum(n - 1, 1)), 0.0)
    half = np.where(n > 0, tq * sem, np.nan)
    mean = np.where(n > 0, mean, np.nan)
    return mean[()], (mean - half)[()], (mean + half)[()]


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` entries along the last axis; shorter windows at the start, NaN-aware."""
    if window <= 1:
        return x
    valid = ~np.isnan(x)
    csum = np.cumsum(np.where(valid, x, 0.0), axis=-1)
    ccount = np.cumsum(valid, axis=-1)
    pad = [(0, 0)] * (x.ndim - 1) + [(window, 0)]
    csum_p, ccount_p = np.pad(csum, pad), np.pad(ccount, pad)
    total = csum - csum_p[..., : x.shape[-1]]
    count = ccount - ccount_p[..., : x.shape[-1]]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)

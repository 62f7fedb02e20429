"""Confidence intervals of accuracies (a proportion of k successes in n trials)."""

from __future__ import annotations

import math
from statistics import NormalDist


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the proportion k / n; (nan, nan) when n is 0.

    The interval of Wilson (1927), as statsmodels' proportion_confint(method="wilson") and
    scipy.stats.binomtest(...).proportion_ci(method="wilson") compute it; unlike the normal approximation it
    stays inside [0, 1] and is not empty at k = 0 or k = n.
    """
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, not k={k}, n={n}")
    if n == 0:
        return math.nan, math.nan
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = k / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(centre - half, 0.0), min(centre + half, 1.0)

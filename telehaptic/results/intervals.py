"""95 % confidence intervals for the report's cells: a rate over runs (goals, collisions) by
Wilson's score interval, a mean over runs (the time to goal) by Student's t.

A cell's runs differ only in their seed (the start pose's few centimetres and degrees, and
the sonar noise's realisation): the intervals say how far another set of seeds could move the
cell's figure, not how far the thesis's V-REP runs could be from ours.
"""

from __future__ import annotations

import math
import statistics

CONFIDENCE = 0.95
_Z = statistics.NormalDist().inv_cdf(0.5 + CONFIDENCE / 2)  # 1.959964


def wilson_pct(successes: int, n: int) -> tuple[float, float]:
    """Wilson's score interval for a rate of `successes` in `n` runs, in %: unlike the normal
    approximation it stays inside [0, 100] and is not empty at 0 or n successes."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"a rate of {successes} in {n} runs: needs 0 <= successes <= n, n >= 1")
    p = successes / n
    z2 = _Z * _Z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = _Z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return 100.0 * max(0.0, centre - half), 100.0 * min(1.0, centre + half)


def t_quantile(p: float, dof: int) -> float:
    """Student's t quantile: exact for 1 and 2 degrees of freedom, the Cornish-Fisher expansion
    in the normal quantile beyond (Abramowitz & Stegun 26.7.5; within 0.004 of the table's
    3.182 at 3, closer as they grow)."""
    if dof < 1 or not 0.0 < p < 1.0:
        raise ValueError("t_quantile needs 0 < p < 1 and dof >= 1")
    if dof == 1:
        return math.tan(math.pi * (p - 0.5))
    if dof == 2:
        return (2 * p - 1) / math.sqrt(2 * p * (1 - p))
    z = statistics.NormalDist().inv_cdf(p)
    v = float(dof)
    return (
        z
        + (z**3 + z) / (4 * v)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)
        + (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / (92160 * v**4)
    )


def mean_half_width(values: list[float]) -> float | None:
    """Half the width of the t interval of the mean of `values` (None for fewer than two)."""
    if len(values) < 2:
        return None
    return t_quantile(0.5 + CONFIDENCE / 2, len(values) - 1) * statistics.stdev(values) / math.sqrt(len(values))

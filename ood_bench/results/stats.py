"""The statistics of the tables: Wilson intervals, the exact McNemar test and Newcombe's difference interval."""

from __future__ import annotations

import math

Z95 = 1.959963984540054  # two-sided 95% normal quantile


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for ``k`` successes in ``n`` trials; ``(nan, nan)`` when ``n == 0``."""
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    # the ends are exactly 0 and 1 at k = 0 and k = n; say so rather than leave rounding noise
    return (0.0 if k == 0 else centre - half, 1.0 if k == n else centre + half)


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Exact two-sided McNemar p-value: the binomial(a_only + b_only, 1/2) test on the discordant pairs."""
    if a_only < 0 or b_only < 0:
        raise ValueError("counts must be non-negative")
    m = a_only + b_only
    if m == 0:
        return 1.0
    tail = sum(math.comb(m, i) for i in range(min(a_only, b_only) + 1))
    return min(1.0, 2 * tail / 2**m)


def difference_interval(p1: float, ci1: tuple[float, float], p2: float, ci2: tuple[float, float]):
    """Newcombe's hybrid score interval for ``p1 - p2`` of two independent proportions, from their
    Wilson intervals (Newcombe 1998, method 10). Returns ``(lo, hi)``."""
    (l1, u1), (l2, u2) = ci1, ci2
    d = p1 - p2
    return (d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2))

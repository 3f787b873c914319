"""Binomial statistics of a campaign, with no scipy at run time (the tests
check each against scipy): Wilson's score interval, one-sided
Clopper-Pearson bounds, the scenarios needed to demonstrate a rate, and
McNemar's exact test. Used by ``store`` (the summary), ``stopping`` (the
stopping rules) and ``report``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "wilson",
    "serious_upper_bound",
    "lower_bound",
    "scenarios_to_demonstrate",
    "mcnemar_p",
]


def wilson(k, n, z: float = 1.959963984540054):
    """95% Wilson score interval of k successes in n trials (arrays ok)."""
    k, n = np.asarray(k, float), np.asarray(n, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n > 0, k / n, np.nan)
        d = 1 + z * z / n
        c = (p + z * z / (2 * n)) / d
        h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 100_000):
        m2 = 2 * m
        for aa in (
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function I_x(a, b), a, b > 0."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln) * _betacf(b, a, 1.0 - x) / b


def _beta_quantile(a: float, b: float, level: float) -> float:
    """x with I_x(a, b) = level, by bisection (I_x rises with x): the
    returned end of the final bracket is within 1e-13 relative."""
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _betainc(a, b, mid) < level else (lo, mid)
        if hi - lo < 1e-13 * max(hi, 1e-300):
            break
    return 0.5 * (lo + hi)


def serious_upper_bound(k: float, n: float, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper bound on a failure probability after k
    failures in n trials (k may be a real number, for projections)."""
    if n <= 0:
        return 1.0
    if k >= n:
        return 1.0
    if k <= 0:
        return 1.0 - (1.0 - confidence) ** (1.0 / n)
    return _beta_quantile(k + 1.0, n - k, confidence)


def scenarios_to_demonstrate(k: int, n: int, target: float, confidence: float = 0.95) -> int | None:
    """The number of scenarios N (in all, >= n) after which the bound would be
    <= target if the observed rate k/n held; None if k/n >= target."""
    rate = k / n if n else 0.0
    if n and rate >= target:
        return None

    def ok(N):
        return serious_upper_bound(rate * N, N, confidence) <= target

    lo, hi = max(n, 1), max(n, 1)
    while not ok(hi):
        lo, hi = hi, hi * 2
        if hi > 10**12:
            return None
    if ok(lo):
        return lo
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def lower_bound(k: float, n: float, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson lower bound on a probability after k events
    in n trials: L with I_L(k, n-k+1) = 1 - confidence (0 for k = 0)."""
    if n <= 0 or k <= 0:
        return 0.0
    if k >= n:
        return (1.0 - confidence) ** (1.0 / n)
    return _beta_quantile(k, n - k + 1.0, 1.0 - confidence)


def mcnemar_p(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value: the binomial test of min(b, c) of
    b + c discordant pairs against 1/2."""
    m = b + c
    if m == 0:
        return 1.0
    tail = sum(math.comb(m, i) for i in range(min(b, c) + 1)) / 2.0**m
    return min(1.0, 2.0 * tail)

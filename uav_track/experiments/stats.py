"""Mean and 95 % confidence interval over seeds (Student t), the numbers' format, and Welch's
t-test (the claims' significance check)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

# Two-sided 95 % Student t quantiles t_{0.975, df}, df = 1..30.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: a table up to 30, then the Cornish-Fisher expansion (error < 1e-3)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959964
    return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)


@dataclass(frozen=True)
class Stat:
    """Mean, 95 % CI half-width (t-distribution; None for n = 1) and std of n values."""

    mean: float | None
    ci95: float | None
    std: float | None
    n: int

    def format(self, digits: int = 3) -> str:
        if self.n == 0 or self.mean is None:
            return "-"
        if self.ci95 is None:
            return f"{fmt(self.mean, digits)} (n=1)"
        return f"{fmt(self.mean, digits)} ± {fmt(self.ci95, digits)}"


def mean_ci(values: Iterable[float | None]) -> Stat:
    """:class:`Stat` of the finite values (None and NaN are left out)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return Stat(None, None, None, 0)
    mean = sum(xs) / n
    if n == 1:
        return Stat(mean, None, None, 1)
    std = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    return Stat(mean, t_quantile_975(n - 1) * std / math.sqrt(n), std, n)


def fmt(x: float, digits: int = 3) -> str:
    """``digits`` significant digits, or a whole number once it has that many."""
    return f"{x:.0f}" if abs(x) >= 10 ** (digits - 1) else f"{x:.{digits}g}"


# ------------------------------------------------------------------------------ Welch's t-test
def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz; Numerical Recipes
    6.4), converging fast for x < (a + 1) / (a + b + 2)."""
    tiny, qab, qap, qam = 1e-300, a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                    -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b) (scipy is not a dependency)."""
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"x must be in [0, 1], got {x}")
    return _betainc(a, b, x, 1.0 - x)


def _betainc(a: float, b: float, x: float, y: float) -> float:
    # y = 1 - x passed in: for x near 1 the caller knows it better than 1.0 - x rounds it.
    if x == 0.0 or y == 0.0:
        return 0.0 if x == 0.0 else 1.0
    log_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                 + a * math.log(x) + b * math.log(y))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _betacf(b, a, y) / b  # the symmetry I_x = 1 - I_y(b, a)


def t_two_sided_p(t: float, df: float) -> float:
    """P(|T| >= |t|) for Student's T with ``df`` (real, > 0) degrees of freedom."""
    if df <= 0:
        raise ValueError(f"degrees of freedom must be > 0, got {df}")
    if math.isinf(t):
        return 0.0
    return _betainc(df / 2.0, 0.5, df / (df + t * t), t * t / (df + t * t))


@dataclass(frozen=True)
class Welch:
    """Welch's unequal-variance t-test of mean(a) - mean(b): t, Welch-Satterthwaite df and the
    two-sided p-value."""

    t: float
    df: float
    p: float

    def format(self) -> str:
        return f"p = {self.p:.2g} (t = {self.t:.3g}, df = {self.df:.3g})"


def welch_test(a: Iterable[float], b: Iterable[float]) -> Welch | None:
    """Welch's t-test, or None when it is undefined: fewer than 2 values on a side, or a value
    that is not finite (a flight that left the box counts as an infinite error)."""
    xs, ys = [float(v) for v in a], [float(v) for v in b]
    if len(xs) < 2 or len(ys) < 2 or not all(math.isfinite(v) for v in xs + ys):
        return None
    sa, sb = mean_ci(xs), mean_ci(ys)
    assert sa.mean is not None and sb.mean is not None and sa.std is not None \
        and sb.std is not None
    va, vb = sa.std**2 / len(xs), sb.std**2 / len(ys)
    diff = sa.mean - sb.mean
    if va + vb == 0.0:  # no spread on either side (e.g. every run censored at the budget)
        return Welch(math.copysign(math.inf, diff) if diff else 0.0, math.inf,
                     0.0 if diff else 1.0)
    df = (va + vb) ** 2 / (va**2 / (len(xs) - 1) + vb**2 / (len(ys) - 1))
    t = diff / math.sqrt(va + vb)
    return Welch(t, df, t_two_sided_p(t, df))

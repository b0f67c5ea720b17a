"""What the figures share: the seeds of one legend label (:class:`_Group`), the Student-t band
over seeds (:func:`mean_band`), aligning runs on one x grid, axis ranges, styles and legends."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

CI_LEVEL = 0.95
BAND_ALPHA = 0.2
EARLY_SUFFIX = "(ended early)"
# zorder 10: above every curve (lines are at 2, bands at 1.5); dashed so a curve that tracks
# it perfectly still shows in the gaps, as long as the dashes.
REFERENCE_STYLE = {"color": "k", "linestyle": (0, (3.0, 3.0)), "linewidth": 1.1,
                   "label": "target path", "zorder": 10}


def student_t_quantile(q: float, df: int) -> float:
    """The ``q`` quantile (0.5 < q < 1) of Student's t with an integer ``df`` >= 1.

    Exact to rounding: bisection on the closed-form central probability of the t law for
    integer degrees of freedom (Abramowitz & Stegun 26.7.3-4), so no SciPy is needed.
    """
    if isinstance(df, bool) or not isinstance(df, (int, np.integer)) or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df!r}")
    if not 0.5 < q < 1.0:
        raise ValueError(f"q must be in (0.5, 1), got {q!r}")
    lo, hi = 0.0, 0.5 * math.pi  # theta = atan(t / sqrt(df)); A(theta) grows monotonically
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _t_central(mid, int(df)) < 2.0 * q - 1.0 else (lo, mid)
    return math.sqrt(df) * math.tan(0.5 * (lo + hi))


def _t_central(theta: float, df: int) -> float:
    """A(t | df) = P(|T| < t) at theta = atan(t / sqrt(df)) (A&S 26.7.3 odd, 26.7.4 even)."""
    s, c2 = math.sin(theta), math.cos(theta) ** 2
    if df % 2:
        if df == 1:
            return 2.0 * theta / math.pi
        term = total = math.cos(theta)
        for k in range(3, df - 1, 2):  # coefficients 2/3, 2*4/(3*5), ... up to cos^(df-2)
            term *= (k - 1) / k * c2
            total += term
        return 2.0 / math.pi * (theta + s * total)
    term = total = 1.0
    for k in range(2, df - 1, 2):  # coefficients 1/2, 1*3/(2*4), ... up to cos^(df-2)
        term *= (k - 1) / k * c2
        total += term
    return s * total


def mean_band(samples: np.ndarray, level: float = CI_LEVEL) -> tuple[np.ndarray, np.ndarray | None]:
    """Mean over axis 0 (the seeds) and the half-width of its Student-t interval,
    ``t_{(1+level)/2, n-1} * s / sqrt(n)`` with ``s`` the sample standard deviation
    (ddof=1); the half-width is None for a single seed (no interval to draw)."""
    a = np.asarray(samples, dtype=np.float64)
    n, mean = a.shape[0], a.mean(axis=0)
    if n < 2:
        return mean, None
    return mean, (student_t_quantile(0.5 * (1.0 + level), n - 1) * a.std(axis=0, ddof=1)
                  / math.sqrt(n))


# ------------------------------------------------------------------ what a figure draws
@dataclass
class _Group:
    """One legend label: its seeds that set the axis ranges and those whose flight ended
    early (drawn thin, never setting a range)."""

    label: str
    color: str
    runs: list[Mapping[str, np.ndarray]]
    early: list[Mapping[str, np.ndarray]] = field(default_factory=list)
    many: bool = False  # given as a list: the legend counts the seeds
    style: dict = field(default_factory=dict)  # dashes and markers (series_style)

    @property
    def run_label(self) -> str:
        return f"{self.label} (n={len(self.runs)})" if self.many else self.label

    @property
    def early_label(self) -> str:
        many = f"{self.label} (ended early, n={len(self.early)})"
        return many if self.many else f"{self.label} {EARLY_SUFFIX}"


class _Range:
    """The extent of what may set an axis range (completed flights, the target path)."""

    def __init__(self) -> None:
        self.lo, self.hi = math.inf, -math.inf

    def add(self, *arrays: np.ndarray) -> None:
        for a in arrays:
            a = np.asarray(a, dtype=np.float64)[np.isfinite(a)]
            if a.size:
                self.lo, self.hi = min(self.lo, float(a.min())), max(self.hi, float(a.max()))

    def apply(self, set_lim: Callable[[float, float], object]) -> None:
        if self.lo > self.hi:
            return  # nothing completed: leave matplotlib's autoscale
        pad = 0.05 * (self.hi - self.lo) or 0.05 * max(abs(self.hi), 1.0)
        set_lim(self.lo - pad, self.hi + pad)


def _interp(x_new: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=np.float64)
    return (np.interp(x_new, x, y) if y.ndim == 1 else
            np.stack([np.interp(x_new, x, col) for col in y.T], axis=-1))


def _align(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Seeds on one grid, shape (n, T, ...): the common prefix when the grids agree there
    (same dt, or episodes 1, 2, ...), else interpolated on the first seed's grid where all
    seeds overlap."""
    n = min(len(x) for x in xs)
    base = np.asarray(xs[0][:n], dtype=np.float64)
    if all(np.allclose(np.asarray(x[:n], dtype=np.float64), base) for x in xs):
        return base, np.stack([np.asarray(y[:n], dtype=np.float64) for y in ys])
    end = min(float(x[-1]) for x in xs)
    base = np.asarray(xs[0], dtype=np.float64)
    base = base[base <= end + 1e-9]
    return base, np.stack([_interp(base, x, y) for x, y in zip(xs, ys, strict=True)])


def _legend(fig) -> None:
    """One legend for the figure, outside the axes (right of them), target path first."""
    entries: dict[str, object] = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(lab, h)
    labels = sorted(entries, key=lambda lab: lab != REFERENCE_STYLE["label"])  # stable sort
    fig.legend([entries[lab] for lab in labels], labels, loc="outside right upper",
               fontsize="small")


def _style(ax, title: str, ylabel: str, xlabel: str | None = "time (s)") -> None:
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)


def _episodes(m: Mapping[str, np.ndarray], column: str) -> np.ndarray:
    return m["episode"] if "episode" in m else np.arange(len(m[column])) + 1

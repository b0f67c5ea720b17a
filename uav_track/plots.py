"""The paper's figure set, from training CSVs and evaluation logs, over one seed or several.

Training (one curve per label, e.g. per algorithm or plant): reward per step (Fig. 6: each
episode's reward over its steps, faint, under a moving average; unusual episodes marked, see
:func:`unusual_episodes`), steps per episode (Fig. 7), wall time per step (Fig. 8), total
steps (Fig. 9). Tracking (one curve per label plus the target path): 3-D helix (Fig. 10), X/Y/Z
tracks (Fig. 11-13), composite and per-axis error (Fig. 14), velocity and velocity error (Fig.
15); for the accelerating helix the 3-D path (Fig. 16), composite error (Fig. 17) and Z track
(Fig. 18).

Each figure function takes ``{label: run}`` or ``{label: [run, ...]}`` (one per seed): a list
is drawn as its mean with a 95 % Student-t band (t_{0.975,n-1} s/sqrt(n)), "label (n=5)"; one
run is its line alone. The target path is dashed, above every curve. A flight that ended early
(shorter than the figure's longest, a recorded ``failure``, non-finite states) is drawn thin,
"(ended early)", but never sets an axis range. Legends sit outside the axes, on the right.
Each label has its own colour, dash pattern and marker (:func:`series_style`), so a curve that
lies on another (PD and PID references often do) still shows in its gaps and by its markers.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uav_track.atomic import atomic_path

AXES = "xyz"
FORMATS = ("png", "svg", "pdf")
CI_LEVEL = 0.95
BAND_ALPHA = 0.2
EARLY_SUFFIX = "(ended early)"
# zorder 10: above every curve (lines are at 2, bands at 1.5); dashed so a curve that tracks
# it perfectly still shows in the gaps, as long as the dashes.
REFERENCE_STYLE = {"color": "k", "linestyle": (0, (3.0, 3.0)), "linewidth": 1.1,
                   "label": "target path", "zorder": 10}
# Series k: dash pattern k and marker k (cycled at different lengths, so combinations stay
# distinct for 35 series); none is the target path's even 3-3 dash.
LINESTYLES = ("-", (0, (7.0, 2.5)), (0, (6.0, 2.0, 1.5, 2.0)), (0, (1.5, 1.5)),
              (0, (9.0, 2.0, 1.5, 2.0, 1.5, 2.0)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X")
# Markers every 12 % of the axes diagonal (display space: the same on any time grid); series
# k starts k/n of a spacing later, so two series on one path put their markers between each
# other's.
MARK_SPACING = 0.12
# Fig. 6: a failure that ends within this fraction of the run's longest episode, or any
# one-step episode, is marked rather than averaged (see unusual_episodes).
SHORT_FAILURE = 0.05
UNUSUAL_MARKER = {"marker": "X", "markersize": 7.0, "markeredgecolor": "k",
                  "markeredgewidth": 0.8, "linestyle": "none", "zorder": 6}
MAX_SMOOTHING = 51  # episodes: the moving average's longest window


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless: never needs a display
    import matplotlib.pyplot as plt

    return plt


def read_metrics_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A training ``metrics.csv`` as columns of floats."""
    path = Path(path)
    if path.is_dir():
        path = path / "metrics.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    # A run killed mid-write can leave a torn last row: drop it rather than draw garbage.
    while rows and (None in rows[-1].values() or None in rows[-1]):
        rows.pop()
    if not rows:
        raise ValueError(f"{path} has no episodes (no complete rows)")
    out = {}
    for key in rows[0]:
        try:
            out[key] = np.array([float(r[key]) for r in rows])
        except (TypeError, ValueError):
            continue  # a text column
    return out


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """An evaluation log (``log.npz``, or a folder holding one).

    When the ``metrics.json`` that :meth:`EvalResult.save` writes beside it is there, its
    ``failure`` (the cause, "" for a completed flight) is added as ``log["failure"]`` so the
    figures can tell a crashed flight from a completed one.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "log.npz"
    try:
        with np.load(path) as data:
            log = {k: data[k] for k in data.files}
    except OSError:
        raise
    except Exception as e:  # a torn .npz raises zip, EOF or value errors
        raise ValueError(f"{path} is not a readable flight log (truncated?): "
                         f"{type(e).__name__}") from None
    missing = {"t", "p", "v", "target_p", "target_v"} - set(log)
    if missing:
        raise ValueError(f"{path} is not an evaluation log: it lacks {sorted(missing)}")
    if "failure" not in log and path.name.endswith("log.npz"):
        failure = _recorded_failure(path.with_name(path.name[: -len("log.npz")] +
                                                   "metrics.json"))
        if failure is not None:
            log["failure"] = np.array(failure)
    return log


def _recorded_failure(path: Path) -> str | None:
    """The failure cause in a metrics.json ("" for none), or None when it says nothing."""
    try:
        failure = json.loads(path.read_text())["metrics"]["failure"]
    except (OSError, ValueError, KeyError, TypeError):
        return None  # absent, unreadable or silent: the log's length still tells
    return "" if failure is None else str(failure)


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


def mean_ci(samples: np.ndarray, level: float = CI_LEVEL) -> tuple[np.ndarray, np.ndarray | None]:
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


def _items(label: str, value: object, what: str) -> tuple[list[Mapping], bool]:
    """A label's value as a list of seeds, and whether it was given as a list."""
    if isinstance(value, Mapping):
        return [value], False
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f"{what} {label!r} must be one {what} (a mapping of arrays) or a "
                         f"list of them (one per seed), got {type(value).__name__}")
    items = list(value)
    if not items:
        raise ValueError(f"{what} {label!r} is an empty list: give at least one seed")
    for item in (x for x in items if not isinstance(x, Mapping)):
        raise ValueError(f"{what} {label!r} holds a {type(item).__name__}, not a {what}")
    return items, True


def series_style(k: int, n: int) -> dict:
    """Line2D keywords of series ``k`` of ``n``: its dash pattern and marker, markers spaced
    along the line in display space and offset by k/n of a spacing from series 0's."""
    return {"linestyle": LINESTYLES[k % len(LINESTYLES)], "marker": MARKERS[k % len(MARKERS)],
            "markersize": 4.5, "markevery": (MARK_SPACING * k / max(n, 1), MARK_SPACING)}


def _styled(groups: list[_Group]) -> list[_Group]:
    for k, g in enumerate(groups):
        g.style = series_style(k, len(groups))
    return groups


def _colors(n: int) -> list[str]:
    plt = _pyplot()
    cycle = [c for c in plt.rcParams["axes.prop_cycle"].by_key().get("color", [])
             if c not in ("k", "black", "#000000")] or ["C0"]
    return [cycle[i % len(cycle)] for i in range(n)]


def flight_ended_early(log: Mapping[str, np.ndarray], t_end: float | None = None) -> bool:
    """Whether a flight log did not fly the whole trajectory: a ``failure`` entry names a
    cause (or ``completed`` is false), its states are not finite, or it stops more than half
    a step before ``t_end`` (the longest flight of the same figure)."""
    if str(np.asarray(log.get("failure", ""))) not in ("", "None"):
        return True
    if not bool(np.asarray(log.get("completed", True))):
        return True
    if not all(np.isfinite(np.asarray(log[k])).all() for k in ("p", "v") if k in log):
        return True
    t = np.asarray(log["t"], dtype=np.float64)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return bool(t_end is not None and len(t) and t[-1] < t_end - 0.5 * max(step, 1e-9))


def _flight_groups(logs: Mapping[str, object]) -> list[_Group]:
    if not logs:
        raise ValueError("no evaluation logs to plot")
    given = {label: _items(label, value, "evaluation log") for label, value in logs.items()}
    t_end = max(float(np.asarray(log["t"])[-1]) for items, _ in given.values() for log in items
                if len(log["t"]))
    groups = []
    for (label, (items, many)), color in zip(given.items(), _colors(len(given)), strict=True):
        split: tuple[list, list] = ([], [])
        for log in items:
            split[int(flight_ended_early(log, t_end))].append(log)
        groups.append(_Group(str(label), color, *split, many))
    return _styled(groups)


def _target(groups: Sequence[_Group]) -> Mapping[str, np.ndarray]:
    """The log whose target path is drawn: the longest flight, completed ones first."""
    logs = [log for g in groups for log in g.runs] + [log for g in groups for log in g.early]
    return max(logs, key=lambda log: float(np.asarray(log["t"])[-1]))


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


Getter = Callable[[Mapping[str, np.ndarray]], tuple[np.ndarray, np.ndarray]]


def _draw(ax, groups: Sequence[_Group], get: Getter, rng: _Range | None = None, *,
          linewidth: float = 1.2, log_y: bool = False) -> None:
    """Each group's mean over its seeds with a 95 % Student-t band (one seed: the line
    alone), and its flights that ended early as thin lines that do not feed ``rng``."""
    for g in groups:
        if g.runs:
            x, stack = _align(*zip(*(get(r) for r in g.runs), strict=True))
            mean, half = mean_ci(stack)
            ax.plot(x, mean, color=g.color, linewidth=linewidth, label=g.run_label, **g.style)
            if half is not None:
                lo, hi = mean - half, mean + half
                if log_y:  # a log axis cannot show a band below zero: stop at the lowest seed
                    lo = np.maximum(lo, stack.min(axis=0))
                ax.fill_between(x, lo, hi, color=g.color, alpha=BAND_ALPHA, linewidth=0,
                                zorder=1.5)
                if rng is not None:
                    rng.add(lo, hi)
            if rng is not None:
                rng.add(mean)
        for k, r in enumerate(g.early):
            x, y = get(r)
            ax.plot(x, y, color=g.color, linewidth=0.8 * linewidth, alpha=0.6,
                    linestyle=g.style.get("linestyle", "-"),
                    label=g.early_label if k == 0 else "_nolegend_")


def _draw_target(ax, *coords: np.ndarray, rngs: Sequence[_Range] = ()) -> None:
    """The target path, dashed and above every curve so the curve under it stays visible."""
    ax.plot(*coords, **REFERENCE_STYLE)
    for rng, c in zip(rngs, coords[-len(rngs):] if rngs else (), strict=True):
        rng.add(c)


def _legend(fig) -> None:
    """One legend for the figure, outside the axes (right of them), target path first."""
    entries: dict[str, object] = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(lab, h)
    labels = sorted(entries, key=lambda lab: lab != REFERENCE_STYLE["label"])  # stable sort
    fig.legend([entries[lab] for lab in labels], labels, loc="outside right upper",
               fontsize="small")


def _trajectory_3d(fig, groups: Sequence[_Group], ref: Mapping[str, np.ndarray], title: str):
    ax = fig.add_subplot(projection="3d")
    rngs = [_Range(), _Range(), _Range()]
    _draw_target(ax, *ref["target_p"].T, rngs=rngs)
    for g in groups:
        if g.runs:  # the mean path over seeds: a band has no meaning in 3-D
            _, stack = _align([r["t"] for r in g.runs], [r["p"] for r in g.runs])
            mean = stack.mean(axis=0)
            ax.plot(*mean.T, color=g.color, linewidth=1.2, label=g.run_label, **g.style)
            for i, rng in enumerate(rngs):
                rng.add(mean[:, i])
    for rng, set_lim in zip(rngs, (ax.set_xlim, ax.set_ylim, ax.set_zlim), strict=True):
        rng.apply(set_lim)
    box = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    for g in groups:
        for k, r in enumerate(g.early):
            # mplot3d does not clip lines at the axes box: cut the flight where it leaves it
            p = np.array(r["p"], dtype=np.float64)
            p[~((p >= box[:, 0]) & (p <= box[:, 1])).all(axis=1)] = np.nan
            ax.plot(*p.T, color=g.color, linewidth=0.9, alpha=0.6,
                    linestyle=g.style.get("linestyle", "-"),
                    label=g.early_label if k == 0 else "_nolegend_")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    _legend(fig)
    return ax


def _style(ax, title: str, ylabel: str, xlabel: str | None = "time (s)") -> None:
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)


def _episodes(m: Mapping[str, np.ndarray], column: str) -> np.ndarray:
    return m["episode"] if "episode" in m else np.arange(len(m[column])) + 1


def _error(log: Mapping[str, np.ndarray], i: int | None) -> np.ndarray:
    e = np.asarray(log["target_p"]) - np.asarray(log["p"])
    return np.linalg.norm(e, axis=1) if i is None else e[:, i]


def unusual_episodes(m: Mapping[str, np.ndarray]) -> np.ndarray:
    """Which episodes of a training run Fig. 6 marks instead of averaging (a bool per row):
    those one step long, and failures (``success`` 0) that ended within :data:`SHORT_FAILURE`
    of the run's longest episode. Their reward per step is mostly the failure term of a
    start the policy could not save, not the policy's tracking: averaged in, one of them
    moves a curve of -3 by several units. A run without a ``success`` column marks the
    one-step episodes only."""
    steps = np.asarray(m["steps"], dtype=np.float64)
    odd = steps <= 1
    if "success" in m and steps.size:
        failed = np.asarray(m["success"], dtype=np.float64) == 0
        odd |= failed & (steps <= SHORT_FAILURE * float(np.nanmax(steps)))
    return odd


def smoothing_window(n: int) -> int:
    """The moving average's window for ``n`` episodes: odd, about a tenth of them, at least
    3 (1 below 3 episodes) and at most :data:`MAX_SMOOTHING`."""
    if n < 3:
        return 1
    return min(max(3, 2 * (n // 20) + 1), MAX_SMOOTHING)


def moving_average(y: np.ndarray, window: int, keep: np.ndarray | None = None) -> np.ndarray:
    """Centred moving average of ``y`` over ``window`` (odd) points, shorter at the ends, of
    the points ``keep`` selects (all by default); NaN where the window holds none of them."""
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(y) if keep is None else np.asarray(keep, bool) & np.isfinite(y)
    half = window // 2
    total = np.concatenate([[0.0], np.cumsum(np.where(ok, y, 0.0))])
    count = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(len(y))
    lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half + 1, len(y))
    n = count[hi] - count[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (total[hi] - total[lo]) / np.maximum(n, 1), np.nan)


def reward_per_step(m: Mapping[str, np.ndarray]) -> np.ndarray:
    """Each episode's reward divided by its steps: episodes of any length on one scale."""
    steps = np.asarray(m["steps"], dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(steps > 0, np.asarray(m["reward"], dtype=np.float64) / steps, np.nan)


def _reward_figure(plt, groups: Sequence[_Group]):
    """Fig. 6: reward per step. Per label the raw curve faint, its moving average of the
    usual episodes on top (over seeds: their mean with a 95 % band), the unusual episodes
    marked. The y range comes from the usual episodes; an unusual one beyond it sits on the
    edge with its value written beside it."""
    fig, ax = plt.subplots(figsize=(7.6, 4.0), layout="constrained")
    rng, marks = _Range(), []
    for g in groups:
        per_run = [(_episodes(m, "reward"), reward_per_step(m), unusual_episodes(m))
                   for m in g.runs]
        x, raw = _align([r[0] for r in per_run], [r[1] for r in per_run])
        _, odd = _align([r[0] for r in per_run], [r[2].astype(float) for r in per_run])
        odd = odd > 0.5
        window = smoothing_window(len(x))
        smooth = np.stack([moving_average(y, window, ~o) for y, o in zip(raw, odd, strict=True)])
        mean, half = mean_ci(smooth)
        raw_mean = raw.mean(axis=0)
        ax.plot(x, raw_mean, color=g.color, linewidth=0.7, alpha=0.3, gid=f"raw:{g.label}",
                label="_nolegend_")
        ax.plot(x, mean, color=g.color, linewidth=1.6, linestyle=g.style["linestyle"],
                gid=f"smooth:{g.label}",
                label=f"{g.run_label}\n(moving average of {window} episodes)" if window > 1
                else g.run_label)
        if half is not None:
            ax.fill_between(x, mean - half, mean + half, color=g.color, alpha=BAND_ALPHA,
                            linewidth=0, zorder=1.5)
            rng.add(mean - half, mean + half)
        rng.add(mean, np.where(odd.any(axis=0), np.nan, raw_mean))
        ep = np.concatenate([x[o] for o in odd])
        val = np.concatenate([y[o] for y, o in zip(raw, odd, strict=True)])
        order = np.argsort(ep, kind="stable")
        marks.append((g, ep[order], val[order]))
    rng.apply(ax.set_ylim)
    lo, hi = ax.get_ylim()
    for g, ep, val in marks:
        shown = np.clip(val, lo, hi)
        ax.plot(ep, shown, color=g.color, gid=f"unusual:{g.label}", label="_nolegend_",
                **UNUSUAL_MARKER)
        for e, v, y in list(zip(ep, val, shown, strict=True))[:12]:
            if v != y:  # beyond the range: on the edge, with its value
                ax.annotate(f"{v:.3g}", (e, y), xytext=(4, 4 if y == lo else -10),
                            textcoords="offset points", fontsize="x-small")
    ax.plot([], [], color="0.4", linewidth=0.7, alpha=0.5, label="each episode")
    if any(len(ep) for _, ep, _ in marks):
        ax.plot([], [], color="0.75", label="unusual episode (not averaged):\n1 step, or "
                f"failed within {100 * SHORT_FAILURE:g} %\nof the longest", **UNUSUAL_MARKER)
    _style(ax, "Training reward per step", "reward per step\n(episode reward / steps)",
           "episode")
    _legend(fig)
    return fig


def training_figures(runs: Mapping[str, object]) -> dict[str, object]:
    """Fig. 6-9, one curve per label. ``runs`` maps a label to a :func:`read_metrics_csv`
    result, or to a list of them (one per seed): then the mean over seeds is drawn with its
    95 % Student-t band, over the episodes every seed reached, and the legend says n.

    Fig. 6 is the reward per step (:func:`reward_per_step`; an episode's reward grows with
    its length, so raw episode rewards mostly show how long episodes were), each episode
    faint behind a centred moving average whose window the legend states, the episodes of
    :func:`unusual_episodes` marked and left out of the average."""
    plt = _pyplot()
    if not runs:
        raise ValueError("no training runs to plot")
    given = {label: _items(label, value, "training run") for label, value in runs.items()}
    groups = _styled([_Group(str(label), color, items, [], many) for (label, (items, many)),
                      color in zip(given.items(), _colors(len(given)), strict=True)])
    specs = {
        "fig06_episode_reward": (("reward", "steps"), None, None),
        "fig07_episode_steps": (("steps",), "steps per episode", "Training steps per episode"),
        "fig08_time_per_step": (("ms_per_step",), "time per step (ms)", "Time cost per step"),
        "fig09_total_steps": (("total_steps",), "total steps", "Total iterations"),
    }
    figs = {}
    for name, (columns, ylabel, title) in specs.items():
        for g in groups:
            for column in (c for c in columns if any(c not in m for m in g.runs)):
                raise ValueError(f"run {g.label!r} has no column {column!r}")
        if ylabel is None:
            figs[name] = _reward_figure(plt, groups)
            continue
        column = columns[0]
        fig, ax = plt.subplots(figsize=(7.6, 4.0), layout="constrained")
        _draw(ax, groups, lambda m, c=column: (_episodes(m, c), m[c]), log_y=column == "steps")
        _style(ax, title, ylabel, "episode")
        if column == "steps":
            ax.set_yscale("log")
        _legend(fig)
        figs[name] = fig
    return figs


def tracking_figures(logs: Mapping[str, object], prefix: str = "helix") -> dict[str, object]:
    """Fig. 10-15, one curve per label plus the target path (of the longest flight).

    ``logs`` maps a label to a :func:`read_log` result, or to a list of them (one per seed):
    then the mean over the seeds is drawn with its 95 % Student-t band (the legend says n;
    the 3-D figure draws the mean path). A flight that ended early is drawn thin and marked
    "(ended early)" in the legend, but the axis ranges come from completed flights and the
    target path only, so a crash cannot squash the others.
    """
    plt = _pyplot()
    groups = _flight_groups(logs)
    ref = _target(groups)
    figs: dict[str, object] = {}

    fig = plt.figure(figsize=(7.8, 5.2), layout="constrained")
    _trajectory_3d(fig, groups, ref, "3-D trajectory tracking")
    figs[f"fig10_{prefix}_3d"] = fig

    for i, axis in enumerate(AXES):
        fig, ax = plt.subplots(figsize=(7.8, 3.6), layout="constrained")
        rng = _Range()
        _draw_target(ax, ref["t"], ref["target_p"][:, i], rngs=[rng])
        _draw(ax, groups, lambda log, i=i: (log["t"], log["p"][:, i]), rng)
        rng.apply(ax.set_ylim)
        _style(ax, f"{axis.upper()} position tracking", f"{axis} (m)")
        _legend(fig)
        figs[f"fig{11 + i}_{prefix}_{axis}"] = fig

    fig, axs = plt.subplots(2, 2, figsize=(11.0, 6.4), layout="constrained", sharex=True)
    panels = [("composite", None)] + [(a, i) for i, a in enumerate(AXES)]
    for k, (ax, (name, i)) in enumerate(zip(axs.flat, panels, strict=True)):
        rng = _Range()
        _draw(ax, groups, lambda log, i=i: (log["t"], _error(log, i)), rng, linewidth=1.0)
        rng.apply(ax.set_ylim)
        _style(ax, f"{name} tracking error", "|error| (m)" if i is None else f"{name} error (m)",
               "time (s)" if k >= 2 else None)
    _legend(fig)
    figs[f"fig14_{prefix}_error"] = fig

    fig, axs = plt.subplots(3, 2, figsize=(11.0, 8.0), layout="constrained", sharex=True)
    for i, axis in enumerate(AXES):
        rng_v, rng_e = _Range(), _Range()
        _draw_target(axs[i, 0], ref["t"], ref["target_v"][:, i], rngs=[rng_v])
        _draw(axs[i, 0], groups, lambda log, i=i: (log["t"], log["v"][:, i]), rng_v,
              linewidth=1.0)
        _draw(axs[i, 1], groups,
              lambda log, i=i: (log["t"], log["target_v"][:, i] - log["v"][:, i]), rng_e,
              linewidth=1.0)
        rng_v.apply(axs[i, 0].set_ylim)
        rng_e.apply(axs[i, 1].set_ylim)
        xlabel = "time (s)" if i == 2 else None
        _style(axs[i, 0], f"{axis.upper()} velocity", f"v{axis} (m/s)", xlabel)
        _style(axs[i, 1], f"{axis.upper()} velocity error", f"v{axis} error (m/s)", xlabel)
    _legend(fig)
    figs[f"fig15_{prefix}_velocity"] = fig
    return figs


def accelerating_figures(logs: Mapping[str, object]) -> dict[str, object]:
    """Fig. 16-18: the accelerating helix in 3-D, its composite error and its Z track;
    ``logs`` as for :func:`tracking_figures` (one log or a list of seeds per label)."""
    plt = _pyplot()
    groups = _flight_groups(logs)
    ref = _target(groups)
    figs: dict[str, object] = {}
    fig = plt.figure(figsize=(7.8, 5.2), layout="constrained")
    _trajectory_3d(fig, groups, ref, "Accelerating helix tracking")
    figs["fig16_accel_3d"] = fig

    fig, ax = plt.subplots(figsize=(7.8, 3.6), layout="constrained")
    rng = _Range()
    _draw(ax, groups, lambda log: (log["t"], _error(log, None)), rng)
    rng.apply(ax.set_ylim)
    _style(ax, "Composite tracking error, accelerating helix", "|error| (m)")
    _legend(fig)
    figs["fig17_accel_error"] = fig

    fig, ax = plt.subplots(figsize=(7.8, 3.6), layout="constrained")
    rng = _Range()
    _draw_target(ax, ref["t"], ref["target_p"][:, 2], rngs=[rng])
    _draw(ax, groups, lambda log: (log["t"], log["p"][:, 2]), rng)
    rng.apply(ax.set_ylim)
    _style(ax, "Z position, accelerating helix", "z (m)")
    _legend(fig)
    figs["fig18_accel_z"] = fig
    return figs


def save_figures(figs: Mapping[str, object], out_dir: str | Path, fmt: str = "png") -> list[Path]:
    """Write each figure as ``out_dir/<name>.<fmt>`` and close it."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; choose one of {', '.join(FORMATS)}")
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figs.items():
        path = out / f"{name}.{fmt}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths

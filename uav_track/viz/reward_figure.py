"""Fig. 6, the training reward: each episode's reward per step, faint, under a moving average
of the usual episodes; the unusual ones (one step long, or an early failure) marked, not
averaged (:func:`unusual_episodes`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from uav_track.viz.figure_parts import (
    BAND_ALPHA,
    _align,
    _episodes,
    _Group,
    _legend,
    _Range,
    _style,
    mean_band,
)

# A failure that ends within this fraction of the run's longest episode, or any one-step
# episode, is marked rather than averaged (see unusual_episodes).
SHORT_FAILURE = 0.05
UNUSUAL_MARKER = {"marker": "X", "markersize": 7.0, "markeredgecolor": "k",
                  "markeredgewidth": 0.8, "linestyle": "none", "zorder": 6}
MAX_SMOOTHING = 51  # episodes: the moving average's longest window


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


def reward_figure(plt, groups: Sequence[_Group]):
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
        mean, half = mean_band(smooth)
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

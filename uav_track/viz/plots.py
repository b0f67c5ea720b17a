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

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from uav_track.atomic import atomic_path
from uav_track.viz.figure_parts import (  # noqa: F401  (mean_band, student_t_quantile: public)
    BAND_ALPHA,
    CI_LEVEL,
    EARLY_SUFFIX,
    REFERENCE_STYLE,
    _align,
    _episodes,
    _Group,
    _interp,
    _legend,
    _Range,
    _style,
    _t_central,
    mean_band,
    student_t_quantile,
)
from uav_track.viz.logs import read_log, read_metrics_csv  # noqa: F401  (the figures' inputs)

AXES = "xyz"
FORMATS = ("png", "svg", "pdf")
# Series k: dash pattern k and marker k (cycled at different lengths, so combinations stay
# distinct for 35 series); none is the target path's even 3-3 dash.
LINESTYLES = ("-", (0, (7.0, 2.5)), (0, (6.0, 2.0, 1.5, 2.0)), (0, (1.5, 1.5)),
              (0, (9.0, 2.0, 1.5, 2.0, 1.5, 2.0)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X")
# Markers every 12 % of the axes diagonal (display space: the same on any time grid); series
# k starts k/n of a spacing later, so two series on one path put their markers between each
# other's.
MARK_SPACING = 0.12


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless: never needs a display
    import matplotlib.pyplot as plt

    return plt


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


Getter = Callable[[Mapping[str, np.ndarray]], tuple[np.ndarray, np.ndarray]]


def _draw(ax, groups: Sequence[_Group], get: Getter, rng: _Range | None = None, *,
          linewidth: float = 1.2, log_y: bool = False) -> None:
    """Each group's mean over its seeds with a 95 % Student-t band (one seed: the line
    alone), and its flights that ended early as thin lines that do not feed ``rng``."""
    for g in groups:
        if g.runs:
            x, stack = _align(*zip(*(get(r) for r in g.runs), strict=True))
            mean, half = mean_band(stack)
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


def _error(log: Mapping[str, np.ndarray], i: int | None) -> np.ndarray:
    e = np.asarray(log["target_p"]) - np.asarray(log["p"])
    return np.linalg.norm(e, axis=1) if i is None else e[:, i]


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
            from uav_track.viz.reward_figure import reward_figure  # it draws with this module's

            figs[name] = reward_figure(plt, groups)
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

"""The paper's figures for a grid: per plant, each agent's seeds (mean and 95 % band) and the
reference controller overlaid. The tracking figures show CQAC's and CDDPG's flights twice,
labelled: the actor alone (``eval_actor/``, the learned policy) and the hybrid A + beta C
(``eval/``); QAC's and DDPG's one flight is both."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uav_track.experiments import reference
from uav_track.experiments.records import RunRecord, as_records
from uav_track.experiments.tables import ACTOR_LABEL, HYBRID_LABEL
from uav_track.names import COMPENSATED, PLANTS


def grid_figures(records: Sequence[RunRecord | Mapping[str, Any]], out_dir: str | Path,
                 fmt: str = "png") -> dict[str, list[Path]]:
    """Training curves (Fig. 6-9), helix (10-15), accelerating helix (16-18) per plant,
    written to ``out_dir/<plant>/``; returns the paths per plant."""
    from uav_track.viz import plots

    out = Path(out_dir)
    records = as_records(records)
    paths: dict[str, list[Path]] = {}
    for plant in PLANTS:
        recs = [r for r in records if r.ok and r.spec.plant == plant]
        if not recs:
            continue
        # Every seed of a group: the figures draw the mean and a 95 % band (n in the label).
        groups: dict[tuple[str, str], dict[str, Any]] = {}
        for r in sorted(recs, key=lambda r: r.spec.seed):
            s = r.spec
            g = groups.setdefault((s.algo, s.tag), {"label": reference.group_label(s.algo, s.tag),
                                                    "dirs": [], "trained": s.trained,
                                                    "compensated": s.algo in COMPENSATED,
                                                    "tag": s.tag})
            g["dirs"].append(Path(s.run_dir))
        figs: dict[str, object] = {}
        train_runs = {}
        for g in groups.values():
            runs = []
            for d in g["dirs"]:
                if g["trained"] and (d / "metrics.csv").exists():
                    try:
                        runs.append(plots.read_metrics_csv(d))
                    except ValueError:  # a run too short to finish an episode
                        continue
            if runs:
                train_runs[g["label"]] = runs
        if train_runs:
            figs.update(plots.training_figures(train_runs))
        # Trained policies first: plots takes the target path from the first log.
        order = sorted(groups.values(), key=lambda g: not g["trained"])
        for trajectory, make in (("helix", plots.tracking_figures),
                                 ("accelerating_helix", plots.accelerating_figures)):
            logs: dict[str, Any] = {}
            for g in order:
                # After a long override tag on a line of its own: the legend keeps its width.
                sep = "\n" if g["tag"] else " "
                folders = ((("eval_actor", f"{g['label']}{sep}{ACTOR_LABEL}"),
                            ("eval", f"{g['label']}{sep}{HYBRID_LABEL}"))
                           if g["compensated"] else (("eval", g["label"]),))
                for folder, label in folders:
                    found = [plots.read_log(p) for d in g["dirs"]
                             if (p := d / folder / plant / trajectory / "log.npz").exists()]
                    if found:  # the deterministic reference: one log, labelled without n
                        logs[label] = found if g["trained"] else found[0]
            if logs:
                figs.update(make(logs))
        paths[plant] = plots.save_figures(figs, out / plant, fmt=fmt)
    return paths

"""Figures of a study's results (PNG): objective against each parameter, convergence histories.

- ``objective_vs_<axis>.png``: one per scalar parameter or factory option that the study
  sweeps; every finished task is a marker (filled: success; hollow: not), one colour per
  solver entry, and a line joins the best successful objective at each value.
- ``convergence_<solver>.png``: one per solver entry; the objective history recorded in each
  Result (``Result.history["objective"]``) against the iteration, coloured by the first swept
  axis.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from wellposed.errors import WellposedError
from wellposed.studies.figures import new_figure, save_png
from wellposed.studies.study import slug


def _scalar(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def swept_axes(frame) -> list[str]:
    """Columns (``param:*``, ``option:*``) holding numbers and taking more than one value."""
    axes = []
    for column in frame.columns:
        if not column.startswith(("param:", "option:")):
            continue
        values = [v for v in frame[column] if v is not None]
        if values and all(_scalar(v) for v in values) and len(set(values)) > 1:
            axes.append(column)
    return axes


def _axis_name(column: str) -> str:
    return column.split(":", 1)[1]


def _finish(figure, axes, xlabel: str, heading: str, path: Path) -> Path:
    """Label the objective axis, save the figure as PNG and close it."""
    axes.set_xlabel(xlabel)
    axes.set_ylabel("objective")
    axes.set_title(heading)
    axes.grid(alpha=0.3)
    return save_png(figure, path)


def objective_plots(frame, out: Path, title: str) -> list[Path]:
    """One PNG per swept scalar axis: objective against it, per solver entry."""
    import matplotlib

    finished = frame[(frame["state"] == "done") & frame["objective"].notna()]
    paths = []
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    markers, lines = "os^Dv<>", ("-", "--", ":", "-.")
    for column in swept_axes(frame):
        figure, axes = new_figure()
        for i, (label, group) in enumerate(finished.groupby("solver_label", sort=True)):
            colour, marker = colours[i % len(colours)], markers[i % len(markers)]
            good = group[group["success"].fillna(False).astype(bool)]
            bad = group[~group["success"].fillna(False).astype(bool)]
            axes.scatter(
                good[column], good["objective"], color=colour, marker=marker, s=26, label=label
            )
            if len(bad):
                axes.scatter(
                    bad[column], bad["objective"], facecolors="none", edgecolors=colour, s=26,
                    marker=marker,
                    label=f"{label} (not successful)",
                )  # fmt: skip
            if len(good):
                best = good.groupby(column)["objective"].min().sort_index()
                axes.plot(
                    best.index, best.values, color=colour, linewidth=1.2,
                    linestyle=lines[i % len(lines)],
                )  # fmt: skip
        axes.legend(fontsize="small")
        name = _axis_name(column)
        path = out / f"objective_vs_{slug(name)}.png"
        paths.append(_finish(figure, axes, name, f"{title}: objective against {name}", path))
    return paths


def convergence_plots(frame, out: Path, title: str) -> list[Path]:
    """One PNG per solver entry: each task's objective history against the iteration."""
    import matplotlib
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    finished = frame[(frame["state"] == "done") & frame["result"].notna()]
    axes_columns = swept_axes(frame)
    colour_by = axes_columns[0] if axes_columns else None
    paths = []
    for label, group in finished.groupby("solver_label", sort=True):
        histories = []
        for _, row in group.iterrows():
            history = json.loads(row["result"]).get("history", {}).get("objective", [])
            values = [float(v) for v in history if v is not None]
            if values:
                histories.append((row[colour_by] if colour_by else None, values))
        if not histories:
            continue
        figure, axes = new_figure()
        colour_map = matplotlib.colormaps["viridis"]
        if colour_by:
            low = min(h[0] for h in histories)
            high = max(h[0] for h in histories)
            span = (high - low) or 1.0
        for value, values in histories:
            colour = colour_map((value - low) / span) if colour_by else "tab:blue"
            axes.plot(range(len(values)), values, color=colour, alpha=0.7, linewidth=1.0)
        if colour_by:
            mappable = ScalarMappable(cmap=colour_map, norm=Normalize(vmin=low, vmax=high))
            figure.colorbar(mappable, ax=axes, label=_axis_name(colour_by))
        objectives = [v for _, values in histories for v in values]
        if min(objectives) > 0 and max(objectives) / min(objectives) > 1e3:
            axes.set_yscale("log")
        heading = f"{title}: convergence of {label} ({len(histories)} tasks)"
        path = out / f"convergence_{slug(label)}.png"
        paths.append(_finish(figure, axes, "iteration", heading, path))
    return paths


def plot_study(frame, out: Path, title: str) -> list[Path]:
    """Every figure of a study's results frame (``StudyDatabase.frame(include_result=True)``).

    Raises:
        WellposedError: no finished task to plot.
    """
    if frame.empty or not (frame["state"] == "done").any():
        raise WellposedError(f"study '{title}' has no finished task to plot")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return objective_plots(frame, out, title) + convergence_plots(frame, out, title)

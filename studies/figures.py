"""Writing PNG figures without pyplot.

A :class:`matplotlib.figure.Figure` made directly chooses no backend and leaves no global
figure behind, so a notebook or a GUI session that imports a reproduction keeps its own
backend, and a long sweep does not accumulate open figures.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

DPI = 110


def new_figure(width: float = 6.4, height: float = 4.2, rows: int = 1, columns: int = 1, **grid):
    """A figure of ``width`` x ``height`` inches and its axes (``Figure.subplots`` options)."""
    figure = Figure(figsize=(width, height))
    return figure, figure.subplots(rows, columns, **grid)


def save_png(figure: Figure, path: Path) -> Path:
    """Lay out and write ``figure`` as PNG at ``path`` (its folder made if missing)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    return path

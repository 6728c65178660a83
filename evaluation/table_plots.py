"""Charts of table numbers (grouped bars, lines), written as PNG beside the tables (Agg)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evmoseg.io import atomic_path


@dataclass(frozen=True)
class BarChart:
    """Bars of several series over categories; None values are left out (no bar).

    name: PNG file name; series: (label, one value per category) pairs.
    """

    name: str
    title: str
    ylabel: str
    categories: tuple[str, ...]
    series: tuple[tuple[str, tuple[float | None, ...]], ...]

    def has_values(self) -> bool:
        return any(v is not None for _, values in self.series for v in values)


@dataclass(frozen=True)
class LineChart:
    """Lines (label, xs, ys), e.g. odometry error against segment length."""

    name: str
    title: str
    xlabel: str
    ylabel: str
    lines: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...]

    def has_values(self) -> bool:
        return any(len(xs) for _, xs, _ in self.lines)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    _pyplot().close(fig)
    return path


def write_chart(chart: BarChart | LineChart, path: Path) -> Path:
    """Draw `chart` into the PNG `path` (atomically); returns `path`."""
    if isinstance(chart, LineChart):
        return write_line_chart(chart, path)
    return write_bar_chart(chart, path)


def write_line_chart(chart: LineChart, path: Path) -> Path:
    """Draw a LineChart (markers on every point) into the PNG `path`."""
    fig, ax = _pyplot().subplots(figsize=(7.0, 4.0))
    for label, xs, ys in chart.lines:
        ax.plot(xs, ys, marker="o", label=label)
    ax.set_xlabel(chart.xlabel)
    ax.set_ylabel(chart.ylabel)
    ax.set_title(chart.title, fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def write_bar_chart(chart: BarChart, path: Path) -> Path:
    """Draw a BarChart into the PNG `path`."""
    plt = _pyplot()
    n_cat, n_series = len(chart.categories), len(chart.series)
    width = 0.8 / max(n_series, 1)
    x = np.arange(n_cat)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * n_cat * max(n_series, 2) + 2), 4.0))
    for k, (label, values) in enumerate(chart.series):
        ys = np.array([np.nan if v is None else v for v in values], float)
        bars = ax.bar(x + (k - (n_series - 1) / 2) * width, ys, width, label=label)
        labels = ["" if np.isnan(y) else f"{y:.1f}" for y in ys]
        ax.bar_label(bars, labels=labels, fontsize=7, padding=1)
    ax.set_xticks(x, chart.categories, rotation=25, ha="right", fontsize=8)
    ax.set_ylabel(chart.ylabel)
    ax.set_title(chart.title, fontsize=10)
    top = max((v for _, vals in chart.series for v in vals if v is not None), default=1.0)
    ax.set_ylim(0, 1.35 * top if top > 0 else 1.0)  # room for the legend above the bars
    ax.legend(fontsize=8, loc="upper center", ncol=min(n_series, 3))
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)

"""The figures of ``rampgis compare``, after the paper's evaluation figures.

* ``differences.png``: mean auto - field difference per feature (blue: the scan measures
  more, red: less) with the min-max range of the differences as black bars; slopes
  (percentage points) and lengths (inches) in two panels;
* ``conflicts.png``: pass / fail conflicts per feature, one bar per tolerance margin;
* ``agreement.png``: agreement at each margin, and where the disagreements of the bare
  verdicts go as the margin grows.

Drawn with matplotlib's object API on an Agg canvas (no pyplot state, no display).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rampgis.errors import OutputError

if TYPE_CHECKING:
    from rampgis.evaluate.compare import Comparison

__all__ = [
    "FEATURE_NAMES",
    "plot_differences",
    "plot_conflicts",
    "plot_agreement",
    "plot_comparison",
]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Short feature names for axis labels.
FEATURE_NAMES: dict[str, str] = {
    "A": "ramp slope", "B": "ramp cross slope", "C": "ramp width", "D": "left flare",
    "E": "right flare", "F": "gutter slope", "G": "gutter cross slope",
    "H": "road cross slope", "I": "landing cross slope", "J": "landing slope",
    "K": "landing width", "L": "landing depth", "M": "DWS width", "N": "DWS depth",
}
_POS, _NEG, _GREY = "#4c72b0", "#c44e52", "#8c8c8c"


def _label(letter: str) -> str:
    return f"{letter}\n{FEATURE_NAMES.get(letter, '')}"


def _save(fig: Figure, path: str | os.PathLike, dpi: int) -> Path:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the figure ({exc.strerror or exc})") from None
    return path


def _no_data(ax, text: str = "no pairs") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color=_GREY)
    ax.set_xticks([])


def plot_differences(features: pd.DataFrame, path: str | os.PathLike, *, dpi: int = 120,
                     title: str = "") -> Path:
    """Mean difference per feature with min-max bars, slopes and lengths side by side.

    Parameters
    ----------
    features
        ``Comparison.features``: columns ``feature``, ``unit``, ``n_pairs``,
        ``mean_diff``, ``min_diff``, ``max_diff``.
    path
        PNG to write.
    """
    fig = Figure(figsize=(11, 4.2), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    for ax, unit, ylabel in ((axes[0], "pct", "auto - field (percentage points)"),
                             (axes[1], "in", "auto - field (inches)")):
        df = features[(features.unit == unit) & (features.n_pairs > 0)]
        ax.axhline(0.0, color="black", lw=0.8)
        ax.set_ylabel(ylabel)
        ax.set_title("slopes" if unit == "pct" else "lengths")
        if df.empty:
            _no_data(ax)
            continue
        x = np.arange(len(df))
        mean = df.mean_diff.to_numpy(float)
        ax.bar(x, mean, color=np.where(mean >= 0, _POS, _NEG), width=0.6)
        lo, hi = df.min_diff.to_numpy(float), df.max_diff.to_numpy(float)
        ax.errorbar(x, mean, yerr=np.vstack([mean - lo, hi - mean]), fmt="none",
                    ecolor="black", capsize=4, lw=1.2)
        for xi, m, n in zip(x, mean, df.n_pairs, strict=True):
            ax.annotate(f"{m:+.2f}\n(n={int(n)})", (xi, m), textcoords="offset points",
                        xytext=(14, 0), fontsize=7, va="center")
        ax.set_xticks(x, [_label(f) for f in df.feature], fontsize=8)
        ax.set_xlim(-0.6, len(df) - 0.4)
        ax.grid(axis="y", alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_conflicts(features: pd.DataFrame, margins: tuple[float, ...],
                   path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Pass / fail conflicts per judged feature, one bar per tolerance margin."""
    fig = Figure(figsize=(9, 4.2), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    df = features[features.rule.astype(str) != ""]
    df = df[df.n_compared > 0]
    ax.set_ylabel("conflicts (auto pass != field pass)")
    ax.set_title("compliance conflicts per feature")
    if df.empty:
        _no_data(ax, "no feature compared")
    else:
        x = np.arange(len(df))
        width = 0.8 / max(len(margins), 1)
        colours = ["#c44e52", "#dd8452", "#ccb974", "#8c8c8c", "#64b5cd"]
        for i, p in enumerate(margins):
            vals = df[f"conflicts_{p:g}"].to_numpy(float)
            bars = ax.bar(x + (i - (len(margins) - 1) / 2) * width, vals, width,
                          color=colours[i % len(colours)], label=f"margin {p:g} %")
            ax.bar_label(bars, [f"{int(v)}" if v else "" for v in vals], fontsize=7)
        ax.set_xticks(x, [_label(f) for f in df.feature], fontsize=8)
        ax.legend(fontsize=8)
        top = float(df[[f"conflicts_{p:g}" for p in margins]].to_numpy(float).max())
        ax.set_ylim(0, max(top, 1.0) * 1.2)
        ax.yaxis.get_major_locator().set_params(integer=True)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_agreement(summary: dict, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Agreement at each margin (left) and where the bare-verdict conflicts go (right).

    Parameters
    ----------
    summary
        ``Comparison.summary``: ``agreement`` and ``conflicts`` (margin text -> value)
        and ``n_compared``.
    """
    fig = Figure(figsize=(9, 4), dpi=dpi)
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    keys = list(summary["agreement"])
    agree = [np.nan if summary["agreement"][k] is None else summary["agreement"][k]
             for k in keys]
    n = summary["n_compared"]
    left.set_title(f"agreement ({n} feature assessments)")
    left.set_ylabel("agreement")
    left.set_ylim(0, 1.1)
    if n:
        bars = left.bar([f"{k} %" for k in keys], agree, color=_POS, width=0.6)
        left.bar_label(bars, [f"{a:.2f}" for a in agree], fontsize=8)
        left.set_xlabel("tolerance margin")
    else:
        _no_data(left, "no feature compared")
    conflicts = [int(summary["conflicts"][k]) for k in keys]
    right.set_title("conflicts by the margin that explains them")
    if conflicts and conflicts[0]:
        labels = [f"within {b} %" if i == 0 else f"{a}-{b} %"
                  for i, (a, b) in enumerate(zip(keys, keys[1:], strict=False))]
        labels.append(f"beyond {keys[-1]} %")
        counts = [a - b for a, b in zip(conflicts, conflicts[1:], strict=False)] + [conflicts[-1]]
        bars = right.bar(labels, counts, color=["#ccb974"] * (len(counts) - 1) + [_NEG],
                         width=0.6)
        right.bar_label(bars, [str(c) for c in counts], fontsize=8)
        right.set_ylabel(f"of {conflicts[0]} conflicts at {keys[0]} %")
        right.yaxis.get_major_locator().set_params(integer=True)
    else:
        _no_data(right, f"no conflict at {keys[0]} %" if keys else "no margins")
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_comparison(cmp: Comparison, out_dir: str | os.PathLike, *,
                    dpi: int = 120) -> dict[str, Path]:
    """Write ``differences.png``, ``conflicts.png`` and ``agreement.png`` of a
    :class:`~rampgis.evaluate.compare.Comparison` into *out_dir*; returns name -> path."""
    out = Path(out_dir)
    title = f"{cmp.summary['n_ramps_matched']} ramps, rules {cmp.rules}"
    files = {
        "differences.png": plot_differences(cmp.features, out / "differences.png", dpi=dpi,
                                            title=title),
        "conflicts.png": plot_conflicts(cmp.features, cmp.margins, out / "conflicts.png",
                                        dpi=dpi),
        "agreement.png": plot_agreement(cmp.summary, out / "agreement.png", dpi=dpi),
    }
    log.info("wrote %s", ", ".join(map(str, files.values())))
    return files

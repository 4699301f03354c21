"""Plot helpers shared by the experiments: value grids, policy arrows, learning curves."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import matplotlib

matplotlib.use("Agg")  # experiments only write files; never needs a screen
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: (d_col, d_row) of a move on screen, by direction name; rows grow downwards.
DIRECTIONS = {"up": (0, -1), "down": (0, 1), "left": (-1, 0), "right": (1, 0)}


def save(fig: plt.Figure, path: Path) -> Path:
    """Write a figure as PNG (dpi 100, tight) and close it."""
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def value_grid(ax: plt.Axes, values: np.ndarray, fmt: str = "{:.1f}", title: str = "", cmap: str = "RdYlGn",
               text_size: float = 9, blank: np.ndarray | None = None, colors: np.ndarray | None = None,
               text_offset: float = 0.0) -> None:
    """Draw a (rows, cols) array as a grid with each value written in its cell.

    Cells are coloured by the values (``cmap``), or by ``colors`` when given (e.g. a mask of
    terminal cells on a white grid, as the book draws); ``blank`` cells stay empty;
    ``text_offset`` moves the numbers up (negative) to leave room for an arrow.
    """
    values = np.asarray(values, dtype=float)
    if colors is not None:
        ax.imshow(colors, cmap="Blues", vmin=0, vmax=1.6, interpolation="nearest")
    else:
        shown = np.ma.masked_array(values, mask=blank) if blank is not None else values
        ax.imshow(shown, cmap=cmap, interpolation="nearest", alpha=0.8)
    for (row, col), v in np.ndenumerate(values):
        if blank is None or not blank[row, col]:
            ax.text(col, row + text_offset, fmt.format(v + 0.0), ha="center", va="center", fontsize=text_size)
    _grid_lines(ax, values.shape)
    ax.set_title(title, fontsize=10)


def policy_arrows(ax: plt.Axes, shape: tuple[int, int], arrows: Sequence[Iterable[str]], title: str = "",
                  labels: dict[int, str] | None = None, colors: np.ndarray | None = None) -> None:
    """Draw, in each cell of a grid, one arrow per direction name in ``arrows[cell]`` (ties show several).

    ``labels`` writes text instead of arrows in some cells (e.g. ``{0: "T"}``); ``colors`` is an
    optional (rows, cols) array of background values.
    """
    rows, cols = shape
    if colors is not None:
        ax.imshow(colors, cmap="Blues", interpolation="nearest", alpha=0.6)
    else:
        ax.imshow(np.zeros(shape), cmap="Greys", vmin=0, vmax=1)
    for cell, directions in enumerate(arrows):
        row, col = divmod(cell, cols)
        if labels and cell in labels:
            ax.text(col, row, labels[cell], ha="center", va="center", fontsize=11, fontweight="bold")
            continue
        for name in directions:
            draw_arrow(ax, row, col, name)
    _grid_lines(ax, shape)
    ax.set_title(title, fontsize=10)


def draw_arrow(ax: plt.Axes, row: int, col: int, direction: str, length: float = 0.38, y_offset: float = 0.0,
               lw: float = 1.4) -> None:
    """An arrow from the centre of cell (row, col) (shifted down by ``y_offset``) towards ``direction``."""
    dx, dy = DIRECTIONS[direction]
    y = row + y_offset
    ax.annotate("", xy=(col + length * dx, y + length * dy), xytext=(col, y),
                arrowprops=dict(arrowstyle="->", lw=lw, color="black"))


def _grid_lines(ax: plt.Axes, shape: tuple[int, int]) -> None:
    rows, cols = shape
    ax.set_xticks(np.arange(-0.5, cols, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, rows, 1), minor=True)
    ax.grid(which="minor", color="black", linewidth=0.8)
    ax.tick_params(which="both", bottom=False, left=False, labelbottom=False, labelleft=False)


def mean_with_band(ax: plt.Axes, curves: np.ndarray, x: np.ndarray | None = None, label: str = "",
                   color: str | None = None) -> None:
    """Plot the mean over runs (rows of ``curves``) with a band of +- one standard error."""
    curves = np.atleast_2d(np.asarray(curves, dtype=float))
    x = np.arange(1, curves.shape[1] + 1) if x is None else x
    mean = curves.mean(axis=0)
    line = ax.plot(x, mean, label=label, color=color)[0]
    if curves.shape[0] > 1:
        se = curves.std(axis=0, ddof=1) / np.sqrt(curves.shape[0])
        ax.fill_between(x, mean - se, mean + se, color=line.get_color(), alpha=0.2)


def moving_average(values: Sequence[float], window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (shorter at the start)."""
    values = np.asarray(values, dtype=float)
    cumulative = np.concatenate([[0.0], np.cumsum(values)])
    n = np.arange(1, len(values) + 1)
    start = np.maximum(0, n - window)
    return (cumulative[n] - cumulative[start]) / (n - start)

"""Figure plumbing shared by the plots: figure creation on the Agg canvas, PNG bytes and
saving, argument checks, line styles, text wrapping and the layout (titles, legend, axes).

Layout is computed once, in inches, from the measured sizes of the tick labels, axis
labels, titles and legend (:func:`_arrange`), instead of by a layout engine: legends sit
outside the data and a figure is drawn once when saved (constrained layout drew it twice).
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ocp.trajectory import Trajectory, atomic_write_bytes

_DPI = 100
_PAD = 0.1  # figure edge padding [in]


def _new_figure(w: float, h: float) -> Figure:
    """A ``w`` x ``h`` [in] figure on the Agg canvas, without a layout engine (see
    :func:`_arrange`)."""
    fig = Figure(figsize=(w, h), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """``fig`` rendered as PNG."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def save_figure(fig: Figure, path: str | os.PathLike) -> Path:
    """Write ``fig`` as PNG atomically."""
    path = Path(path)
    atomic_write_bytes(path, png_bytes(fig))
    return path


def _check_traj(fn: str, traj) -> Trajectory:
    if not isinstance(traj, Trajectory):
        raise ValueError(f"{fn}: traj must be an ocp.Trajectory, got {type(traj).__name__}")
    return traj


def _check_text(fn: str, name: str, v) -> str | None:
    if v is not None and not isinstance(v, str):
        raise ValueError(f"{fn}: {name} must be a string or None, got {type(v).__name__}")
    return v or None


# ---------------------------------------------------------------------------- layout
def _extent(artist, renderer) -> tuple[float, float]:
    """(width, height) [in] of a text or legend artist (0 when empty or hidden)."""
    if not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
        return 0.0, 0.0
    bb = artist.get_window_extent(renderer)
    return bb.width / _DPI, bb.height / _DPI


def _needs(ax, renderer) -> dict:
    """Room [in] an axes needs around its box for its tick labels, labels and title."""
    if ax.name == "3d":  # labels live inside the 3-D box
        return dict(left=0.35, right=0.35, below=0.2, above=_extent(ax.title, renderer)[1] + 0.1)
    tick = 7 / 72  # tick length + pad [in]
    yt = [_extent(t, renderer)[0] for t in ax.yaxis.get_majorticklabels()]
    xt = [_extent(t, renderer) for t in ax.xaxis.get_majorticklabels()]
    left = (max(yt) + tick if yt else 0.0) + _extent(ax.yaxis.label, renderer)[0] + 0.06
    below = max(h for _, h in xt) + tick if xt else 0.0
    below += _extent(ax.xaxis.label, renderer)[1] + 0.06
    above = _extent(ax.title, renderer)[1] + (0.1 if ax.title.get_text() else 0.0)
    if ax.yaxis.get_offset_text().get_text():
        above = max(above, _extent(ax.yaxis.get_offset_text(), renderer)[1] + 0.08)
    # the last x tick label overhangs the right end by half its width
    right = max(w for w, _ in xt) / 2 if xt else 0.0
    return dict(left=left, right=right, below=below, above=above)


def _wrap(fig, text: str, width_in: float, size: str, renderer) -> str:
    """``text`` wrapped to fit ``width_in``, between its ", "-separated items if it can."""
    t = fig.text(0, 0, text, fontsize=size)
    w = _extent(t, renderer)[0]
    t.remove()
    if w <= width_in:
        return text
    return _wrap_items(text, max(20, int(len(text) * width_in / w)))


def _wrap_items(text: str, chars: int) -> str:
    """``text`` in lines of at most ``chars`` characters, broken between its ", "-separated
    items (an item longer than a line between words)."""
    lines: list[str] = []
    for item in text.split(", "):
        if lines and len(lines[-1]) + 2 + len(item) <= chars:
            lines[-1] += ", " + item
        else:
            lines += textwrap.wrap(item, chars, break_on_hyphens=False) or [""]
    return "\n".join(lines)


def _arrange(
    fig: Figure,
    grid: Sequence[Sequence[Any]],
    *,
    axes_w: float | None = None,
    axes_h: float,
    fig_w: float | None = None,
    title: str | None = None,
    subtitle: str | None = None,
    legend: tuple[list, list] | None = None,
    legend_at: str = "top",
    legend_ncol: int = 4,
    legend_cell: tuple[int, int] | None = None,
) -> None:
    """Size ``fig`` and place the axes of ``grid`` (rows of axes; None or a hidden axes for
    an empty cell) with room for every label, the titles and the legend (outside the data).

    Either ``axes_w`` (each axes' width [in]) or ``fig_w`` (the figure's width [in]) is
    given. ``legend_at`` is "top" (under the titles), "right" or "cell" (in the empty cell
    ``legend_cell`` = (row, col) of the grid).
    """
    r = fig.canvas.get_renderer()
    grid = [[ax if ax is not None and ax.get_visible() else None for ax in row] for row in grid]
    nrow, ncol = len(grid), len(grid[0])
    need = [[_needs(ax, r) if ax is not None else None for ax in row] for row in grid]
    col_left = [
        max((need[i][j]["left"] for i in range(nrow) if need[i][j]), default=0.0)
        for j in range(ncol)
    ]
    col_right = [
        max((need[i][j]["right"] for i in range(nrow) if need[i][j]), default=0.0)
        for j in range(ncol)
    ]
    row_above = [max((n["above"] for n in need[i] if n), default=0.0) for i in range(nrow)]
    row_below = [max((n["below"] for n in need[i] if n), default=0.0) for i in range(nrow)]
    gap = 0.12
    leg = None
    leg_w = leg_h = 0.0
    if legend is not None and legend[0]:
        handles, labels = legend
        ncols = 1 if legend_at != "top" else max(1, min(legend_ncol, len(labels)))
        leg = _legend(fig, handles, labels, ncols)
        leg_w, leg_h = _extent(leg, r)
    right = _PAD + max(col_right[-1], 0.05) + (leg_w + 0.15 if leg and legend_at == "right" else 0)
    left = _PAD + col_left[0]
    wgaps = [col_right[j - 1] + col_left[j] + 0.25 for j in range(1, ncol)]
    hgaps = [row_below[i - 1] + row_above[i] + gap for i in range(1, nrow)]
    fixed_w = axes_w
    if leg is not None and legend_at == "right":  # a tall legend: taller axes
        axes_h = max(axes_h, (leg_h - sum(hgaps)) / nrow)

    def place(left: float, right: float, top: float) -> tuple[float, float, list, list, float]:
        w = fixed_w if fixed_w is not None else (fig_w - left - right - sum(wgaps)) / ncol
        W = left + ncol * w + sum(wgaps) + right
        H = top + nrow * axes_h + sum(hgaps) + row_below[-1] + _PAD
        fig.set_size_inches(W, H)
        x0 = [left + j * w + sum(wgaps[:j]) for j in range(ncol)]
        y_top = [H - top - i * axes_h - sum(hgaps[:i]) for i in range(nrow)]  # from the bottom
        for i, row in enumerate(grid):
            for j, ax in enumerate(row):
                if ax is not None:
                    ax.set_position([x0[j] / W, (y_top[i] - axes_h) / H, w / W, axes_h / H])
        return W, H, x0, y_top, w

    W, H, x0, y_top, w = place(left, right, _PAD + row_above[0])
    # x tick labels (rotated or wide categorical ones) must not leave the figure
    xs = [
        t.get_window_extent(r)
        for row in grid
        for ax in row
        if ax is not None and ax.name != "3d"
        for t in ax.xaxis.get_majorticklabels()
        if t.get_text()
    ]
    if xs:
        left += max(0.0, _PAD - min(b.x0 for b in xs) / _DPI)
        right += max(0.0, max(b.x1 for b in xs) / _DPI - (W - _PAD))
    if leg is not None and legend_at == "top":  # fewer columns while it is too wide
        while leg_w > W - 2 * _PAD and ncols > 1:
            leg.remove()
            ncols -= 1
            leg = _legend(fig, handles, labels, ncols)
            leg_w, leg_h = _extent(leg, r)
    # titles centred over the axes (over the figure when wider)
    titles = []
    if title:
        titles.append(fig.suptitle(_wrap(fig, title, W - 2 * _PAD, "large", r), va="top"))
    if subtitle:
        sub = _wrap(fig, subtitle, W - 2 * _PAD, "medium", r)
        titles.append(fig.text(0.5, 1.0, sub, ha="center", va="top", color="0.25"))
    title_h = sum(_extent(t, r)[1] + 0.05 for t in titles)
    top = _PAD + title_h + (leg_h + 0.05 if leg and legend_at == "top" else 0.0) + row_above[0]
    W, H, x0, y_top, w = place(left, right, top)
    centre = (left + (W - right)) / 2
    y = H - _PAD
    for t in titles:
        tw = _extent(t, r)[0]
        t.set_x((centre if tw <= ncol * w + sum(wgaps) else W / 2) / W)
        t.set_y(y / H)
        y -= _extent(t, r)[1] + 0.05
    if leg is not None:
        if legend_at == "top":
            anchor, loc = (centre / W, y / H), "upper center"
        elif legend_at == "right":
            anchor, loc = ((W - right + 0.15) / W, y_top[0] / H), "upper left"
        else:
            i, j = legend_cell
            anchor, loc = ((x0[j] + w / 2) / W, y_top[i] / H), "upper center"
        leg.set_loc(loc)
        leg.set_bbox_to_anchor(anchor, transform=fig.transFigure)


def _legend(fig: Figure, handles: list, labels: list, ncols: int):
    return fig.legend(
        handles, labels, ncols=ncols, fontsize="small", frameon=False, borderaxespad=0.0
    )


def _style(i: int) -> tuple[str, str]:
    """Colour and line style of line ``i`` of a panel: the 10 colours of the cycle solid,
    then the same colours dashed, and so on."""
    return f"C{i % 10}", "-" if (i // 10) % 2 == 0 else "--"


def _x_axis_below(panels: Sequence, ncol: int, xlabel: str) -> list:
    """The lowest of ``panels`` (filling a grid of ``ncol`` columns row by row) in each
    column, which show the (shared) x axis: tick labels and ``xlabel``."""
    lowest = list(panels[max(0, len(panels) - ncol) :])
    for ax in lowest:
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel(xlabel)
    return lowest


def _titles(title: str | None, default: str | None) -> str | None:
    return title if title is not None else default

"""Figure plumbing shared by the plots: figure creation on the Agg canvas, PNG bytes and
saving, argument checks, line styles, text wrapping and the layout.

Layout is matplotlib's constrained layout: it places the axes of a figure's GridSpec with
room for their tick labels, axis labels and titles (rotated tick labels and 3-D axes
included). :func:`_layout` adds what it cannot do: a header of title, subtitle and legend
stacked at the top (constrained layout overlaps a suptitle, a second title line and an
"outside upper" legend), room for a legend beside the axes whose top lines up with theirs,
and a figure size that gives the axes their nominal size. The layout is then frozen (the
engine removed), so that saving draws a figure once.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import ScaledTranslation

from models.errors import InputError
from ocp.files import atomic_write_bytes
from ocp.trajectory import Trajectory

_DPI = 100
_PAD = 0.1  # figure edge padding [in]
_GAP = 0.05  # between the stacked title, subtitle and legend [in]
_AXES_PAD = 0.06  # constrained layout's padding around each axes' decorations [in]
_LEGEND_GAP = 0.15  # between the axes and a legend beside them [in]


def _new_figure(w: float, h: float) -> Figure:
    """A ``w`` x ``h`` [in] figure on the Agg canvas, with constrained layout (see
    :func:`_layout`)."""
    fig = Figure(figsize=(w, h), dpi=_DPI, layout="constrained")
    fig.get_layout_engine().set(w_pad=_AXES_PAD, h_pad=_AXES_PAD, wspace=0.04, hspace=0.0)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """``fig`` rendered as PNG (at its own size and dpi, after its layout).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure of this package (or any on a canvas).

    Returns
    -------
    bytes
        The PNG file's content.
    """
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def save_figure(fig: Figure, path: str | os.PathLike) -> Path:
    """Write ``fig`` as PNG atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path-like
        The PNG file to (over)write; it appears complete or not at all.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    atomic_write_bytes(path, png_bytes(fig))
    return path


def _check_traj(fn: str, traj) -> Trajectory:
    if not isinstance(traj, Trajectory):
        raise InputError.broken(
            f"{fn}: traj", traj, "must be an ocp.Trajectory", got=type(traj).__name__
        )
    return traj


def _check_text(fn: str, name: str, v) -> str | None:
    if v is not None and not isinstance(v, str):
        raise InputError.broken(
            f"{fn}: {name}", v, "must be a string or None", got=type(v).__name__
        )
    return v or None


# ---------------------------------------------------------------------------- layout
def _extent(artist, renderer) -> tuple[float, float]:
    """(width, height) [in] of a text or legend artist (0 when empty or hidden)."""
    if not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
        return 0.0, 0.0
    bb = artist.get_window_extent(renderer)
    return bb.width / _DPI, bb.height / _DPI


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


def _layout(
    fig: Figure,
    axes: Sequence[Any],
    *,
    nrow: int,
    ncol: int,
    axes_h: float,
    axes_w: float | None = None,
    fig_w: float | None = None,
    title: str | None = None,
    subtitle: str | None = None,
    legend: tuple[list, list] | None = None,
    legend_at: str = "top",
    legend_ncol: int = 4,
    anchor: Any = None,
) -> None:
    """Size ``fig`` and lay it out: constrained layout for the axes grid (``nrow`` x
    ``ncol``; ``axes`` its visible axes), the titles and the legend in a header above it.

    Either ``axes_w`` (each axes' width [in]) or ``fig_w`` (the figure's width [in]) is
    given; ``axes_h`` is each axes' height [in]. ``legend_at`` is "top" (under the titles,
    centred, in at most ``legend_ncol`` columns), "right" (beside ``anchor``, the top right
    axes, its top at theirs) or "cell" (at the top of ``anchor``, a hidden axes in an empty
    cell of the grid).
    """
    r = fig.canvas.get_renderer()
    leg, leg_w, leg_h = None, 0.0, 0.0
    if legend is not None and legend[1]:
        handles, labels = legend
        ncols = max(1, min(legend_ncol, len(labels))) if legend_at == "top" else 1
        leg = _legend(fig, handles, labels, ncols)
        leg_w, leg_h = _extent(leg, r)
    side = leg_w + _LEGEND_GAP if leg is not None and legend_at == "right" else 0.0
    W = fig_w if fig_w is not None else ncol * (axes_w + 1.0) + side + 2 * _PAD
    if leg is not None and legend_at == "top":  # fewer columns while it is too wide
        while leg_w > W - 2 * _PAD and ncols > 1:
            leg.remove()
            ncols -= 1
            leg = _legend(fig, handles, labels, ncols)
            leg_w, leg_h = _extent(leg, r)
    if legend_at == "right":  # a tall legend: taller axes
        axes_h = max(axes_h, leg_h / nrow)
    texts = []  # (artist, text, font size); y given: constrained layout leaves them be
    if title:
        texts.append((fig.suptitle(title, y=1.0, va="top"), title, "large"))
    if subtitle:
        sub = fig.text(0.5, 1.0, subtitle, ha="center", va="top", color="0.25")
        texts.append((sub, subtitle, "medium"))

    def place(W: float, body_h: float) -> float:
        """Size the figure ``W`` wide with ``body_h`` [in] for the axes grid; the header."""
        top, ys = _PAD, []
        for t, text, size in texts:
            t.set_text(_wrap(fig, text, W - 2 * _PAD, size, r))
            ys.append(top)
            top += _extent(t, r)[1] + _GAP
        leg_y = top
        if leg is not None and legend_at == "top":
            top += leg_h + _GAP
        H = top + body_h + _PAD
        fig.set_size_inches(W, H)
        centre = (W - side) / 2  # over the axes, over the figure when wider
        for (t, _, _), y in zip(texts, ys):
            x = centre if _extent(t, r)[0] <= W - side - 2 * _PAD else W / 2
            t.set_position((x / W, 1 - y / H))
        if leg is not None and legend_at == "top":
            leg.set_loc("upper center")
            leg.set_bbox_to_anchor((0.5, 1 - leg_y / H), transform=fig.transFigure)
        elif leg is not None and legend_at == "right":
            shift = ScaledTranslation(_LEGEND_GAP, 0.0, fig.dpi_scale_trans)
            leg.set_loc("upper left")
            leg.set_bbox_to_anchor((1.0, 1.0), transform=anchor.transAxes + shift)
        elif leg is not None:
            leg.set_loc("upper center")
            leg.set_bbox_to_anchor((0.5, 1.0), transform=anchor.transAxes)
        rect = (_PAD / W, _PAD / H, 1 - (2 * _PAD + side) / W, 1 - (top + _PAD) / H)
        fig.get_layout_engine().set(rect=rect)
        return H

    # lay out once at a first guess, then grow the figure by what the axes lack
    body_h = nrow * axes_h + sum(_row_decor(fig, i) for i in range(nrow))
    H = place(W, body_h)
    engine = fig.get_layout_engine()
    engine.execute(fig)
    boxes = [ax.get_position(original=True) for ax in axes]
    W0, H0, rect0 = W, H, engine.get()["rect"]
    ticks0 = [_tick_state(ax) for ax in fig.axes if ax.get_visible()]
    body_h += nrow * (axes_h - min(b.height for b in boxes) * H)
    if axes_w is not None:
        W += ncol * (axes_w - min(b.width for b in boxes) * W)
    place(W, body_h)
    # the decorations keep their size [in]: the layout at the final size follows from this
    # one; only when ticks change with the size does constrained layout run again
    if not _resize_layout(fig, engine, (W0, H0), rect0, ticks0):
        engine.execute(fig)
    # freeze the layout at the final size: with a layout engine, saving would lay the
    # figure out again, in an extra draw without rendering
    with rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)


def _row_decor(fig: Figure, row: int) -> float:
    """A guess of the height [in] the decorations of row ``row`` of the grid take: pads,
    x tick labels and label when shown, axes titles."""
    axes = [
        ax
        for ax in fig.axes
        if ax.get_visible() and ax.get_subplotspec() and ax.get_subplotspec().rowspan.start == row
    ]
    shown = any(ax.xaxis.get_tick_params().get("labelbottom", True) for ax in axes)
    titled = any(ax.get_title() for ax in axes)
    return 0.15 + 0.55 * shown + 0.05 * titled


def _tick_state(ax) -> list:
    """The visible tick locations and labels of ``ax`` (after its aspect is applied)."""
    ax.apply_aspect()
    state = []
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        tol = 1e-9 * max(hi - lo, 1e-300)
        locs = [x for x in axis.get_majorticklocs() if lo - tol <= x <= hi + tol]
        fmt = axis.get_major_formatter()
        state.append((locs, fmt.format_ticks(locs), fmt.get_offset()))
    return state


def _resize_layout(fig: Figure, engine, size0: tuple[float, float], rect0, ticks0: list) -> bool:
    """Move the axes of a constrained layout made at ``size0`` [in] (within ``rect0``, with
    the :func:`_tick_state` ``ticks0`` of the visible axes) to
    where constrained layout would put them at ``fig``'s size (within its rect now), with
    the same decorations: the margins [in] stay, the cells share what changed. False (and
    nothing moved) when that does not hold: spanning cells, unequal ratios, 3-D or fixed-aspect
    axes (their limits or box follow the size), or ticks that change with the size."""
    W0, H0 = size0
    W, H = fig.get_size_inches()
    p = engine.get()
    rect = p["rect"]
    cells = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    gs = {ax.get_subplotspec().get_gridspec() for ax in cells}
    if len(gs) != 1 or len(cells) != len(fig.axes):
        return False
    (gs,) = gs
    nrow, ncol = gs.get_geometry()
    if (
        len(set(gs.get_width_ratios() or [1])) > 1
        or len(set(gs.get_height_ratios() or [1])) > 1
        or any(ax.name != "rectilinear" or ax.get_aspect() != "auto" for ax in cells)
        or any(len(s.rowspan) != 1 or len(s.colspan) != 1 for s in map(Axes.get_subplotspec, cells))
    ):
        return False

    def gap(n: int, space: float | None, pad: float, size: float) -> float:
        """Padding [in] between two cells of a row or column of ``n`` at a figure size
        ``size`` [in] (that of get_margin_from_padding)."""
        return 2 * max(pad, space / 2 / n * size) if space else 2 * pad

    wspace = gs.wspace if gs.wspace is not None else p["wspace"]
    hspace = gs.hspace if gs.hspace is not None else p["hspace"]
    d_gap_w = gap(ncol, wspace, p["w_pad"], W) - gap(ncol, wspace, p["w_pad"], W0)
    d_gap_h = gap(nrow, hspace, p["h_pad"], H) - gap(nrow, hspace, p["h_pad"], H0)
    d_w = (rect[2] * W - rect0[2] * W0 - (ncol - 1) * d_gap_w) / ncol
    d_h = (rect[3] * H - rect0[3] * H0 - (nrow - 1) * d_gap_h) / nrow
    visible = [ax for ax in cells if ax.get_visible()]
    old = {}
    for ax in cells:
        b = old[ax] = ax.get_position(original=True)
        s = ax.get_subplotspec()
        i, j = s.rowspan.start, s.colspan.start
        x0 = rect[0] * W + (b.x0 * W0 - rect0[0] * W0) + j * (d_w + d_gap_w)
        y0 = rect[1] * H + (b.y0 * H0 - rect0[1] * H0) + (nrow - 1 - i) * (d_h + d_gap_h)
        w, h = b.width * W0 + d_w, b.height * H0 + d_h
        ax.set_position((x0 / W, y0 / H, w / W, h / H))
        ax.set_in_layout(True)  # set_position takes it out
    if [_tick_state(ax) for ax in visible] == ticks0:
        return True
    for ax, b in old.items():
        ax.set_position(b)
        ax.set_in_layout(True)
    return False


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

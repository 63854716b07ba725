"""Sweep figures: the cost (or another value) against the swept spec fields, :func:`plot_sweep`."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from models.errors import InputError
from ocp.plotting.figures import (
    _extent,
    _layout,
    _new_figure,
    _style,
    _titles,
    _wrap,
    _wrap_items,
    _x_axis_below,
    save_figure,
)
from ocp.plotting.labels import (
    _is_number,
    format_value,
    parameter_label,
    parameter_unit,
    readable_name,
)

#: Legend text of failed sweep cases.
FAILED_LABEL = "failed"


# ---------------------------------------------------------------------------- sweeps
def _order(values: list) -> list[tuple[str, Any]]:
    """Distinct (text, value) pairs of ``values``: numbers sorted numerically, otherwise in order of
    first appearance, "(not set)" last."""
    seen: dict[str, Any] = {}
    for v in values:
        seen.setdefault(format_value(v), v)
    items = list(seen.items())
    if all(_is_number(v) for _, v in items if v is not None):
        items.sort(key=lambda kv: (kv[1] is None, float(kv[1]) if kv[1] is not None else 0.0))
    else:
        items.sort(key=lambda kv: kv[1] is None)
    return items


#: At most this many lines share one sweep panel; more groups get one panel per value of a key.
MAX_LINES = 10
_LEGEND_W = 3.2  # [in] legend entries wider than this wrap
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")  # of a sweep's lines


def _wrap_entries(fig: Figure, labels: list[str], width_in: float, renderer) -> list[str]:
    """Legend entries "k = v, k2 = v2" one item a line (all of them alike) when any is wider
    than ``width_in``; an item still too wide wraps between words."""
    t = fig.text(0, 0, "\n".join(labels), fontsize="small")
    wide = _extent(t, renderer)[0] > width_in
    t.remove()
    if not wide:
        return labels
    out = []
    for label in labels:
        head, _, meaning = label.partition("\n")  # a second line says what the value means
        items = [_wrap(fig, item, width_in, "small", renderer) for item in head.split(", ")]
        out.append("\n".join(items + ([meaning] if meaning else [])))
    return out


def _fit_xticks(ax, texts: list[str], width_in: float, renderer) -> None:
    """Categorical x ticks ``texts`` on an axes ``width_in`` wide, legible: horizontal when
    they fit their slot (wrapped between ", "-separated items or words if needed), else
    vertical; when even vertical ones would touch, only every k-th is labelled."""
    n = len(texts)
    ax.set_xticks(np.arange(n))
    ax.set_xlim(-0.5, n - 0.5)
    slot = width_in / max(n, 1)
    gap = 0.08  # [in] between neighbouring labels

    def widths(labels: list[str]) -> list[float]:
        ax.set_xticklabels(labels)
        return [_extent(t, renderer)[0] for t in ax.get_xticklabels()]

    w = widths(texts)
    if max(w) + gap <= slot:
        return
    wrapped = [
        _wrap_items(t, max(6, int(len(t) * (slot - gap) / wt)) if wt + gap > slot else len(t))
        for t, wt in zip(texts, w)
    ]
    if max(t.count("\n") for t in wrapped) < 3 and max(widths(wrapped)) + gap <= slot:
        return
    ax.set_xticklabels(texts, rotation=90, ha="center", va="top")
    thick = max(_extent(t, renderer)[0] for t in ax.get_xticklabels())  # rotated: line height
    k = max(1, math.ceil((thick + gap) / slot))
    if k > 1:  # label every k-th tick (the rest stay as unlabelled ticks)
        ax.set_xticklabels(
            [t if i % k == 0 else "" for i, t in enumerate(texts)], rotation=90, ha="center"
        )


@dataclass
class _Groups:
    """How a sweep's rows are drawn: the x key, the lines and the panels (see plot_sweep)."""

    xkey: str
    numeric_x: bool
    x: np.ndarray  # (n_rows,) x of each row (its category's index on a categorical x)
    cats: list[str] | None  # the categories of a categorical x, in order
    y: np.ndarray  # (n_rows,) the value, NaN when missing
    ok: np.ndarray  # (n_rows,) bool: status "ok" and a finite value
    line_keys: list[str]  # keys whose value combinations are the lines
    lines: list[tuple]  # the combinations (value indices per line key), in order
    line_of: list[int]  # (n_rows,) each row's line
    panel_key: str | None  # the key with one panel per value, if any
    panel_of: list[int]  # (n_rows,) each row's panel
    shown: dict[str, list[str]]  # key other than x -> its values' texts (with units)

    @property
    def n_panels(self) -> int:
        return len(self.shown[self.panel_key]) if self.panel_key else 1


def _check_parameters(rows, parameter) -> list[str]:
    params = [parameter] if isinstance(parameter, str) else list(parameter)
    if not params or not all(isinstance(p, str) for p in params):
        raise InputError.broken(
            "plot_sweep: parameter", parameter, "must be a dotted path or a list of them"
        )
    if len(set(params)) != len(params):
        raise InputError(
            f"plot_sweep: parameter names a key twice: {params}",
            field="plot_sweep: parameter",
            value=params,
            rule="must not name a key twice",
        )
    if not rows:
        raise InputError(
            "plot_sweep: rows is empty (no case summaries to plot)",
            field="plot_sweep: rows",
            value=rows,
            rule="must not be empty",
        )
    not_dicts = [r for r in rows if not isinstance(r, Mapping)]
    if not_dicts:
        raise InputError(
            "plot_sweep: rows must be dicts (case summaries)",
            field="plot_sweep: rows",
            value=not_dicts[0],
            rule="must be dicts (case summaries)",
        )
    return params


def _group(rows: Sequence[Mapping], params: list[str], units: dict, value: str) -> _Groups:
    """Choose the x key, the lines and the panels of a sweep (see :func:`plot_sweep`)."""
    numeric = [p for p in params if all(_is_number(r.get(p)) for r in rows)]
    # each key's distinct values in order, as (text, value), and each row's index into them
    order_of = {p: _order([r.get(p) for r in rows]) for p in params}
    at = {}
    for p in params:
        index = {t: i for i, (t, _) in enumerate(order_of[p])}
        at[p] = [index[format_value(r.get(p))] for r in rows]

    def n_groups(xk: str) -> int:
        return len({tuple(at[k][i] for k in params if k != xk) for i in range(len(rows))})

    xkey = numeric[0] if numeric else params[0]
    panel_key = None
    if n_groups(xkey) > MAX_LINES:
        # another numeric key on x when that leaves few enough lines, else small multiples
        swap = [p for p in numeric[1:] if n_groups(p) <= MAX_LINES]
        if swap:
            xkey = swap[0]
        else:
            others = [p for p in params if p != xkey]
            panel_key = max(others, key=lambda k: len(order_of[k]))
    others = [p for p in params if p != xkey]
    line_keys = [k for k in others if k != panel_key]
    combos = [tuple(at[k][i] for k in line_keys) for i in range(len(rows))]
    lines = sorted(set(combos))

    def y_of(r) -> float:
        v = r.get(value)
        return float(v) if _is_number(v) and math.isfinite(v) else math.nan

    y = np.array([y_of(r) for r in rows])
    numeric_x = bool(numeric)
    return _Groups(
        xkey=xkey,
        numeric_x=numeric_x,
        x=np.array([float(r.get(xkey)) for r in rows] if numeric_x else at[xkey], dtype=float),
        cats=None if numeric_x else [t for t, _ in order_of[xkey]],
        y=y,
        ok=np.array([r.get("status") == "ok" for r in rows]) & np.isfinite(y),
        line_keys=line_keys,
        lines=lines,
        line_of=[lines.index(c) for c in combos],
        panel_key=panel_key,
        panel_of=at[panel_key] if panel_key else [0] * len(rows),
        shown={k: [format_value(v, units[k]) for _, v in order_of[k]] for k in others},
    )


#: A case whose value exceeds both neighbours' by this factor, or falls below both by it,
#: breaks their trend (e.g. a solve stuck in a local optimum): it is circled.
TREND_FACTOR = 1.5

#: Legend text of the circled cases.
SUSPECT_LABEL = "breaks its neighbours' trend (a local optimum?)"


def trend_breaks(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(M,) bool: the points of one line (x numeric, y > 0 finite, any order) whose y is more
    than :data:`TREND_FACTOR` times both neighbours' (in x order), or less than both
    divided by it. End points have one neighbour and are never flagged."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    out = np.zeros(len(y), dtype=bool)
    order = np.argsort(x, kind="stable")
    ys = y[order]
    for k in range(1, len(ys) - 1):
        left, mid, right = ys[k - 1], ys[k], ys[k + 1]
        if not (left > 0 and mid > 0 and right > 0):
            continue
        if mid > TREND_FACTOR * max(left, right) or mid * TREND_FACTOR < min(left, right):
            out[order[k]] = True
    return out


def _draw_line(panels: list, g: _Groups, li: int):
    """Draw line ``li`` of ``g`` in each panel (its failed cases as × at the bottom); the
    artist its legend entry shows."""
    L = len(g.lines)
    color, ls = _style(li)
    ms = 5.0 if L == 1 else 8.0 - 4.0 * li / (L - 1)  # lines that coincide stay visible
    dodge = 0.0 if g.numeric_x or L == 1 else min(0.15, 0.6 / L)
    mark = None
    for pi, ax in enumerate(panels):
        sel = np.array([a == li and b == pi for a, b in zip(g.line_of, g.panel_of)])
        if not sel.any():
            continue
        xg = g.x[sel] + (li - (L - 1) / 2) * dodge
        order = np.argsort(xg, kind="stable")
        xg, yg, okg = xg[order], g.y[sel][order], g.ok[sel][order]
        marker = _MARKERS[li % len(_MARKERS)]
        ls_ = ls if g.numeric_x else ""
        (ln,) = ax.plot(xg[okg], yg[okg], marker, ls=ls_, lw=1.5, color=color, ms=ms)
        if g.numeric_x and okg.sum() >= 3:
            odd = trend_breaks(xg[okg], yg[okg])
            if odd.any():
                ax.plot(
                    xg[okg][odd],
                    yg[okg][odd],
                    "o",
                    ms=ms + 9,
                    mfc="none",
                    mec="crimson",
                    mew=1.8,
                    label="_suspect",
                )
        if mark is None or (okg.any() and not len(mark.get_xdata())):
            mark = ln  # the legend shows a line with points if there is one
        if (~okg).any():
            bottom = blended_transform_factory(ax.transData, ax.transAxes)
            ax.plot(
                xg[~okg],
                np.full((~okg).sum(), 0.04),
                "x",
                color="C3" if L == 1 else color,
                ms=9,
                mew=2,
                transform=bottom,
                clip_on=False,
            )
    return mark


def _draw_lines(fig: Figure, panels: list, g: _Groups, rows, value: str) -> tuple[list, list]:
    """Draw every line of ``g``; the legend's (handles, labels)."""
    value_labels = {r.get("value_label") for r in rows if r.get("value_label")}
    L = len(g.lines)
    handles, labels = [], []
    for li, combo in enumerate(g.lines):
        mark = _draw_line(panels, g, li)
        if g.line_keys:
            label = ", ".join(f"{k} = {g.shown[k][c]}" for k, c in zip(g.line_keys, combo))
        else:
            label = value
        meaning = {rows[i].get("value_label") for i in range(len(rows)) if g.line_of[i] == li}
        if len(value_labels) > 1 and len(meaning) == 1 and None not in meaning:
            label += f"\n({meaning.pop()})"  # what the value means differs between groups
        has_ok = bool(g.ok[np.array(g.line_of) == li].any())
        if has_ok or L > 1:  # (with nothing but failed cases the "failed" entry says it)
            handles.append(mark)
            labels.append(label)
    if g.line_keys:
        labels = _wrap_entries(fig, labels, _LEGEND_W, fig.canvas.get_renderer())
    if any(ln.get_label() == "_suspect" for ax in panels for ln in ax.get_lines()):
        handles.append(Line2D([], [], ls="", marker="o", mfc="none", mec="crimson", ms=12))
        labels.append(SUSPECT_LABEL)
    if (~g.ok).any():
        handles.append(
            Line2D([], [], ls="", marker="x", color="C3" if L == 1 else "k", ms=9, mew=2)
        )
        labels.append(f"{FAILED_LABEL} ({int((~g.ok).sum())})")
    return handles, labels


def _y_label(rows, value: str, value_label: str | None) -> str:
    """What the rows' value means: their common ``value_label``, else ``value_label`` or
    ``value`` (plain ``value`` when the rows disagree)."""
    value_labels = {r.get("value_label") for r in rows if r.get("value_label")}
    if len(value_labels) > 1:
        return value
    if value_labels:
        return next(iter(value_labels))
    return value_label or value


def _label_panels(
    panels: list, g: _Groups, ncol: int, axes_w: float, xlabel: str, ylabel: str
) -> None:
    """Grid, panel titles, axis labels and categorical ticks; y room for the failed cases."""
    for pi, ax in enumerate(panels):
        ax.grid(True, alpha=0.3)
        if g.panel_key:
            ax.set_title(f"{g.panel_key} = {g.shown[g.panel_key][pi]}", fontsize="medium")
        if pi % ncol == 0:  # the first column shows the y label
            ax.set_ylabel(ylabel)
    r = panels[0].figure.canvas.get_renderer()
    for ax in _x_axis_below(panels, ncol, xlabel):
        if g.cats is not None:
            _fit_xticks(ax, g.cats, axes_w, r)
    first, ok, y = panels[0], g.ok, g.y
    if not ok.any():
        first.set_yticks([])
        first.text(
            0.5, 0.5, "every case failed", transform=first.transAxes, ha="center", color="C3"
        )
    elif (~ok).any():  # room for the failed marks at the bottom (the y axes are shared)
        lo, hi = np.min(y[ok]), np.max(y[ok])
        span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
        first.set_ylim(lo - 0.15 * span, hi + 0.08 * span)


def plot_sweep(
    rows: Sequence[Mapping[str, Any]],
    parameter: str | Sequence[str],
    path: str | os.PathLike | None = None,
    *,
    value: str = "cost",
    value_label: str | None = None,
    title: str | None = None,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
    model: str | None = None,
) -> Figure:
    """Cost (or another ``value`` column) against the swept parameter(s).

    * x is the first parameter whose values are all numbers (a numeric axis, lines), else
      the first parameter (categorical ticks, markers; the ticks wrap or turn vertical so
      that none overlap).
    * The other parameters' value combinations are groups: one line (or marker set, side
      by side on a categorical x) per combination, legend entries like
      ``"model.params.m2 = 1.5 kg, task.solve.T = 2.0 s"``, values in numeric order.
    * More than :data:`MAX_LINES` groups: one panel per value of the grouping parameter
      with the most values (shared axes), the remaining combinations as lines.

    Failed cases (status not "ok", or no finite value) are × at the bottom of the axes,
    at their x, labelled "failed". On a numeric x, a case whose value is more than
    :data:`TREND_FACTOR` times both its neighbours' on its line (or less than both divided
    by it) is circled: a suspected local optimum (:func:`trend_breaks`).

    Parameters
    ----------
    rows : sequence of dict
        Case summaries: the parameter keys (values may be numbers, strings, booleans, lists
        or tables), ``"status"`` ("ok" or not), ``value`` (a number, or None for a failed
        case) and optionally ``"value_label"`` (what the value means in that row, e.g. the
        objective's cost label; when the rows disagree the y label is plain ``value``).
    parameter : str or sequence of str
        The swept keys (dotted spec paths), each at most once.
    path : path-like, optional
        Where to write the figure as PNG.
    value : str
        The row key plotted on y.
    value_label : str, optional
        The y label when no row has a ``"value_label"`` (default ``value``).
    title : str, optional
        Replaces the default title ("<model>: cost against <the x field, in words>").
    joint_units : sequence of str, optional
        'rad'/'m' per joint of the robot, for the units of per-joint fields.
    spec : mapping, optional
        The resolved spec: tells the controller law of a swept gain.
    joint_types : mapping of str to str, optional
        Joint name -> "revolute"/"prismatic" (locked joints included), for the units of
        fields named by joint; None: unknown ("rad or m"). See :func:`parameter_unit`.
    model : str, optional
        The robot's name, for the title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (also written to ``path`` when given).
    """
    params = _check_parameters(rows, parameter)
    unit_kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    g = _group(rows, params, {p: parameter_unit(p, **unit_kw) for p in params}, value)
    ncol = min(math.ceil(math.sqrt(g.n_panels)), 4)
    nrow = math.ceil(g.n_panels / ncol)
    axes_w, axes_h = (5.5, 3.6) if g.n_panels == 1 else (3.3, 2.3)
    fig = _new_figure(7, 4.5)
    grid = fig.subplots(nrow, ncol, sharex=True, sharey=True, squeeze=False)
    panels = list(grid.ravel()[: g.n_panels])
    for ax in grid.ravel()[g.n_panels :]:
        ax.set_visible(False)
    handles, labels = _draw_lines(fig, panels, g, rows, value)
    xlabel = parameter_label(g.xkey, **unit_kw)
    _label_panels(panels, g, ncol, axes_w, xlabel, _y_label(rows, value, value_label))
    default = f"{value} against {readable_name(g.xkey)}"
    if g.panel_key:
        default += f", one panel per {readable_name(g.panel_key)}"
    if model:
        default = f"{model}: {default}"
    _layout(
        fig,
        panels,
        nrow=nrow,
        ncol=ncol,
        axes_w=axes_w,
        axes_h=axes_h,
        title=_titles(title, default),
        legend=(handles, labels),
        legend_at="right",
        anchor=grid[0, -1],
    )
    if path is not None:
        save_figure(fig, path)
    return fig

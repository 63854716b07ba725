"""Sweep figures: the cost (or another value) against the swept spec fields, :func:`plot_sweep`."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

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


def plot_sweep(
    rows: Sequence[dict],
    parameter: str | Sequence[str],
    path: str | os.PathLike | None = None,
    *,
    value: str = "cost",
    value_label: str | None = None,
    title: str | None = None,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> Figure:
    """Cost (or another ``value`` column) against the swept parameter(s).

    ``rows`` are case summaries: dicts with the parameter keys, ``status`` ("ok" or not),
    ``value`` (a number, or None for a failed case) and optionally ``"value_label"`` (what
    the value means in that row, e.g. the objective's cost label: when the rows disagree
    the y label is plain ``value``). Parameter values may be numbers, strings, booleans,
    lists or tables.

    * x is the first parameter whose values are all numbers (a numeric axis, lines), else
      the first parameter (categorical ticks, markers; the ticks wrap or turn vertical so
      that none overlap).
    * The other parameters' value combinations are groups: one line (or marker set, side
      by side on a categorical x) per combination, legend entries like
      ``"model.params.m2 = 1.5 kg, task.solve.T = 2.0 s"``, values in numeric order.
    * More than :data:`MAX_LINES` groups: one panel per value of the grouping parameter
      with the most values (shared axes), the remaining combinations as lines.

    Failed cases (status not "ok", or no finite value) are × at the bottom of the axes,
    at their x, labelled "failed". ``joint_units``, ``spec`` and ``joint_types`` refine
    units (:func:`parameter_unit`).
    """
    params = [parameter] if isinstance(parameter, str) else list(parameter)
    if not params or not all(isinstance(p, str) for p in params):
        raise ValueError(
            f"plot_sweep: parameter must be a dotted path or a list of them, got {parameter!r}"
        )
    if len(set(params)) != len(params):
        raise ValueError(f"plot_sweep: parameter names a key twice: {params}")
    if not rows:
        raise ValueError("plot_sweep: rows is empty (no case summaries to plot)")
    if not all(isinstance(r, Mapping) for r in rows):
        raise ValueError("plot_sweep: rows must be dicts (case summaries)")
    unit_kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    units = {p: parameter_unit(p, **unit_kw) for p in params}

    def y_of(r) -> float:
        v = r.get(value)
        return float(v) if _is_number(v) and math.isfinite(v) else math.nan

    numeric = [p for p in params if all(_is_number(r.get(p)) for r in rows)]
    numeric_x = bool(numeric)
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
    shown = {k: [format_value(v, units[k]) for _, v in order_of[k]] for k in others}  # with units
    line_keys = [k for k in others if k != panel_key]
    line_of = [tuple(at[k][i] for k in line_keys) for i in range(len(rows))]
    lines = sorted(set(line_of))
    li_of = [lines.index(c) for c in line_of]
    pi_of = at[panel_key] if panel_key else [0] * len(rows)
    n_panels = len(shown[panel_key]) if panel_key else 1

    if numeric_x:
        x = np.array([float(r.get(xkey)) for r in rows])
        cats = None
    else:
        cats = [t for t, _ in order_of[xkey]]
        x = np.array(at[xkey], dtype=float)
    y = np.array([y_of(r) for r in rows])
    ok = np.array([r.get("status") == "ok" for r in rows]) & np.isfinite(y)
    value_labels = {r.get("value_label") for r in rows if r.get("value_label")}

    ncol = min(math.ceil(math.sqrt(n_panels)), 4)
    nrow = math.ceil(n_panels / ncol)
    axes_w, axes_h = (5.5, 3.6) if n_panels == 1 else (3.3, 2.3)
    fig = _new_figure(7, 4.5)
    grid = fig.subplots(nrow, ncol, sharex=True, sharey=True, squeeze=False)
    panels = list(grid.ravel()[:n_panels])
    for ax in grid.ravel()[n_panels:]:
        ax.set_visible(False)
    r = fig.canvas.get_renderer()
    L = len(lines)
    dodge = 0.0 if numeric_x or L == 1 else min(0.15, 0.6 / L)
    handles, labels = [], []
    for li, combo in enumerate(lines):
        color, ls = _style(li)
        ms = 5.0 if L == 1 else 8.0 - 4.0 * li / (L - 1)  # lines that coincide stay visible
        mark = None
        for pi, ax in enumerate(panels):
            sel = np.array([a == li and b == pi for a, b in zip(li_of, pi_of)])
            if not sel.any():
                continue
            bottom = blended_transform_factory(ax.transData, ax.transAxes)
            xg = x[sel] + (li - (L - 1) / 2) * dodge
            order = np.argsort(xg, kind="stable")
            xg, yg, okg = xg[order], y[sel][order], ok[sel][order]
            (ln,) = ax.plot(
                xg[okg],
                yg[okg],
                _MARKERS[li % len(_MARKERS)],
                ls=ls if numeric_x else "",
                lw=1.5,
                color=color,
                ms=ms,
            )
            if mark is None or (okg.any() and not len(mark.get_xdata())):
                mark = ln  # the legend shows a line with points if there is one
            if (~okg).any():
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
        if line_keys:
            label = ", ".join(f"{k} = {shown[k][c]}" for k, c in zip(line_keys, combo))
        else:
            label = value
        meaning = {rows[i].get("value_label") for i in range(len(rows)) if li_of[i] == li}
        if len(value_labels) > 1 and len(meaning) == 1 and None not in meaning:
            label += f"\n({meaning.pop()})"  # what the value means differs between groups
        has_ok = bool(ok[np.array(li_of) == li].any())
        if has_ok or L > 1:  # (with nothing but failed cases the "failed" entry says it)
            handles.append(mark)
            labels.append(label)
    if line_keys:
        labels = _wrap_entries(fig, labels, _LEGEND_W, r)
    if (~ok).any():
        handles.append(
            Line2D([], [], ls="", marker="x", color="C3" if L == 1 else "k", ms=9, mew=2)
        )
        labels.append(f"{FAILED_LABEL} ({int((~ok).sum())})")
    if len(value_labels) > 1:
        ylabel = value
    elif value_labels:
        ylabel = next(iter(value_labels))
    else:
        ylabel = value_label or value
    xlabel = parameter_label(xkey, **unit_kw)
    for pi, ax in enumerate(panels):
        ax.grid(True, alpha=0.3)
        if panel_key:
            ax.set_title(f"{panel_key} = {shown[panel_key][pi]}", fontsize="medium")
        if pi % ncol == 0:  # the first column shows the y label
            ax.set_ylabel(ylabel)
    for ax in _x_axis_below(panels, ncol, xlabel):
        if cats is not None:
            _fit_xticks(ax, cats, axes_w, r)
    first = panels[0]
    if not ok.any():
        first.set_yticks([])
        first.text(
            0.5, 0.5, "every case failed", transform=first.transAxes, ha="center", color="C3"
        )
    elif (~ok).any():  # room for the failed marks at the bottom
        lo, hi = np.min(y[ok]), np.max(y[ok])
        span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
        first.set_ylim(lo - 0.15 * span, hi + 0.08 * span)
    default = f"{value} against {xkey}"
    if panel_key:
        default += f", one panel per {panel_key}"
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

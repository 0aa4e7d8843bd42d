"""Plots of a built sweep table (:class:`.tables.Table`): grouped bars per cell and a metric
against a varied numeric key, both with the table's bootstrap intervals.

Design: the plots draw only what the table already holds (values, intervals and ``n`` in display
units), so a plot and its table can never disagree. matplotlib is an optional extra, imported when
a plot is drawn; figures are drawn on their own Agg canvas (``FigureCanvasAgg``), so plotting
neither needs a display nor changes the pyplot backend of the caller's process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import _core
from .tables import Column, Row, Table

_UNIT_WORDS = {"metres": "m", "pixels": "px", "MiB": "MiB"}
"""The first word of an observation setting's help (Rust's) and the unit it names."""


def _figure(width: float, height: float) -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError("plots need matplotlib: pip install 'spatialnav[plot]'") from e
    figure = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(figure)
    return figure


def _column(table: Table, name: str) -> Column:
    for column in table.union_columns():
        if column.name == name:
            return column
    shown = ", ".join(c.name for c in table.union_columns())
    raise ValueError(f"the table (layout {table.layout!r}) has no column {name!r}: it has {shown}")


def _axis_label(columns: Sequence[Column]) -> str:
    units = {c.unit for c in columns}
    if len(units) != 1:
        listing = ", ".join(f"{c.name} ({c.unit or 'count'})" for c in columns)
        raise ValueError(f"one axis cannot show columns of different units: {listing}")
    unit = units.pop()
    names = " / ".join(c.name for c in columns)
    return f"{names} ({unit})" if unit else names


def _save(figure: Any, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.tight_layout()
    figure.savefig(out, format="png")
    return out


def _errors(rows: Sequence[Row], name: str) -> tuple[list[float], list[list[float]]]:
    """Per row: the value and the distances down to ``lo`` and up to ``hi`` (NaN where absent)."""
    values, below, above = [], [], []
    for row in rows:
        st = row.stats.get(name)
        values.append(math.nan if st is None else st.value)
        below.append(0.0 if st is None else st.value - st.lo)
        above.append(0.0 if st is None else st.hi - st.value)
    return values, [below, above]


def bar_chart(table: Table, path: str | Path, metrics: Sequence[str] = ("SR", "OSR", "SPL")) -> Path:
    """Grouped bars, one group per cell (labelled with its name and ``n``) and one bar per metric,
    with the 95 % bootstrap interval as error bars; written as a PNG to ``path``, which is
    returned. The metrics must share a unit (the axis shows it)."""
    columns = [_column(table, m) for m in metrics]
    label = _axis_label(columns)
    rows = table.rows
    figure = _figure(max(5.0, 1.5 + 0.45 * len(rows) * len(columns)), 3.8)
    axes = figure.add_subplot()
    width = 0.8 / len(columns)
    for i, column in enumerate(columns):
        values, errors = _errors(rows, column.name)
        xs = [g + (i - (len(columns) - 1) / 2) * width for g in range(len(rows))]
        axes.bar(xs, values, width, yerr=errors, capsize=3, label=column.name)
    axes.set_xticks(range(len(rows)), [f"{r.cell}\nn={r.n}" for r in rows])
    axes.set_ylabel(label)
    axes.set_xlabel("cell")
    axes.set_title(f"{table.layout}: 95 % bootstrap CI over episodes", fontsize=10)
    axes.legend()
    return _save(figure, path)


def key_unit(key: str) -> str:
    """The unit of an observation setting as Rust's help names it (``radius`` → ``m``,
    ``map_size`` → ``px``), or ``""``."""
    for line in _core.observation_help():
        name, _, text = line.partition(":")
        if name.strip() == key:
            words = text.split()
            return _UNIT_WORDS.get(words[0], "") if words else ""
    return ""


def metric_against(
    table: Table, key: str, path: str | Path, metric: str = "SR", unit: str | None = None
) -> Path:
    """``metric`` against the numeric value of the varied ``key`` (for example SR against the map
    radius), with the 95 % bootstrap interval as error bars and a band, ``n`` written at each
    point; one line per task and combination of the other varied keys. ``unit`` labels the x axis
    (default: the observation setting's unit, e.g. ``m`` for ``radius``). Written as a PNG to
    ``path``, which is returned. A cell without a numeric ``key`` is a ValueError naming it."""
    column = _column(table, metric)
    series: dict[str, list[tuple[float, Row]]] = {}
    for row in table.rows:
        value = row.keys.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"cell {row.cell!r}: key {key!r} is {value!r}, expected a number to plot by")
        if metric not in row.stats:
            continue
        others = [f"{k}={row.keys[k]}" for k in table.key_names if k != key and k in row.keys]
        label = ", ".join(([row.task] if len(table.tasks) > 1 else []) + others) or metric
        series.setdefault(label, []).append((float(value), row))
    if not series:
        raise ValueError(f"no cell of the table has {metric!r}")
    x_unit = key_unit(key) if unit is None else unit
    figure = _figure(5.0, 3.6)
    axes = figure.add_subplot()
    for label, points in series.items():
        points.sort(key=lambda p: p[0])
        xs = [x for x, _ in points]
        stats = [r.stats[metric] for _, r in points]
        ys = [s.value for s in stats]
        axes.fill_between(xs, [s.lo for s in stats], [s.hi for s in stats], alpha=0.2)
        errors = [[s.value - s.lo for s in stats], [s.hi - s.value for s in stats]]
        axes.errorbar(xs, ys, yerr=errors, marker="o", capsize=3, label=label)
        for x, y, (_, r) in zip(xs, ys, points, strict=True):
            axes.annotate(f"n={r.n}", (x, y), textcoords="offset points", xytext=(4, 6), fontsize=8)
    axes.set_xlabel(f"{key} ({x_unit})" if x_unit else key)
    axes.set_ylabel(_axis_label([column]))
    axes.set_title(f"{metric} against {key}: 95 % bootstrap CI over episodes", fontsize=10)
    if len(series) > 1:
        axes.legend()
    return _save(figure, path)

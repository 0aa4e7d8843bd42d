"""The paper's tables from per-episode records: a value, a seeded bootstrap interval and a paired
difference against a reference cell for every metric of every cell, written as CSV or Markdown.

Design: a table is built from ``episodes.jsonl`` rows, never from a run's summary, so every number
can carry an interval over episodes (:mod:`.stats`). Which metrics a task has, in which order and
in which unit, is Rust's (``_core.metric_names``); a layout (:data:`LAYOUTS`) only names the subset
and order one of the paper's tables shows. Every cell's records are sorted by ``instr_id`` and
its numbers depend on nothing but its own records, the reference's, the seed and the resamples,
so the same runs give the same bytes whatever order the episodes finished in; rows keep the order
the cells were given (the sweep's order). Ratios (unit ``%``) are shown ×100, as in the paper.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _core
from .stats import DEFAULT_RESAMPLES, bootstrap_ci, bootstrap_ratio_ci, paired_test

BINARY_METRICS = ("SR", "OSR", "RGS")
"""Per-episode 0/1 success indicators: paired with the exact McNemar test, the rest with the
paired bootstrap."""

PER_STEP_UNIT = "per step"
"""The unit shown for a per-step telemetry column."""


@dataclass(frozen=True)
class Layout:
    """Which columns one of the paper's tables shows.

    ``metrics`` maps a task to its metric names in column order; the key ``"*"`` serves every task
    not named, and ``None`` means every metric of the task. Names a task does not have (NE for
    REVERIE) are left out for that task. ``per_step`` names step telemetry fields
    (``steps[i][field]`` in the records) shown as their mean per step over all steps.
    """

    title: str
    metrics: Mapping[str, tuple[str, ...] | None]
    per_step: tuple[str, ...] = ()


def _names(text: str) -> tuple[str, ...]:
    return tuple(text.split())


_DISCRETE_MAIN = _names("TL NE OSR SR SPL nDTW")
_REVERIE_OWN = _names("TL OSR SR SPL RGS RGSPL")
_ABLATION = _names("TL NE SR OSR SPL")

LAYOUTS: dict[str, Layout] = {
    "main-results": Layout(
        "main results (the paper's Tables 1-2)",
        {"r2r": _DISCRETE_MAIN, "reverie": _REVERIE_OWN, "r2r-ce": _DISCRETE_MAIN, "rxr-ce": _DISCRETE_MAIN},
    ),
    "smap-baselines": Layout(
        "SMap and baselines (the paper's Table 3)",
        {"*": _names("TL NE OSR SR SPL"), "reverie": _REVERIE_OWN},
    ),
    "components": Layout("components (the paper's Table 4)", {"*": _ABLATION}),
    "visual-format": Layout(
        "visual format (the paper's Table 5)",
        {"*": _names("SR SPL")},
        per_step=("image_bytes", "visual_tokens"),
    ),
    "radius": Layout("map radius (the paper's Table 6)", {"*": _ABLATION}),
    "cells": Layout("every metric of every cell", {"*": None}),
}
"""The tables a sweep can be written as, by name."""


@dataclass(frozen=True)
class Column:
    """One measured column: a metric of the task (``per_step`` False) or a step telemetry field."""

    name: str
    unit: str
    per_step: bool = False

    @property
    def scale(self) -> float:
        """The factor a stored value is shown with: ratios as percent."""
        return 100.0 if self.unit == "%" else 1.0


@dataclass(frozen=True)
class Stat:
    """One column of one cell, already in display units (×100 for ``%``). ``delta`` is the paired
    difference from the reference over the episodes both ran (0 for the reference itself), ``p``
    its two-sided p-value; both None without a reference, across tasks, and ``p`` None for the
    reference itself and for per-step columns."""

    value: float
    lo: float
    hi: float
    delta: float | None = None
    p: float | None = None


@dataclass
class Row:
    """One cell of a :class:`Table`."""

    cell: str
    task: str
    keys: dict[str, object]
    n: int
    stats: dict[str, Stat]
    note: str = ""


@dataclass
class Table:
    """A built table: its rows in the cells' order, the columns of each task, and how the
    intervals and tests were computed."""

    layout: str
    reference: str | None
    seed: int
    resamples: int
    columns: dict[str, list[Column]]
    key_names: list[str]
    rows: list[Row] = field(default_factory=list)

    @property
    def tasks(self) -> list[str]:
        """The tasks of the rows, in first-seen order."""
        return list(self.columns)

    def union_columns(self) -> list[Column]:
        """Every task's columns, each once, in layout order (first task first)."""
        seen: dict[str, Column] = {}
        for columns in self.columns.values():
            for column in columns:
                seen.setdefault(column.name, column)
        return list(seen.values())


@dataclass
class CellResult:
    """The episodes one sweep cell ran: its name, the values of the keys the sweep varies (in the
    sweep's order), its task (``r2r``, ``reverie``, ``r2r-ce``, ``rxr-ce``) and its
    ``episodes.jsonl`` rows."""

    name: str
    keys: dict[str, object]
    task: str
    records: list[dict]

    @classmethod
    def from_run_dir(cls, name: str, keys: Mapping[str, object], task: str, path: str | Path) -> CellResult:
        """Reads ``<path>/episodes.jsonl``. Every line must be a JSON object with a string
        ``instr_id`` (not seen before in the file) and a ``score`` object holding a number for
        every metric of ``task``; anything else is a ValueError naming the file and line. When
        the folder has the runner's ``run.json``, its task must be ``task`` (in any case)."""
        folder = Path(path)
        metrics = [m for m, _ in _core.metric_names(task)]
        run_json = folder / "run.json"
        if run_json.is_file():
            ran = json.loads(run_json.read_text(encoding="utf-8")).get("task")
            # The continuous runner writes the task's display name there ("R2R-CE").
            if isinstance(ran, str) and ran.lower() != task.lower():
                raise ValueError(f"{run_json}: field task is {ran!r}, but cell {name!r} is a {task!r} cell")
        episodes = folder / "episodes.jsonl"
        try:
            text = episodes.read_text(encoding="utf-8")
        except OSError as e:
            raise ValueError(f"{episodes}: cannot read the episodes of cell {name!r}: {e}") from e
        records: list[dict] = []
        seen: dict[str, int] = {}
        for number, line in enumerate(text.splitlines(), start=1):
            where = f"{episodes}:{number}"
            if not line.strip():
                raise ValueError(f"{where}: empty line (expected one JSON object per episode)")
            try:
                record = json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{where}: not valid JSON ({e.msg} at column {e.colno})") from e
            problem = _record_problem(record, metrics)
            if problem:
                raise ValueError(f"{where}: {problem}")
            if record["instr_id"] in seen:
                first = seen[record["instr_id"]]
                raise ValueError(f"{where}: instr_id {record['instr_id']!r} repeats line {first}")
            seen[record["instr_id"]] = number
            records.append(record)
        return cls(name=name, keys=dict(keys), task=task, records=records)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _record_problem(record: object, metrics: Sequence[str]) -> str | None:
    """What is wrong with one episode record for a task with ``metrics``, or None."""
    if not isinstance(record, dict):
        return f"expected a JSON object, got {type(record).__name__}"
    if not isinstance(record.get("instr_id"), str):
        return "field instr_id is missing or not a string"
    score = record.get("score")
    if not isinstance(score, dict):
        return f"episode {record['instr_id']}: field score is missing or not an object"
    for metric in metrics:
        if not _is_number(score.get(metric)):
            found = score.get(metric)
            return f"episode {record['instr_id']}: field score.{metric} is {found!r}, expected a number"
    return None


def layout_columns(layout: str, task: str) -> list[Column]:
    """The columns ``layout`` shows for ``task``: its metrics in layout order with Rust's units,
    then its per-step telemetry."""
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}: expected one of {', '.join(LAYOUTS)}")
    spec = LAYOUTS[layout]
    units = dict(_core.metric_names(task))
    wanted = spec.metrics.get(task, spec.metrics.get("*"))
    names = list(units) if wanted is None else [m for m in wanted if m in units]
    columns = [Column(m, units[m]) for m in names]
    return columns + [Column(f, PER_STEP_UNIT, per_step=True) for f in spec.per_step]


def _by_instr_id(cell: CellResult) -> dict[str, dict]:
    """The cell's records keyed by instr_id in sorted order, checked as the reader checks them."""
    metrics = [m for m, _ in _core.metric_names(cell.task)]
    keyed: dict[str, dict] = {}
    for record in cell.records:
        problem = _record_problem(record, metrics)
        if problem:
            raise ValueError(f"cell {cell.name!r}: {problem}")
        if record["instr_id"] in keyed:
            raise ValueError(f"cell {cell.name!r}: instr_id {record['instr_id']!r} appears twice")
        keyed[record["instr_id"]] = record
    return {k: keyed[k] for k in sorted(keyed)}


def _step_totals(cell: str, records: Sequence[dict], name: str) -> tuple[np.ndarray, np.ndarray]:
    """Per episode: the sum of ``steps[i][name]`` and the number of steps."""
    totals, counts = [], []
    for record in records:
        steps = record.get("steps")
        if not isinstance(steps, list):
            where = f"cell {cell!r}: episode {record['instr_id']}"
            raise ValueError(f"{where}: field steps is missing or not a list")
        values = [s.get(name) if isinstance(s, dict) else None for s in steps]
        for i, value in enumerate(values):
            if not _is_number(value):
                raise ValueError(
                    f"cell {cell!r}: episode {record['instr_id']}: field steps[{i}].{name} is {value!r},"
                    " expected a number"
                )
        totals.append(float(sum(values)))
        counts.append(float(len(values)))
    return np.asarray(totals), np.asarray(counts)


def _metric_values(records: Sequence[dict], name: str) -> np.ndarray:
    return np.asarray([float(r["score"][name]) for r in records], dtype=np.float64)


def build_table(
    cells: Sequence[CellResult],
    layout: str,
    reference: str | None = None,
    seed: int = 0,
    resamples: int = DEFAULT_RESAMPLES,
) -> Table:
    """The table ``layout`` over ``cells``: per cell its number of episodes ``n`` and, per
    column, the mean, its 95 % percentile bootstrap interval over episodes (``seed``,
    ``resamples``) and, against the cell named ``reference`` when it has the same task, the
    paired difference and p-value over the episodes both ran (matched by instr_id; a note says so
    when that is not all of them). A cell without episodes, a reference name that is not a cell,
    repeated cell names and cells that share no episode with the reference are ValueErrors."""
    names = [c.name for c in cells]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"cell names must be unique, repeated: {', '.join(repeated)}")
    if reference is not None and reference not in names:
        raise ValueError(f"unknown reference cell {reference!r}: the cells are {', '.join(names)}")
    columns: dict[str, list[Column]] = {}
    key_names: list[str] = []
    for cell in cells:
        if cell.task not in columns:
            columns[cell.task] = layout_columns(layout, cell.task)
        key_names += [k for k in cell.keys if k not in key_names]
    keyed = {c.name: _by_instr_id(c) for c in cells}
    for cell in cells:
        if not keyed[cell.name]:
            raise ValueError(f"cell {cell.name!r} has no episodes")
    ref_cell = next((c for c in cells if c.name == reference), None)
    table = Table(layout, reference, seed, resamples, columns, key_names)
    for cell in cells:
        records = list(keyed[cell.name].values())
        stats: dict[str, Stat] = {}
        note = ""
        paired: list[str] | None = None
        if ref_cell is not None and ref_cell.task == cell.task and cell is not ref_cell:
            paired = [k for k in keyed[cell.name] if k in keyed[ref_cell.name]]
            if not paired:
                raise ValueError(
                    f"cell {cell.name!r} shares no episode (by instr_id) with reference {reference!r}"
                )
            theirs = len(keyed[ref_cell.name])
            if len(paired) != len(records) or len(paired) != theirs:
                note = f"paired over {len(paired)} shared episodes (cell {len(records)}, reference {theirs})"
        elif ref_cell is not None and ref_cell.task != cell.task:
            note = f"no comparison: reference {reference!r} is a {ref_cell.task} cell"
        for column in columns[cell.task]:
            stats[column.name] = _column_stat(cell, column, keyed, ref_cell, paired, seed, resamples)
        table.rows.append(Row(cell.name, cell.task, dict(cell.keys), len(records), stats, note))
    return table


def _column_stat(
    cell: CellResult,
    column: Column,
    keyed: Mapping[str, Mapping[str, dict]],
    ref_cell: CellResult | None,
    paired: list[str] | None,
    seed: int,
    resamples: int,
) -> Stat:
    records = list(keyed[cell.name].values())
    s = column.scale
    is_reference = ref_cell is not None and cell is ref_cell
    if column.per_step:
        totals, counts = _step_totals(cell.name, records, column.name)
        lo, hi = bootstrap_ratio_ci(totals, counts, seed, resamples)
        delta = 0.0 if is_reference else None
        if paired is not None:
            # The difference of the pooled means over the shared episodes; no test for a ratio.
            mine = _step_totals(cell.name, [keyed[cell.name][k] for k in paired], column.name)
            theirs = _step_totals(ref_cell.name, [keyed[ref_cell.name][k] for k in paired], column.name)
            delta = _pooled(*mine) - _pooled(*theirs)
        return Stat(_pooled(totals, counts), lo, hi, delta, None)
    values = _metric_values(records, column.name)
    lo, hi = bootstrap_ci(values, seed, resamples)
    stat = Stat(float(values.mean()) * s, lo * s, hi * s)
    if is_reference:
        return Stat(stat.value, stat.lo, stat.hi, 0.0, None)
    if paired is None:
        return stat
    a = _metric_values([keyed[cell.name][k] for k in paired], column.name)
    b = _metric_values([keyed[ref_cell.name][k] for k in paired], column.name)
    delta, p = paired_test(a, b, seed, binary=column.name in BINARY_METRICS, resamples=resamples)
    return Stat(stat.value, stat.lo, stat.hi, delta * s, p)


def _pooled(totals: np.ndarray, counts: np.ndarray) -> float:
    return float(totals.sum() / counts.sum()) if counts.sum() else 0.0


def _value(x: float | None, decimals: int = 2) -> str:
    return "" if x is None else f"{x:.{decimals}f}"


def to_csv(table: Table) -> str:
    """The table as CSV, one row per cell: ``cell``, ``task`` (only when the table mixes tasks),
    one column per varied key (empty where a cell lacks it), ``n``, then for every column ``M``:
    ``M``, ``M_lo``, ``M_hi``, ``delta_M``, ``p_M`` (values with 2 decimals, p with 4; empty where
    not applicable), and ``note``. The same table gives the same bytes."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    multi_task = len(table.tasks) > 1
    columns = table.union_columns()
    header = ["cell"] + (["task"] if multi_task else []) + table.key_names + ["n"]
    for c in columns:
        header += [c.name, f"{c.name}_lo", f"{c.name}_hi", f"delta_{c.name}", f"p_{c.name}"]
    writer.writerow(header + ["note"])
    for row in table.rows:
        line = [row.cell] + ([row.task] if multi_task else [])
        line += [_key_text(row.keys[k]) if k in row.keys else "" for k in table.key_names]
        line.append(str(row.n))
        for c in columns:
            st = row.stats.get(c.name)
            if st is None:
                line += [""] * 5
            else:
                line += [_value(st.value), _value(st.lo), _value(st.hi), _value(st.delta), _value(st.p, 4)]
        writer.writerow(line + [row.note])
    return out.getvalue()


def _key_text(value: object) -> str:
    if value is None:
        # A key the cell's policy does not have (random has no instruction setting).
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (str, int, float)):
        return str(value)
    return json.dumps(value, sort_keys=True)


def _shown(x: float, column: Column) -> str:
    """A number as the Markdown table shows it: percent with 1 decimal, metres with 2, per-step
    telemetry (bytes, tokens) whole."""
    decimals = 0 if column.per_step else 1 if column.unit in ("%", "") else 2
    return f"{x:.{decimals}f}"


def _header_unit(column: Column) -> str:
    return f"{column.name} ({column.unit})" if column.unit else column.name


def method_line(table: Table) -> str:
    """How the intervals and p-values of ``table`` were computed, in one sentence."""
    binary = "/".join(BINARY_METRICS)
    return (
        f"95 % bootstrap CI over episodes (seed {table.seed}, {table.resamples} resamples); "
        f"p: McNemar exact for {binary}, paired bootstrap otherwise"
    )


def to_markdown(table: Table) -> str:
    """The table as Markdown: a header naming the layout, the reference and the method, then one
    table per task with ``value [lo, hi]`` cells and, with a reference, a Δ column per metric
    (``+3.2 (p=0.0410)``)."""
    title = LAYOUTS[table.layout].title
    ref = f"`{table.reference}`" if table.reference else "none"
    lines = [f"Layout `{table.layout}`: {title}. Reference: {ref}. {method_line(table)}."]
    for task in table.tasks:
        columns = table.columns[task]
        rows = [r for r in table.rows if r.task == task]
        keys = [k for k in table.key_names if any(k in r.keys for r in rows)]
        head = ["cell", *keys, "n"]
        for c in columns:
            head.append(_header_unit(c))
            if table.reference:
                head.append(f"Δ{c.name}")
        lines += ["", f"### {task}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in rows:
            cells = [r.cell, *((_key_text(r.keys[k]) if k in r.keys else "") or "–" for k in keys), str(r.n)]
            for c in columns:
                st = r.stats[c.name]
                cells.append(f"{_shown(st.value, c)} [{_shown(st.lo, c)}, {_shown(st.hi, c)}]")
                if table.reference:
                    cells.append(_delta_text(st, c, r.cell == table.reference, table.resamples))
            lines.append("| " + " | ".join(cells) + " |")
        notes = [f"{r.cell}: {r.note}" for r in rows if r.note]
        lines += [""] + [f"- {n}" for n in notes] if notes else []
    return "\n".join(lines) + "\n"


def _delta_text(st: Stat, column: Column, is_reference: bool, resamples: int) -> str:
    if is_reference:
        return "ref"
    if st.delta is None:
        return ""
    sign = "+" if st.delta >= 0 else "-"
    text = f"{sign}{_shown(abs(st.delta), column)}"
    if st.p is None:
        return text
    # A bootstrap p of 0 only says that no resample reached zero: below 1 / resamples.
    floor = 1e-4 if column.name in BINARY_METRICS else max(1e-4, 1.0 / resamples)
    return f"{text} (p<{floor:g})" if st.p < floor else f"{text} (p={st.p:.4f})"

"""Reading what a report shows: a run folder or a sweep folder, as plain data.

Design: a run folder is what ``spatialnav rollout`` writes (``run.json``, ``episodes.jsonl``,
``metrics.json``); a sweep folder is what ``spatialnav sweep`` writes (``sweep.json``, one folder
per cell with its shards, ``tables/``, ``plots/``). A sweep's cell becomes a :class:`Run` whose
records are the union of its shards' records, so a cell's report is built like a run's. Every
problem is a :class:`ReportError` naming the file (and the line of ``episodes.jsonl``), which the
command line prints without a traceback and exits with code 2.
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import _core


class ReportError(_core.SpatialNavError):
    """Input a report cannot be built from: names the file, the line and what was expected."""


@dataclass
class Run:
    """One rollout's episodes: its ``run.json``, its records (file order) and, for a rollout
    folder, its ``metrics.json`` (None for a sweep's cell, whose numbers are the sweep's
    tables)."""

    dir: Path
    run: dict[str, Any]
    records: list[dict[str, Any]]
    metrics: dict[str, Any] | None = None
    #: The heading of its pages: the folder's name or the cell's.
    title: str = ""
    #: Where each record is, by instr_id (``<episodes.jsonl> line N``), for errors.
    origin: dict[str, str] = field(default_factory=dict)


@dataclass
class Table:
    """One of a sweep's tables (``tables/<name>.md``, else ``.csv``) as blocks in file order:
    ``("heading", level, text)``, ``("text", text)`` and ``("table", header, rows)``; ``csv``
    is the CSV file beside it, if any."""

    name: str
    blocks: list[tuple]
    csv: Path | None = None


@dataclass
class Cell:
    """A sweep's cell: its name, the values it varies, its folder's name and its episodes."""

    name: str
    varied: dict[str, Any]
    dirname: str
    run: Run


@dataclass
class Sweep:
    """A sweep folder: its ``sweep.json``, its cells, its tables and its plot files."""

    dir: Path
    record: dict[str, Any]
    cells: list[Cell]
    tables: list[Table]
    plots: list[Path]


def read_json(path: Path, what: str) -> Any:
    """The JSON value of ``path``, or a ReportError saying which file and why."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ReportError(f"{path}: cannot read {what}: {e.strerror or e}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ReportError(f"{path} line {e.lineno}: not JSON ({e.msg}); expected {what}") from None


def read_records(path: Path, record_origin: dict[str, str]) -> list[dict[str, Any]]:
    """The records of an ``episodes.jsonl``: one JSON object per line, each with a string
    ``instr_id`` (once) and a list ``steps``; a torn or foreign line is an error naming its
    number. ``record_origin`` gets each record's file and line by instr_id."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ReportError(f"{path}: cannot read the episode records: {e.strerror or e}") from None
    records = []
    seen: dict[str, int] = {}
    lines = text.splitlines()
    for number, line in enumerate(lines, start=1):
        where = f"{path} line {number}"
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as e:
            # The runner streams records: only its last line can be torn (a killed run).
            torn = "; a torn last line: the same rollout command resumes the run and rewrites it"
            raise ReportError(
                f"{where}: not JSON ({e.msg}, column {e.colno}); expected one episode record per line"
                + (torn if number == len(lines) else "")
            ) from None
        if not isinstance(record, dict):
            raise ReportError(f"{where}: a {type(record).__name__}, expected an episode record (an object)")
        if not isinstance(record.get("instr_id"), str):
            raise ReportError(f"{where}: field instr_id is missing or not a string")
        if record["instr_id"] in seen:
            raise ReportError(
                f"{where}: instr_id {record['instr_id']!r} again (first on line {seen[record['instr_id']]})"
            )
        seen[record["instr_id"]] = number
        if not isinstance(record.get("steps", []), list):
            raise ReportError(f"{where}: field steps is not a list")
        if not isinstance(record.get("score", {}), dict):
            raise ReportError(f"{where}: field score is not an object")
        record_origin[record["instr_id"]] = where
        records.append(record)
    return records


def read_run(folder: Path, title: str | None = None) -> Run:
    """A rollout folder: ``run.json`` and ``episodes.jsonl`` required, ``metrics.json`` if there."""
    run = read_json(folder / "run.json", "the run's description (run.json, as rollout writes it)")
    if not isinstance(run, dict) or not isinstance(run.get("env"), str):
        raise ReportError(f"{folder / 'run.json'}: field env is missing; expected rollout's run.json")
    origin: dict[str, str] = {}
    records = read_records(folder / "episodes.jsonl", origin)
    metrics_path = folder / "metrics.json"
    metrics = read_json(metrics_path, "the run's metrics") if metrics_path.is_file() else None
    return Run(folder, run, records, metrics, title or folder.resolve().name, origin)


def markdown_blocks(path: Path) -> list[tuple]:
    """The headings, paragraphs and pipe tables of a Markdown file the sweep wrote (its tables
    use nothing else); the text stays text, never markup."""
    blocks: list[tuple] = []
    rows: list[list[str]] = []

    def end_table() -> None:
        if rows:
            blocks.append(("table", rows[0], rows[1:]))
            rows.clear()

    for line in path.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("|"):
            cells = [c.strip() for c in stripped.strip("|").split("|")]
            if not all(c and set(c) <= set("-: ") for c in cells):  # not the |---| rule
                rows.append(cells)
            continue
        end_table()
        heading = re.match(r"(#{1,6})\s+(.*)", stripped)
        if heading:
            blocks.append(("heading", len(heading.group(1)), heading.group(2)))
        elif stripped:
            blocks.append(("text", stripped))
    end_table()
    return blocks


def read_table(stem: str, md_path: Path | None, csv_path: Path | None) -> Table:
    """A sweep table: its Markdown (the numbers with their intervals, titles and notes) when
    there is one, else its CSV."""
    if md_path is not None:
        blocks = markdown_blocks(md_path)
    else:
        rows = list(csv.reader(io.StringIO(csv_path.read_text(encoding="utf-8"))))
        blocks = [("table", rows[0], rows[1:])] if rows else []
    if not any(b[0] == "table" for b in blocks):
        raise ReportError(f"{md_path or csv_path}: holds no table")
    return Table(stem, blocks, csv_path)


def read_sweep(folder: Path) -> Sweep:
    """A sweep folder. Each cell's shards are found beside ``sweep.json`` (under
    ``cells/<cell folder>/shards/``), so a copied or moved sweep reads the same."""
    path = folder / "sweep.json"
    record = read_json(path, "the sweep's description (sweep.json, as sweep writes it)")
    if not isinstance(record, dict) or not isinstance(record.get("cells"), list):
        raise ReportError(f"{path}: field cells is missing; expected the sweep command's sweep.json")
    cells = []
    for k, c in enumerate(record["cells"]):
        if not isinstance(c, dict) or not all(isinstance(c.get(f), str) for f in ("name", "dir")):
            raise ReportError(f"{path}: cells[{k}] has no name or dir")
        dirname = Path(c["dir"]).name
        shards = [folder / "cells" / dirname / "shards" / Path(s).name for s in c.get("shards", [])]
        if not shards:
            raise ReportError(f"{path}: cells[{k}] ({c['name']!r}) lists no shards")
        runs = [read_run(s) for s in shards]
        origin: dict[str, str] = {}
        for shard in runs:
            for instr_id, where in shard.origin.items():
                if instr_id in origin:
                    raise ReportError(
                        f"{where}: instr_id {instr_id!r} is in two shards (also {origin[instr_id]})"
                    )
                origin[instr_id] = where
        records = [r for run in runs for r in run.records]
        # The shards' run.json differ only in which episodes they hold.
        run = Run(folder / "cells" / dirname, runs[0].run, records, None, c["name"], origin)
        cells.append(Cell(c["name"], c.get("varied") or {}, dirname, run))
    tables_dir = folder / "tables"
    stems = sorted({p.stem for p in tables_dir.glob("*.md")} | {p.stem for p in tables_dir.glob("*.csv")})
    tables = []
    for stem in stems:
        csv_path, md_path = tables_dir / f"{stem}.csv", tables_dir / f"{stem}.md"
        tables.append(
            read_table(stem, md_path if md_path.is_file() else None, csv_path if csv_path.is_file() else None)
        )
    plots = sorted((folder / "plots").glob("*.png"))
    return Sweep(folder, record, cells, tables, plots)


def read_source(folder: Path) -> Run | Sweep:
    """A run folder (it has ``run.json``) or a sweep folder (``sweep.json``)."""
    if (folder / "sweep.json").is_file():
        return read_sweep(folder)
    if (folder / "run.json").is_file():
        return read_run(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: no such folder; expected a rollout's or a sweep's --out folder")
    raise ReportError(
        f"{folder}: has neither run.json (a rollout's folder) nor sweep.json (a sweep's folder)"
    )


__all__ = ["Cell", "ReportError", "Run", "Sweep", "Table", "read_records", "read_run", "read_source"]

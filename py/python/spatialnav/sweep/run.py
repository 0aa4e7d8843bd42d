"""Running a sweep: cells cut into shards, each shard one resumable rollout through the one
runner, scheduled on this machine's cores or on Ray, then gathered into tables and plots.

Design: a shard is plain data (:class:`Shard`: its cell, its instr_ids, its folder), and
:func:`run_shard` runs one in any process, so the local scheduler and Ray run the same code and
write the same records. A shard's folder is named by its position and count under the cell's
hash; the runner's own resume (``episodes.jsonl``) makes a killed sweep run each episode exactly
once, and a finished shard costs nothing to run again. Locally, shards of CPU-bound cells run
one episode at a time on a pool of one thread per core; shards of LLM cells run side by side,
each with the sweep's bound of episodes in flight, and all their clients share one bound on
requests in flight. Tables are built from the records alone, sorted by instr_id, so how a sweep
was cut and scheduled never shows in them.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import datetime
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .. import _core
from ..rollout_setup import llm_client, load_policy, own_settings
from .plan import WORLDS, Cell
from .spec import Spec
from .tables import CellResult, build_table, to_csv, to_markdown

SWEEP_SCHEMA = "spatialnav.sweep/1"


def sweep_cache(out: str | Path) -> Path:
    """Where a sweep in ``out`` keeps its LLM replies unless ``--cache`` names a shared folder
    (a rerun, and a report of the sweep, read them there)."""
    return Path(out) / "llm-cache"


#: Locally, a CPU-bound cell is cut into one shard per core once it has this many episodes per
#: core; below that, the cut costs more (one observer each) than it balances.
MIN_SHARD = 8

#: On Ray, a cell is cut into shards of at most this many episodes unless the spec says.
RAY_SHARD = 50


def cell_dir(out: Path, cell: Cell) -> Path:
    """A cell's folder in the sweep's: ``cells/<name>--<hash>``."""
    return out / "cells" / cell.dirname


@dataclass
class Shard:
    """One piece of a cell: its episodes and the folder its rollout writes."""

    cell: Cell
    index: int
    count: int
    instr_ids: list[str]
    dir: str


def plan_shards(
    cells: list[Cell], out: Path, shard_episodes: int | None, cores: int, ray: bool
) -> list[Shard]:
    """Every cell cut into shards: of ``shard_episodes`` when given; on Ray of ``RAY_SHARD``;
    locally a CPU-bound cell into one per core (when each gets ``MIN_SHARD`` episodes), an
    LLM cell whole (its episodes are in flight together anyway)."""
    shards = []
    for cell in cells:
        n = len(cell.instr_ids)
        if shard_episodes:
            count = math.ceil(n / shard_episodes)
        elif ray:
            count = math.ceil(n / RAY_SHARD)
        elif cell.llm is None and n >= MIN_SHARD * cores:
            count = cores
        else:
            count = 1
        count = max(1, min(count, n))
        for k in range(count):
            ids = cell.instr_ids[k * n // count : (k + 1) * n // count]
            folder = cell_dir(out, cell) / "shards" / f"{k + 1}-of-{count}"
            shards.append(Shard(cell, k, count, ids, str(folder)))
    return shards


def _client_args(cell: Cell, cache: str | None, concurrency: int) -> argparse.Namespace:
    llm = cell.llm or {}
    return argparse.Namespace(
        policy=cell.policy,
        llm_base_url=llm.get("base_url"),
        llm_model=llm.get("model"),
        llm_api_key_env=llm.get("api_key_env"),
        llm_timeout=llm.get("timeout"),
        llm_max_tokens=llm.get("max_tokens"),
        cache=cache,
        replay=False,
        concurrency=concurrency,
    )


def make_client(cell: Cell, cache: str | None, concurrency: int, in_flight_of=None, preview: bool = False):
    """The LLM client of a cell that asks one, checked against its endpoint (``preview``: not
    checked, for a dry run that sends nothing)."""
    args = _client_args(cell, cache, concurrency)
    return llm_client(args, required=True, preview=preview, in_flight_of=in_flight_of)


def run_shard(shard: Shard, cache: str | None, concurrency: int, client=None, stop=None) -> dict[str, Any]:
    """Runs (or resumes) one shard in this process and returns its result; ``client`` is the
    cell's LLM client (made here from the cell's settings when None and the cell asks one)."""
    cell = shard.cell
    world, _task = WORLDS.get(cell.env, cell.split, cell.data_dir, cell.max_steps)
    policy = load_policy(cell.policy, dict(cell.policy_config))
    if client is None and cell.llm is not None:
        client = make_client(cell, cache, concurrency)
    in_flight = concurrency if cell.llm is not None else 1
    identity = {**cell.identity, "shard": f"{shard.index + 1}-of-{shard.count}"}
    result = _core.rollout(
        world,
        policy,
        shard.dir,
        None,
        cell.seed,
        in_flight,
        client,
        cell.fallback,
        identity,
        {"sweep_cell": cell.name},
        cell.template_dir if isinstance(policy, str) else None,
        cell.waypoints,
        cell.observation,
        subset=shard.instr_ids,
        progress=False,
        stop=stop,
        settings=own_settings(policy, dict(cell.policy_config)) or None,
    )
    return {"episodes": result["episodes"], "elapsed_s": result["elapsed_s"], "llm": result["llm"]}


class Progress:
    """The sweep's one progress line on stderr: cells and episodes done, requests, tokens, cost
    and an ETA, read from the shards' ``episodes.jsonl`` as they grow (a line per finished cell
    when stderr is not a terminal)."""

    def __init__(self, shards: list[Shard]) -> None:
        self.shards = shards
        self.cells = list({s.cell.hash: s.cell for s in shards}.values())
        self.total = sum(len(s.instr_ids) for s in shards)
        self._read: dict[str, tuple[int, int]] = {}
        self._done: dict[str, int] = {}
        self.requests = self.prompt = self.completion = 0
        self.cost = 0.0
        self.start = time.monotonic()
        self.start_done: int | None = None
        #: The hashes of the cells every episode of which is on disk, as of the last line.
        self.done_cells: set[str] = set()
        #: Those a log line has announced.
        self.announced: set[str] = set()
        self.tty = sys.stderr.isatty()

    def _scan(self) -> int:
        for s in self.shards:
            path = Path(s.dir) / "episodes.jsonl"
            offset, lines = self._read.get(s.dir, (0, 0))
            try:
                with open(path, "rb") as f:
                    f.seek(offset)
                    chunk = f.read()
            except OSError:
                continue
            # Only whole lines: one being written is read on the next tick.
            end = chunk.rfind(b"\n") + 1
            for line in chunk[:end].splitlines():
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:
                    continue
                lines += 1
                for step in record.get("steps", []):
                    self.requests += step.get("requests", 0)
                    self.prompt += step.get("prompt_tokens", 0)
                    self.completion += step.get("completion_tokens", 0)
                    self.cost += step.get("cost_usd", 0.0)
            self._read[s.dir] = (offset + end, lines)
            self._done[s.dir] = min(lines, len(s.instr_ids))
        return sum(self._done.values())

    def line(self) -> str:
        """The progress line now."""
        done = self._scan()
        if self.start_done is None:
            self.start_done = done
        by_cell: dict[str, int] = {}
        for s in self.shards:
            by_cell[s.cell.hash] = by_cell.get(s.cell.hash, 0) + self._done.get(s.dir, 0)
        self.done_cells = {c.hash for c in self.cells if by_cell.get(c.hash, 0) >= len(c.instr_ids)}
        elapsed = time.monotonic() - self.start
        ran = done - self.start_done
        eta = "--:--:--"
        if ran > 0:
            left = (self.total - done) * elapsed / ran
            eta = str(datetime.timedelta(seconds=round(left)))
        return (
            f"sweep: cells {len(self.done_cells)}/{len(self.cells)}, episodes {done}/{self.total}, "
            f"{self.requests} requests, {self.prompt + self.completion:,} tokens, ${self.cost:.4f}, "
            f"ETA {eta}"
        )

    def show(self, final: bool = False) -> None:
        """Draws the line (a terminal), or prints it when a cell finished (a log)."""
        text = self.line()
        if self.tty:
            end = "\n" if final else ""
            print(f"\r\x1b[2K{text}", end=end, file=sys.stderr, flush=True)
            return
        if self.done_cells - self.announced or (final and not self.announced):
            self.announced |= self.done_cells
            print(text, file=sys.stderr, flush=True)


def make_clients(cells: list[Cell], cache: str | None, concurrency: int) -> dict[str, Any]:
    """The LLM clients of the cells that ask one, by cell hash, each checked against its
    endpoint (before anything runs), all sharing the first one's bound on requests in flight."""
    clients: dict[str, Any] = {}
    bound = None
    for cell in cells:
        if cell.llm is not None:
            clients[cell.hash] = make_client(cell, cache, concurrency, in_flight_of=bound)
            bound = bound or clients[cell.hash]
    return clients


def run_local(
    shards: list[Shard], clients: dict[str, Any], cache: str | None, concurrency: int, cores: int
) -> None:
    """Runs every shard on this machine with the cells' ``clients`` (:func:`make_clients`);
    Ctrl-C stops them all (what finished stays on disk and the same command resumes) and raises
    KeyboardInterrupt."""
    stop = _core.RunStop()
    progress = Progress(shards)
    cpu = [s for s in shards if s.cell.llm is None]
    llm = [s for s in shards if s.cell.llm is not None]
    futures = []
    with (
        concurrent.futures.ThreadPoolExecutor(max(1, cores), thread_name_prefix="sweep-cpu") as cpu_pool,
        concurrent.futures.ThreadPoolExecutor(
            max(1, min(len(llm), 8)), thread_name_prefix="sweep-llm"
        ) as llm_pool,
    ):
        for s in cpu:
            futures.append(cpu_pool.submit(run_shard, s, cache, concurrency, None, stop))
        for s in llm:
            futures.append(llm_pool.submit(run_shard, s, cache, concurrency, clients[s.cell.hash], stop))
        try:
            pending = set(futures)
            while pending:
                done, pending = concurrent.futures.wait(pending, timeout=0.5)
                for f in done:
                    f.result()
                progress.show()
        except BaseException as e:
            stop.request()
            for f in futures:
                f.cancel()
            if isinstance(e, KeyboardInterrupt):
                kept = "the finished episodes are kept; the same command resumes"
                raise KeyboardInterrupt(f"{str(e) or 'interrupted'}: {kept}") from None
            raise
    progress.show(final=True)


def key_columns(cells: list[Cell]) -> dict[str, str]:
    """The table column of each varied key: its last part (``observe.radius`` → ``radius``),
    the whole key where two would share a name or one would be a column the table has."""
    # Every cell varies the same keys, in the same order (see spec.read_spec).
    keys = list(cells[0].varied) if cells else []
    leaves = [k.rsplit(".", 1)[-1] for k in keys]
    reserved = {"cell", "task", "n", "note"}
    return {
        k: (leaf if leaves.count(leaf) == 1 and leaf not in reserved else k)
        for k, leaf in zip(keys, leaves, strict=True)
    }


def gather(cells: list[Cell], shards: list[Shard]) -> list[CellResult]:
    """Each cell's records from its shards, every planned episode present once."""
    columns = key_columns(cells)
    results = []
    for cell in cells:
        records: list[dict] = []
        for s in shards:
            if s.cell.hash == cell.hash:
                records += CellResult.from_run_dir(cell.name, {}, cell.task, s.dir).records
        ids = [r["instr_id"] for r in records]
        missing = sorted(set(cell.instr_ids) - set(ids))
        if missing or len(ids) != len(set(ids)):
            raise _core.SpatialNavError(
                f"cell {cell.name!r}: {len(missing)} planned episodes have no record "
                f"(e.g. {missing[:3]}); run the sweep again to finish them"
            )
        keys = {columns[k]: v for k, v in cell.varied.items()}
        results.append(CellResult(cell.name, keys, cell.task, records))
    return results


def write_outputs(spec: Spec, cells: list[Cell], results: list[CellResult], out: Path) -> dict[str, Path]:
    """The tables (Markdown and CSV) and, when matplotlib is there, the plots."""
    layout = spec.settings.get("layout", "cells")
    table = build_table(
        results,
        layout,
        reference=spec.settings.get("reference"),
        seed=spec.settings.get("bootstrap_seed", 0),
        resamples=spec.settings.get("resamples", 2000),
    )
    tables = out / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    written = {}
    title = spec.settings.get("title")
    markdown = (f"# {title}\n\n" if title else "") + to_markdown(table)
    for suffix, text in (("md", markdown), ("csv", to_csv(table))):
        path = tables / f"{layout}.{suffix}"
        path.write_text(text, encoding="utf-8")
        written[suffix] = path
    try:
        from . import plots

        plot_dir = out / "plots"
        plot_dir.mkdir(exist_ok=True)
        shown = {c.name for c in table.union_columns()}
        bars = [m for m in ("SR", "OSR", "SPL") if m in shown]
        written["bars"] = plots.bar_chart(table, plot_dir / f"{layout}-bars.png", bars)
        for key, column in key_columns(cells).items():
            values = {json.dumps(c.varied.get(key)) for c in cells}
            numeric = all(isinstance(c.varied.get(key), (int, float)) for c in cells)
            if numeric and len(values) > 1 and not isinstance(cells[0].varied.get(key), bool):
                written[column] = plots.metric_against(
                    table, column, plot_dir / f"{layout}-SR-vs-{column}.png"
                )
    except ImportError as e:
        print(f"spatialnav: note: no plots: {e}", file=sys.stderr)
    return written


def sweep_record(spec: Spec, cells: list[Cell], shards: list[Shard], out: Path, status: str) -> dict:
    """``sweep.json``: the resolved spec, the package version, each cell's prompt and data
    source, its folder, shards and episodes file."""
    import spatialnav

    return {
        "schema": SWEEP_SCHEMA,
        "status": status,
        "spec_file": str(spec.path),
        "spec": spec.raw,
        "version": spatialnav.__version__,
        "cells": [
            {
                "name": c.name,
                "hash": c.hash,
                "varied": c.varied,
                "dir": str(cell_dir(out, c)),
                "instr_ids": str(cell_dir(out, c) / "instr_ids.txt"),
                "episodes": len(c.instr_ids),
                "shards": [s.dir for s in shards if s.cell.hash == c.hash],
                "env": c.env,
                "split": c.split,
                "data_source": c.data_source,
                "policy": c.policy,
                "prompt": c.prompt,
                "observation": c.seen,
                "identity": c.identity,
            }
            for c in cells
        ],
    }


def write_plan(spec: Spec, cells: list[Cell], shards: list[Shard], out: Path) -> None:
    """Writes what the sweep will run, before it runs: each cell's ``cell.json`` and
    ``instr_ids.txt``, and ``sweep.json``."""
    for cell in cells:
        folder = cell_dir(out, cell)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "instr_ids.txt").write_text("".join(f"{i}\n" for i in cell.instr_ids), encoding="utf-8")
        # The episodes are in instr_ids.txt beside it.
        described = {k: v for k, v in asdict(cell).items() if k != "instr_ids"}
        (folder / "cell.json").write_text(
            json.dumps(described, indent=2, default=str) + "\n", encoding="utf-8"
        )
    write_json(out / "sweep.json", sweep_record(spec, cells, shards, out, "running"))


def write_json(path: Path, value: Any) -> None:
    """Writes JSON through a temporary file, so a killed sweep never leaves half a file."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


__all__ = [
    "Shard",
    "cell_dir",
    "gather",
    "plan_shards",
    "run_local",
    "run_shard",
    "sweep_record",
    "write_outputs",
    "write_plan",
]

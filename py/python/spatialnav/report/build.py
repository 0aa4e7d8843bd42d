"""Rendering a report's pages from what :mod:`.sources` read.

Design: a run becomes ``index.html`` (every episode, its metrics and telemetry) and one page per
episode under ``episodes/``; a sweep becomes ``index.html`` (its cells, tables and plots) and one
run report per cell under ``cells/<cell folder>/``. Pages link each other by relative paths, so
the folder opens from ``file://`` and can be copied anywhere. The pictures are Rust's:
``_core.EpisodeMaps`` gives each floor's plan (a PNG, shared by every episode on it) and an
episode's paths in the plan's pixels, which are drawn here as SVG over the plan;
``_core.replay_episode`` gives a chosen episode's step images, text observations and prompt.
Templates autoescape everything; the only values marked safe are the ``json`` filter's output,
which escapes ``<``, ``>`` and ``&``.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import sys
import time
from collections import Counter
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
from markupsafe import Markup

from .. import _core
from ..registration import CONTINUOUS_ENV_IDS
from ..sweep.plan import WORLDS
from ..sweep.run import sweep_cache
from .assets import AssetStore
from .select import choose_detailed, succeeded
from .sources import ReportError, Run, Sweep

#: The step telemetry columns of an episode page, in order: the record's field, its heading and
#: how its number is shown.
STEP_FIELDS = [
    ("requests", "requests", "{}"),
    ("cache_hits", "cache hits", "{}"),
    ("retries", "retries", "{}"),
    ("prompt_tokens", "prompt tok", "{:,}"),
    ("completion_tokens", "completion tok", "{:,}"),
    ("visual_tokens", "visual tok", "{:,}"),
    ("image_bytes", "image bytes", "{:,}"),
    ("cost_usd", "cost $", "{:.4f}"),
    ("latency_s", "latency s", "{:.2f}"),
]


def step_cells(step: dict) -> list[str]:
    """A step's telemetry as its row shows it (empty where the record has no number)."""
    return [
        fmt.format(v) if isinstance(v := step.get(key), (int, float)) else "" for key, _, fmt in STEP_FIELDS
    ]


def json_script(value: Any) -> Markup:
    """``value`` as JSON safe inside ``<script type="application/json">``: ``<``, ``>`` and
    ``&`` become ``\\u003c``, ``\\u003e``, ``\\u0026``, so no text can close the element."""
    text = json.dumps(value, ensure_ascii=False, allow_nan=False)
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    # U+2028/9 are legal in JSON; escaped anyway so the text is also a valid JS literal.
    text = text.replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")
    return Markup(text)


def environment() -> jinja2.Environment:
    """The templates, autoescaping every value (whatever the file's suffix)."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("spatialnav.report", "templates"),
        autoescape=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["json"] = json_script
    return env


def page_name(instr_id: str) -> str:
    """An episode page's file name: the instr_id where it is a safe file name, else its safe
    characters and a hash of the whole (so two ids never share a page)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", instr_id)
    if safe != instr_id or safe.startswith("."):
        safe = f"{safe[:60]}-{hashlib.sha256(instr_id.encode()).hexdigest()[:8]}"
    return f"{safe}.html"


def shown(value: Any, unit: str = "") -> str:
    """A metric as a table shows it: ratios in percent, lengths with two decimals."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if unit == "%":
            return f"{100 * value:.1f}"
        return f"{value:.2f}" if isinstance(value, float) else str(value)
    return "" if value is None else str(value)


def numeric(value: Any) -> float | None:
    """A value's sort key (None for what is not a number)."""
    if isinstance(value, bool):
        return float(value)
    # NaN and infinity (which Python's JSON reader accepts) are not JSON: they sort as missing.
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def metric_columns(task: str, records: list[dict], extras: bool = True) -> list[tuple[str, str]]:
    """The score keys the records hold, in the task's report order (from Rust), then (with
    ``extras``) their other numeric keys (a family's own, such as ``collisions``) by name."""
    held = {k for r in records for k, v in (r.get("score") or {}).items() if numeric(v) is not None}
    try:
        ordered = [(k, u) for k, u in _core.metric_names(task) if k in held]
    except _core.SpatialNavError:
        ordered = []
    if not extras:
        return ordered
    known = {k for k, _ in ordered}
    return ordered + [(k, "") for k in sorted(held - known)]


def step_totals(record: dict) -> dict[str, Any]:
    """An episode's telemetry summed over its steps."""
    steps = record.get("steps") or []

    def total(key: str) -> float:
        return sum(s.get(key) or 0 for s in steps)

    return {
        "steps": len(steps),
        "tokens": int(total("prompt_tokens") + total("completion_tokens")),
        "cost_usd": total("cost_usd"),
        "latency_s": total("latency_s"),
        "faults": sum(len(s.get("faults") or []) for s in steps),
    }


@dataclass
class Options:
    """What a build draws: the step-image choice (:func:`.select.choose_detailed`) and where
    real data lives when a run does not say."""

    failures: int = 50
    sample: int = 25
    every: bool = False
    seed: int = 0
    data_dir: str | None = None
    #: The runs' LLM response cache, where the model's replies are read (a sweep's default is
    #: its own ``llm-cache``).
    cache: str | None = None


class Progress:
    """The build's progress on stderr: a ``\\r`` line on a terminal, else a line per tenth."""

    def __init__(self, total: int) -> None:
        self.total = max(total, 1)
        self.done = 0
        self.tty = sys.stderr.isatty()
        self._tenth = 0

    def step(self, what: str) -> None:
        """Counts one page done."""
        self.done += 1
        text = f"report: pages {self.done}/{self.total} ({what})"
        if self.tty:
            print(f"\r\x1b[2K{text}", end="", file=sys.stderr, flush=True)
        elif self.done * 10 // self.total > self._tenth:
            self._tenth = self.done * 10 // self.total
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        """Ends the terminal line."""
        if self.tty:
            print(file=sys.stderr, flush=True)


class Builder:
    """Writes one report into ``out``: its pages, ``static/`` and the shared ``img/``."""

    def __init__(self, out: Path, options: Options) -> None:
        self.out = out
        self.options = options
        self.env = environment()
        self.assets = AssetStore(out)
        self.pages = 0
        self._maps: dict[int, Any] = {}
        self._plans: dict[tuple[int, str], dict[int, dict]] = {}
        self._clients: dict[tuple, Any] = {}
        #: The response cache of the runs being built (the sweep's when building one).
        self.cache = options.cache
        self.progress = Progress(0)
        #: The episodes whose decisions could not be walked again, with why.
        self.replay_errors: list[str] = []

    # -- pages ---------------------------------------------------------------------------

    def write(self, path: Path, template: str, **context: Any) -> None:
        """Renders ``template`` into ``path`` (under ``out``), with ``root`` the way back."""
        path.parent.mkdir(parents=True, exist_ok=True)
        depth = len(path.relative_to(self.out).parts) - 1
        html = self.env.get_template(template).render(root="../" * depth, **context)
        path.write_text(html, encoding="utf-8")
        self.pages += 1

    def copy_static(self) -> None:
        """The stylesheet and the script, beside the pages."""
        folder = self.out / "static"
        folder.mkdir(parents=True, exist_ok=True)
        for name in ("report.css", "report.js"):
            data = resources.files("spatialnav.report").joinpath("static", name).read_bytes()
            (folder / name).write_bytes(data)

    # -- the world's pictures ------------------------------------------------------------

    def world_of(self, run: Run):
        """The world a run ran in (opened once per env, split, data and step limit). Its data
        is --data-dir when given (a run moved from another machine), else the folder the run
        read (``data_source``, which is ``builtin`` for the built-in houses)."""
        r = run.run
        where = f"{run.dir / 'run.json'}"
        source = r.get("data_source")
        data_dir = self.options.data_dir or r.get("data_dir")
        if data_dir is None and isinstance(source, str) and source != _core.BUILTIN_SPLIT:
            data_dir = source
        try:
            world, task = WORLDS.get(
                r["env"], r.get("split"), data_dir, r.get("max_steps") or _core.DEFAULT_MAX_STEPS
            )
        except KeyError as e:
            raise ReportError(f"{where}: field {e.args[0]} is missing") from None
        except (_core.SpatialNavError, OSError) as e:
            raise ReportError(
                f"{where}: cannot open the world of env {r['env']!r} (data {data_dir or 'builtin'}): {e}; "
                "give the data directory with --data-dir"
            ) from None
        return world, task

    def maps_of(self, world) -> Any:
        key = id(world)
        if key not in self._maps:
            self._maps[key] = _core.EpisodeMaps(world)
        return self._maps[key]

    def plans_of(self, maps, scan: str) -> dict[int, dict]:
        """A scan's floor plans by floor (drawn once per scan)."""
        key = (id(maps), scan)
        if key not in self._plans:
            self._plans[key] = {plan["floor"]: dict(plan) for plan in maps.plans(scan)}
        return self._plans[key]

    def plan_href(self, plan: dict) -> str:
        """A plan's image, written the first time a page shows it (floors no path touches are
        never written)."""
        if "href" not in plan:
            plan["href"] = self.assets.put(plan.pop("png"))
        return plan["href"]

    def drawings(self, maps, record: dict, where: str) -> list[dict]:
        """An episode's floors as SVG parts: the plan, the reference and the agent's path cut
        into one polyline per stay on the floor, the start and the goal (``where`` names the
        record in errors: a record of another world)."""
        try:
            paths = maps.episode(record)
        except _core.SpatialNavError as e:
            raise ReportError(f"{where}: {e}") from None
        plans = self.plans_of(maps, paths["scan"])
        agent, reference, goal = paths["walked"], paths["reference"], paths.get("goal")
        floors = sorted({p[0] for p in agent} | {p[0] for p in reference} | ({goal[0]} if goal else set()))
        out = []
        for floor in floors:
            plan = plans.get(floor)
            if plan is None:
                continue
            size = max(plan["width"], plan["height"])
            self.plan_href(plan)
            out.append(
                {
                    "plan": plan,
                    "stroke": max(1.5, size / 200),
                    "reference": runs_on(reference, floor),
                    "agent": runs_on(agent, floor),
                    "dots": pose_dots(agent, floor),
                    "start": agent[0][1:] if agent and agent[0][0] == floor else None,
                    "goal": goal[1:] if goal and goal[0] == floor else None,
                    "goal_radius": paths.get("goal_radius_px") or 0,
                }
            )
        return out

    # -- a run ---------------------------------------------------------------------------

    def build_run(self, run: Run, folder: Path, up: dict | None = None) -> None:
        """A run's index and episode pages under ``folder``; ``up`` links a sweep's index."""
        world, task = self.world_of(run)
        maps = self.maps_of(world)
        records = sorted(run.records, key=lambda r: r["instr_id"])
        o = self.options
        detailed = choose_detailed(records, o.failures, o.sample, o.every, o.seed)
        # The index has its own steps column (decisions); the page shows the score's.
        columns = [c for c in metric_columns(task, records) if c[0] != "steps"]
        page_columns = metric_columns(task, records)
        rows = []
        for k, record in enumerate(records):
            score = record.get("score") or {}
            totals = step_totals(record)
            rows.append(
                {
                    "index": k,
                    "record": record,
                    "page": f"episodes/{page_name(record['instr_id'])}",
                    "success": succeeded(record),
                    "metrics": [shown(score.get(key), unit) for key, unit in columns],
                    "totals": totals,
                    "detailed": record["instr_id"] in detailed,
                }
            )
        # What the script sorts and filters by, one entry per row in the table's order.
        data = [
            {
                "success": r["success"],
                "scan": r["record"].get("scan", ""),
                "text": f"{r['record']['instr_id']} {r['record'].get('instruction', '')}".lower(),
                "keys": [r["record"]["instr_id"], r["record"].get("scan", ""), float(r["success"])]
                + [numeric((r["record"].get("score") or {}).get(key)) for key, _ in columns]
                + [
                    numeric(r["totals"][key])
                    for key in ("steps", "tokens", "cost_usd", "latency_s", "faults")
                ]
                + [r["record"].get("instruction", "")],
            }
            for r in rows
        ]
        summary = []
        if run.metrics:
            for key, unit in metric_columns(task, [{"score": run.metrics}], extras=False):
                if isinstance(run.metrics.get(key), (int, float)):
                    summary.append((key, shown(run.metrics[key], unit), unit))
        self.write(
            folder / "index.html",
            "run.html.j2",
            title=run.title,
            run=run.run,
            up=up,
            columns=columns,
            rows=rows,
            data=data,
            summary=summary,
            scans=sorted({r["record"].get("scan", "") for r in rows}),
            detailed=len(detailed),
            options=o,
        )
        self.progress.step(run.title)
        for k, row in enumerate(rows):
            self.build_episode(run, world, maps, row, rows, k, page_columns, folder)
            self.progress.step(row["record"]["instr_id"])

    def build_episode(
        self, run: Run, world, maps, row: dict, rows: list[dict], k: int, columns, folder: Path
    ) -> None:
        record = row["record"]
        steps = record.get("steps") or []
        replayed: dict[int, dict] = {}
        replay_error = None
        if row["detailed"] and steps:
            try:
                replayed = self.replay(run, world, record, len(steps))
            except _core.SpatialNavError as e:
                # One episode that cannot be walked again (a plugin policy, a record edited by
                # hand) loses its step images, not the report: its page says why.
                replay_error = str(e)
                self.replay_errors.append(f"{record['instr_id']}: {e}")
        score = record.get("score") or {}
        self.write(
            folder / row["page"],
            "episode.html.j2",
            title=f"{record['instr_id']} — {run.title}",
            run=run.run,
            run_title=run.title,
            record=record,
            row=row,
            metrics=[(key, shown(score.get(key), unit), unit) for key, unit in columns],
            floors=self.drawings(maps, record, run.origin.get(record["instr_id"], record["instr_id"])),
            steps=steps,
            step_fields=[(key, label) for key, label, _ in STEP_FIELDS],
            step_cells=[step_cells(s) for s in steps],
            replayed=replayed,
            replay_error=replay_error,
            actions=Counter(record.get("actions") or []).most_common(),
            previous=rows[k - 1]["page"] if k > 0 else None,
            next=rows[k + 1]["page"] if k + 1 < len(rows) else None,
            options=self.options,
        )

    def replay(self, run: Run, world, record: dict, count: int) -> dict[int, dict]:
        """An episode's ``count`` decisions walked again with the run's policy and settings:
        each step's images (as report paths), texts and prompt (its images as report paths)."""
        r = run.run
        policy = r.get("policy", "")
        template_dir = (r.get("policy_config") or {}).get("template_dir")
        continuous = CONTINUOUS_ENV_IDS.get(r.get("env", ""))
        views = _core.replay_episode(
            world,
            record,
            list(range(count)),
            policy,
            r.get("observation") or {},
            template_dir,
            bool(continuous and continuous["waypoints"]),
            self.reply_client(r),
        )
        replayed = {}
        for view in views:
            view = dict(view)
            for image in ("spatial_map", "compass"):
                data = view.get(image)
                view[image] = self.assets.put(data) if data else None
            if view.get("prompt") is not None:
                view["prompt"] = [
                    {
                        "role": m["role"],
                        "parts": [
                            {"image": self.assets.put(p)} if isinstance(p, bytes) else {"text": p}
                            for p in m["parts"]
                        ],
                    }
                    for m in view["prompt"]
                ]
            replayed[view["step"]] = view
        return replayed

    def reply_client(self, r: dict):
        """A client that only reads the response cache (it never sends), set as the run's was
        (its model and token cap are part of a reply's key); None for a run that asked no LLM
        or when there is no cache to read."""
        if not r.get("llm_model") or not self.cache or not Path(self.cache).is_dir():
            return None
        key = (self.cache, r["llm_model"], r.get("llm_max_tokens"))
        if key not in self._clients:
            self._clients[key] = _core.LlmClient(
                model=r["llm_model"],
                max_completion_tokens=r.get("llm_max_tokens"),
                max_tokens=r.get("llm_max_tokens"),
                cache=self.cache,
                replay=True,
            )
        return self._clients[key]

    # -- a sweep -------------------------------------------------------------------------

    def build_sweep(self, sweep: Sweep) -> None:
        """The sweep's index (cells, tables, plots) and each cell's run report."""
        if self.cache is None:
            self.cache = str(sweep_cache(sweep.dir))
        plots = [(p.name, self.assets.put(p.read_bytes())) for p in sweep.plots]
        tables = []
        for t in sweep.tables:
            csv_href = None
            if t.csv is not None:
                # The numbers as the sweep wrote them, beside the page.
                (self.out / "tables").mkdir(exist_ok=True)
                shutil.copyfile(t.csv, self.out / "tables" / t.csv.name)
                csv_href = f"tables/{t.csv.name}"
            tables.append({"name": t.name, "blocks": t.blocks, "csv_href": csv_href})
        cells = [
            {
                "name": c.name,
                "varied": c.varied,
                "href": f"cells/{c.dirname}/index.html",
                "episodes": len(c.run.records),
                "success": sum(succeeded(r) for r in c.run.records),
                "env": c.run.run.get("env", ""),
                "policy": c.run.run.get("policy", ""),
            }
            for c in sweep.cells
        ]
        self.write(
            self.out / "index.html",
            "sweep.html.j2",
            title=sweep.record.get("spec", {}).get("title") or sweep.dir.resolve().name,
            sweep=sweep.record,
            cells=cells,
            tables=tables,
            plots=plots,
        )
        self.progress.step("sweep")
        for c in sweep.cells:
            self.build_run(c.run, self.out / "cells" / c.dirname, up={"href": "../../index.html"})


#: An agent's path with more places than this (a low-level run's every action) gets no dots:
#: they would hide the path.
MAX_DOTS = 20


def pose_dots(points: list, floor: int) -> list[tuple[int, float, float]]:
    """The numbered places of a path on ``floor`` (a pose that did not move is one place)."""
    places = [(k, x, y) for k, (f, x, y) in enumerate(points) if f == floor]
    kept = [p for i, p in enumerate(places) if i == 0 or p[1:] != places[i - 1][1:]]
    return kept if len(kept) <= MAX_DOTS else []


def runs_on(points: list, floor: int) -> list[str]:
    """The SVG ``points`` of each stretch of ``points`` that stays on ``floor``."""
    out, current = [], []
    for f, x, y in points:
        if f == floor:
            current.append(f"{x:.1f},{y:.1f}")
        elif current:
            out.append(" ".join(current))
            current = []
    if current:
        out.append(" ".join(current))
    return out


def folder_bytes(folder: Path) -> int:
    """The size of every file under ``folder``."""
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def build_report(source: Run | Sweep, out: Path, options: Options) -> dict[str, Any]:
    """Writes the report of ``source`` into ``out`` and returns what it wrote: ``pages``,
    ``bytes``, ``images`` (files written), ``shared`` (images reused) and ``seconds``."""
    start = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    builder = Builder(out, options)
    if isinstance(source, Sweep):
        total = 1 + sum(1 + len(c.run.records) for c in source.cells)
    else:
        total = 1 + len(source.records)
    builder.progress = Progress(total)
    builder.copy_static()
    try:
        if isinstance(source, Sweep):
            builder.build_sweep(source)
        else:
            builder.build_run(source, out)
    finally:
        builder.progress.close()
    return {
        "pages": builder.pages,
        "bytes": folder_bytes(out),
        "images": builder.assets.written,
        "shared": builder.assets.shared,
        "seconds": time.monotonic() - start,
        "replay_errors": builder.replay_errors,
    }


__all__ = ["Options", "build_report", "json_script", "page_name"]

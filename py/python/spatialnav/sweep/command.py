"""``spatialnav sweep SPEC.toml --out DIR``: the command, its dry run and its cost estimate.

Design: the command only joins the stages: read the spec (:mod:`.spec`), resolve and check every
cell (:mod:`.plan`), then either estimate (``--dry-run``, nothing runs or is sent) or run the
shards (:mod:`.run`, or :mod:`.ray_backend`) and write the tables and plots from the records.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from .. import _core
from ..rollout_setup import interruptible, llm_policy_names
from .plan import WORLDS, Cell, Options, resolve
from .run import (
    gather,
    make_client,
    make_clients,
    plan_shards,
    run_local,
    sweep_cache,
    sweep_record,
    write_json,
    write_outputs,
    write_plan,
)
from .spec import SpecError, read_spec

EXAMPLE = "spatialnav sweep examples/sweeps/components.toml --out runs/components"


def add_sweep_command(sub, add_command) -> argparse.ArgumentParser:
    """Adds ``sweep`` to the command line's subcommands (``add_command`` makes one as the other
    commands are made)."""
    p = add_command(
        sub,
        "sweep",
        "run an ablation sweep from a TOML spec: cells, tables with confidence intervals, plots",
        "Runs every cell of a sweep spec (a [base] configuration, a [grid] of values and/or "
        "[[cells]]) through the one runner, resumably, then writes tables/<layout>.md and .csv "
        "(95 % bootstrap intervals, paired tests against the reference cell) and plots/*.png. "
        "The spec leaves out what the options below fill in.",
        EXAMPLE,
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep's folder (a rerun resumes it)")
    p.add_argument(
        "--set",
        dest="sets",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY=VALUE",
        help="override a key of the spec (env=…, observe.radius=3.84, grid.observe.radius=[3.84,7.68])",
    )
    p.add_argument(
        "--dry-run", action="store_true", help="print the cells and what they would send; run nothing"
    )
    p.add_argument("--json", action="store_true", help="with --dry-run: one JSON object")
    p.add_argument(
        "--offline",
        action="store_true",
        help="run only the cells whose policy asks no LLM (the others are listed and left out)",
    )
    p.add_argument(
        "--ray",
        metavar="auto|local|ADDRESS",
        help="run the shards on Ray: auto (a running cluster), local (start one here) or an address",
    )
    p.add_argument("--data-dir", help="the data directory of cells that name none")
    p.add_argument("--llm-base-url", metavar="URL", help="the endpoint of LLM cells that name none")
    p.add_argument("--llm-model", metavar="NAME", help="the model of LLM cells that name none")
    p.add_argument("--llm-api-key-env", metavar="VAR", help="the variable holding the key (its NAME)")
    p.add_argument(
        "--cache", metavar="DIR", help="the LLM response cache every cell shares (default: DIR/llm-cache)"
    )
    p.add_argument(
        "--concurrency",
        type=int,
        metavar="N",
        help="LLM requests in flight across all cells (default: the spec's, else 16)",
    )
    p.set_defaults(run=cmd_sweep)
    return p


def estimate(cells: list[Cell]) -> list[dict[str, Any]]:
    """What each cell is expected to send, from real rendered first prompts (nothing is sent)."""
    rows = []
    for cell in cells:
        row: dict[str, Any] = {
            "cell": cell.name,
            "dir": cell.dirname,
            "episodes": len(cell.instr_ids),
            "decisions": None,
            "requests": 0,
            "prompt_tokens": 0,
            "cost_usd": 0.0,
        }
        if cell.llm is not None and cell.policy not in llm_policy_names():
            # A module:Class plugin's prompts are its own: nothing to render them from.
            row.update(requests=None, prompt_tokens=None, cost_usd=None)
        elif cell.llm is not None:
            world, _ = WORLDS.get(cell.env, cell.split, cell.data_dir, cell.max_steps)
            client = make_client(cell, None, 1, preview=True)
            e = _core.estimate_run(
                world, cell.policy, cell.instr_ids, client, cell.template_dir, cell.observation
            )
            row.update(
                decisions=e["decisions"],
                requests=e["requests"],
                prompt_tokens=e["prompt_tokens"],
                completion_tokens=e["completion_tokens"],
                visual_tokens_per_request=e["visual_tokens_per_request"],
                cost_usd=e["cost_usd"],
            )
        rows.append(row)
    return rows


def totals(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The sums over cells; a sum any of whose parts is unknown is None."""

    def total(key: str):
        values = [r.get(key) for r in rows]
        return None if any(v is None for v in values) else sum(values)

    return {k: total(k) for k in ("episodes", "requests", "prompt_tokens", "cost_usd")}


def format_estimate(rows: list[dict[str, Any]]) -> str:
    """The dry run's table."""
    shown = lambda v, f="{:,}": "?" if v is None else f.format(v)  # noqa: E731
    lines = [f"{'cell':<40} {'episodes':>8} {'decisions':>9} {'requests':>8} {'prompt tok':>11} {'cost':>9}"]
    for r in rows:
        lines.append(
            f"{r['cell'][:40]:<40} {r['episodes']:>8} {shown(r['decisions']):>9} {shown(r['requests']):>8} "
            f"{shown(r['prompt_tokens']):>11} {shown(r['cost_usd'], '${:.2f}'):>9}"
        )
    t = totals(rows)
    lines.append(
        f"{'total':<40} {t['episodes']:>8} {'':>9} {shown(t['requests']):>8} "
        f"{shown(t['prompt_tokens']):>11} {shown(t['cost_usd'], '${:.2f}'):>9}"
    )
    lines.append(
        "decisions: the oracle's on each episode (its moves, then STOP); one request per decision; "
        "prompt tokens from rendered first prompts (text chars/4, images by the tile rule); cost "
        "with completions at the cap ('?': a model with no price)"
    )
    return "\n".join(lines)


def drop_llm_cells(spec) -> None:
    """Leaves out the cells whose policy asks an LLM (``--offline``), saying which; a reference
    left out leaves the tables without differences."""
    asks = set(llm_policy_names())
    dropped = [c.name for c in spec.cells if c.config.get("policy") in asks]
    spec.cells = [c for c in spec.cells if c.config.get("policy") not in asks]
    if not spec.cells:
        raise SpecError(f"{spec.path}: --offline leaves no cell: every cell's policy asks an LLM")
    if dropped:
        print(f"sweep: --offline: {len(dropped)} LLM cells left out: {', '.join(dropped)}", file=sys.stderr)
    if spec.settings.get("reference") in dropped:
        print("sweep: --offline: the reference cell is left out: no differences", file=sys.stderr)
        spec.settings.pop("reference")


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.concurrency is not None and args.concurrency < 1:
        raise SpecError(f"--concurrency {args.concurrency}: at least 1 request must be in flight")
    spec = read_spec(args.spec, args.sets)
    if args.offline:
        drop_llm_cells(spec)
    concurrency = args.concurrency or spec.settings.get("concurrency") or 16
    options = Options(
        llm_base_url=args.llm_base_url,
        llm_model=args.llm_model,
        llm_api_key_env=args.llm_api_key_env,
        data_dir=args.data_dir,
    )
    cells = resolve(spec, options)
    if args.dry_run:
        rows = estimate(cells)
        if args.json:
            print(json.dumps({"cells": rows, "totals": totals(rows)}))
        else:
            print(format_estimate(rows))
        return 0
    out = Path(args.out)
    # The LLM replies are kept in the sweep's folder unless --cache names a shared one: a rerun
    # or a resumed cell pays nothing for a request already answered.
    cache = args.cache or str(sweep_cache(out))
    # Every endpoint answers, takes its key and serves its model before a folder is made.
    clients = make_clients(cells, cache, concurrency)
    cores = os.cpu_count() or 1
    shards = plan_shards(cells, out, spec.settings.get("shard_episodes"), cores, ray=bool(args.ray))
    write_plan(spec, cells, shards, out)
    n = sum(len(c.instr_ids) for c in cells)
    where = f"Ray ({args.ray})" if args.ray else f"{cores} cores"
    print(
        f"sweep: {len(cells)} cells, {n} episodes, {len(shards)} shards on {where} -> {out}", file=sys.stderr
    )
    with interruptible():
        if args.ray:
            from .ray_backend import run_ray

            run_ray(shards, args.ray, cache, concurrency)
        else:
            run_local(shards, clients, cache, concurrency, cores)
    results = gather(cells, shards)
    written = write_outputs(spec, cells, results, out)
    write_json(out / "sweep.json", sweep_record(spec, cells, shards, out, "done"))
    print(written["md"].read_text(encoding="utf-8"))
    print("wrote " + ", ".join(str(p) for p in written.values()), file=sys.stderr)
    return 0

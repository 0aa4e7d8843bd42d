"""Benchmark: how well a sweep uses the machine, against references measured in the same run.

- ``cpu``: a sweep of CPU-bound cells (offline policies, graph and continuous ids). The
  reference is each cell run alone, ``spatialnav rollout --concurrency 1`` in a fresh process
  with the same number of episodes, one after another: the sweep's wall time over (the sum of those / the
  cores) is the ratio; the aim is at most 1.2 (both cores busy, little lost to start-up).
- ``llm``: a sweep of two LLM cells against a loopback server that answers after
  ``--latency`` seconds and never says STOP, under one bound of ``--concurrency`` requests in
  flight. The reference is the ideal schedule of the same episodes' requests on that many
  workers (as ``bench llm`` computes it); the aim is at most 1.3.
- ``ray`` (with the ``ray`` extra): the CPU sweep on a local Ray cluster; its cost over the
  local sweep is Ray's start-up.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from spatialnav.bench.llm import ideal_schedule, never_stop
from spatialnav.testing.openai_server import OpenAIServer

#: The CPU-bound cells: (env, policy, episodes).
CPU_CELLS = (
    ("SpatialNav/Synthetic-R2R-v0", "grounding", 300),
    ("SpatialNav/Synthetic-REVERIE-v0", "grounding", 180),
    ("SpatialNav/Synthetic-R2R-v0", "random", 300),
    ("SpatialNav/Synthetic-R2R-CE-v0", "forward", 300),
    ("SpatialNav/Synthetic-R2R-CE-Waypoint-v0", "grounding", 300),
    ("SpatialNav/Synthetic-RxR-CE-v0", "random", 45),
)


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "spatialnav.cli", *args]


def timed(argv: list[str]) -> float:
    start = time.monotonic()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.monotonic() - start


def cpu_spec(folder: Path) -> Path:
    cells = "".join(
        f'\n[[cells]]\nname = "{policy} {env.split("/")[1]}"\nenv = "{env}"\npolicy = "{policy}"\n'
        f"sample = {{ n = {n} }}\n"
        for env, policy, n in CPU_CELLS
    )
    path = folder / "cpu.toml"
    path.write_text('layout = "cells"\n' + cells)
    return path


def bench_cpu(folder: Path, ray: bool) -> dict:
    cores = os.cpu_count() or 1
    alone = []
    for k, (env, policy, n) in enumerate(CPU_CELLS):
        out = folder / f"alone{k}"
        # One episode at a time: the sweep gives each core a shard, so a cell alone on one core
        # is the reference (rollout's default of 2 in flight would count the cores twice).
        argv = command("rollout", "--env", env, "--policy", policy, "--episodes", str(n), "--out", str(out))
        alone.append(timed([*argv, "--concurrency", "1"]))
    spec = cpu_spec(folder)
    wall = timed(command("sweep", str(spec), "--out", str(folder / "sweep")))
    row = {
        "cells": len(CPU_CELLS),
        "cores": cores,
        "alone_sum_s": round(sum(alone), 2),
        "ideal_s": round(sum(alone) / cores, 2),
        "sweep_s": round(wall, 2),
        "ratio": round(wall / (sum(alone) / cores), 3),
    }
    if ray:
        row["ray_s"] = round(
            timed(command("sweep", str(spec), "--out", str(folder / "ray"), "--ray", "local")), 2
        )
        row["ray_startup_s"] = round(row["ray_s"] - wall, 2)
    return row


def bench_llm(folder: Path, episodes: int, steps: int, concurrency: int, latency: float) -> dict:
    spec = folder / "llm.toml"
    spec.write_text(
        textwrap.dedent(
            f"""
            [base]
            env = "SpatialNav/Synthetic-R2R-v0"
            max_steps = {steps}
            sample = {{ n = {episodes} }}
            [grid]
            policy = ["navgpt", "spatialnav"]
            """
        )
    )
    from spatialnav.cli import main

    with OpenAIServer(latency_s=latency, reply=never_stop) as server:
        args = [
            "--llm-base-url",
            server.base_url,
            "--llm-model",
            "loopback-model",
            "--concurrency",
            str(concurrency),
        ]
        started = time.monotonic()
        # The tables are not what this measures.
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            main(["sweep", str(spec), "--out", str(folder / "llm"), *args])
        elapsed = time.monotonic() - started
        requests = [r for r in server.requests if r.get("index") is not None]
    service = [r["t_end"] - r["t_start"] for r in requests]
    mean = sum(service) / max(len(service), 1)
    chains = []
    for episodes_file in (folder / "llm").glob("cells/*/shards/*/episodes.jsonl"):
        for line in episodes_file.read_text().splitlines():
            chains.append([mean] * len(json.loads(line)["steps"]))
    wall = max(r["t_end"] for r in requests) - min(r["t_start"] for r in requests)
    ideal = ideal_schedule(chains, concurrency)
    return {
        "requests": len(requests),
        "concurrency": concurrency,
        "latency_s": latency,
        "ideal_s": round(ideal, 3),
        "wall_s": round(wall, 3),
        "sweep_s": round(elapsed, 3),
        "ratio": round(wall / ideal, 3),
    }


def main(argv=None) -> int:
    from spatialnav.cli import positive_float, positive_int

    p = argparse.ArgumentParser(prog="spatialnav bench sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=positive_int, default=12, help="episodes per LLM cell (default 12)")
    p.add_argument("--steps", type=positive_int, default=8, help="decisions per LLM episode (default 8)")
    p.add_argument("--concurrency", type=positive_int, default=8)
    p.add_argument("--latency", type=positive_float, default=0.2, help="the server's seconds per reply")
    p.add_argument("--no-ray", action="store_true", help="skip the Ray row even when Ray is installed")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    try:
        import ray  # noqa: F401

        has_ray = not args.no_ray
    except ImportError:
        has_ray = False
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cpu = bench_cpu(folder, has_ray)
        llm = bench_llm(folder, args.episodes, args.steps, args.concurrency, args.latency)
    if args.json:
        print(json.dumps({"cpu": cpu, "llm": llm}))
        return 0
    print(f"CPU-bound sweep: {cpu['cells']} cells on {cpu['cores']} cores, against each cell's rollout alone")
    for key in ("alone_sum_s", "ideal_s", "sweep_s", "ratio", "ray_s", "ray_startup_s"):
        if key in cpu:
            print(f"  {key:<16}{cpu[key]:>10}")
    print(
        f"LLM-bound sweep: 2 cells, {llm['requests']} requests, {llm['concurrency']} in flight, "
        f"latency {llm['latency_s']} s, against the ideal schedule"
    )
    for key in ("ideal_s", "wall_s", "ratio", "sweep_s"):
        print(f"  {key:<16}{llm[key]:>10}")
    return 0

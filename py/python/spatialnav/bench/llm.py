"""Benchmark: how close an LLM-bound rollout comes to the endpoint's own latency.

The SpatialNav policy runs on the built-in houses against a loopback OpenAI-compatible server
(:mod:`spatialnav.testing.openai_server`) that answers every request after ``--latency``
seconds, from the step's ``action`` enum, never with STOP, so that every episode takes
``--steps`` decisions: ``--episodes × --steps`` decisions (200 by default) at ``--concurrency``
episodes in flight. Every request carries the spatial map and the compass image, so the
observations are built, encoded and sent as in a real run.

- ``wall_s``: from the server's first request to its last reply;
- ``ideal_s``, the reference: the same requests scheduled on ``--concurrency`` workers with
  nothing but the server's latency, each episode's requests one after another (episodes taken
  in order by the first free worker), computed from the server's own log of each request's time;
- ``ratio``: ``wall_s / ideal_s`` (1.0 = no overhead at all). The aim is at most 1.3.
"""

from __future__ import annotations

import argparse
import heapq
import json
import tempfile
import time

from spatialnav import _core
from spatialnav.testing.openai_server import OpenAIServer, message_hash


def never_stop(body: dict) -> str:
    """The default deterministic reply, with STOP taken out of the enum when there is a
    candidate."""
    schema = body["response_format"].get("json_schema", {}).get("schema") or body["response_format"]["schema"]
    actions = [a for a in schema["properties"]["action"]["enum"] if a != "STOP"] or ["STOP"]
    action = actions[message_hash(body["messages"]) % len(actions)]
    return json.dumps({"thought": "loopback reply", "action": action})


def ideal_schedule(chains: list[list[float]], workers: int) -> float:
    """The makespan of episodes (each a chain of request times) taken in order by the first
    free of ``workers``."""
    free = [0.0] * workers
    heapq.heapify(free)
    end = 0.0
    for chain in chains:
        start = heapq.heappop(free)
        finish = start + sum(chain)
        end = max(end, finish)
        heapq.heappush(free, finish)
    return end


def run(episodes: int, steps: int, concurrency: int, latency: float) -> dict:
    world = _core.World.builtin("r2r", steps)
    with OpenAIServer(latency_s=latency, reply=never_stop) as server, tempfile.TemporaryDirectory() as out:
        client = _core.LlmClient(model="loopback-model", base_url=server.base_url, max_in_flight=concurrency)
        started = time.monotonic()
        result = _core.rollout(world, "spatialnav", out, episodes, 0, concurrency, client)
        elapsed = time.monotonic() - started
        requests = server.chat_requests
        with open(f"{out}/episodes.jsonl") as f:
            records = [json.loads(line) for line in f]
    # Each episode is a chain of its decisions, each taking the server's mean service time.
    service = [r["t_end"] - r["t_start"] for r in requests]
    mean_service = sum(service) / max(len(service), 1)
    chains = [[mean_service] * len(rec["steps"]) for rec in records]
    wall = max(r["t_end"] for r in requests) - min(r["t_start"] for r in requests)
    ideal = ideal_schedule(chains, concurrency)
    return {
        "decisions": result["decisions"],
        "requests": len(requests),
        "concurrency": concurrency,
        "latency_s": latency,
        "mean_service_s": round(mean_service, 4),
        "ideal_s": round(ideal, 3),
        "ideal_independent_s": round(sum(service) / concurrency, 3),
        "wall_s": round(wall, 3),
        "rollout_s": round(elapsed, 3),
        "ratio": round(wall / ideal, 3),
    }


def main(argv=None) -> int:
    from spatialnav.cli import positive_float, positive_int

    p = argparse.ArgumentParser(prog="spatialnav bench llm", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=positive_int, default=20)
    p.add_argument("--steps", type=positive_int, default=10, help="decisions per episode (default 10)")
    p.add_argument("--concurrency", type=positive_int, default=16)
    p.add_argument("--latency", type=positive_float, default=0.5, help="the server's seconds per reply")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    out = run(args.episodes, args.steps, args.concurrency, args.latency)
    if args.json:
        print(json.dumps(out))
        return 0
    print(
        f"LLM rollout: {out['decisions']} decisions at concurrency {out['concurrency']}, "
        f"server latency {out['latency_s']} s"
    )
    print(f"{'measure':<22}{'value':>10}")
    for key in ("ideal_s", "wall_s", "ratio", "ideal_independent_s", "rollout_s", "requests"):
        print(f"{key:<22}{out[key]:>10}")
    return 0

"""Benchmark: the continuous simulator on one core, with its reference timed in the same run.

- ``steps_per_s``: low-level steps per second without images (VLN-CE's random mix of
  MOVE_FORWARD, TURN_LEFT, TURN_RIGHT); the aim is 20,000 or more;
- ``naive_steps_per_s``: the same actions from the same starts through the naive reference
  (the controller's default settings and a fresh physics world and query pipeline per
  forward move);
- ``fast_path_share``: the share of forward moves that took the open-floor fast path;
- ``compass_steps_per_s``: with the compass image rendered at the agent's exact pose (aim 100);
- ``reset_s``: an episode reset, the goal's distance field included;
- ``waypoints_ms``: the waypoint predictor.

The best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json

from spatialnav import _core

ROWS = [
    ("steps_per_s", "low-level steps/s, no images (aim 20,000)", "{:,.0f}"),
    ("naive_steps_per_s", "naive reference, steps/s", "{:,.0f}"),
    ("fast_path_share", "forward moves on the open-floor fast path", "{:.1%}"),
    ("compass_steps_per_s", "steps/s with the compass image (aim 100)", "{:,.1f}"),
    ("reset_s", "episode reset, distance field included (s)", "{:.4f}"),
    ("waypoints_ms", "waypoint predictor (ms)", "{:.2f}"),
    ("scene_s", "scene build: collision world and grid (s)", "{:.3f}"),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="spatialnav bench continuous", description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    runs = [_core.bench_continuous(seed=1, steps=args.steps) for _ in range(max(1, args.repeat))]
    best = max(runs, key=lambda r: r["steps_per_s"])
    best["ratio_to_naive"] = best["steps_per_s"] / best["naive_steps_per_s"]
    if args.json:
        print(json.dumps(best))
        return 0
    print("| measure | value |\n|---|---:|")
    for key, label, fmt in ROWS:
        print(f"| {label} | {fmt.format(best[key])} |")
    print(f"| ours over the naive reference | {best['ratio_to_naive']:.2f}× |")
    return 0

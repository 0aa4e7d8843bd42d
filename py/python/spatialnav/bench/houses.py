"""Benchmark: the time to make one procedural house on one core.

A 3-floor, 12-room house with its mesh, navigation graph, per-viewpoint object sightings, a
1M-point pre-exploration cloud and 30 episodes with instructions; the best of ``--repeat``
runs (a fresh seed each run). There is no outside reference implementation to run beside it:
the aim is the issue's 2 s.
"""

from __future__ import annotations

import argparse
import json

from spatialnav import _core

STAGES = [
    ("generate_s", "floor plan, furniture, mesh, graph"),
    ("visibility_s", "objects seen from each viewpoint"),
    ("point_cloud_s", "pre-exploration point cloud"),
    ("episodes_s", "episodes and instructions"),
    ("house_s", "whole house"),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="spatialnav bench houses", description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    runs = [
        _core.bench_house(seed=seed, floors=3, rooms=12, points=args.points, episodes=args.episodes)
        for seed in range(max(1, args.repeat))
    ]
    best = min(runs, key=lambda r: r["house_s"])
    if args.json:
        print(json.dumps({**best, "runs": [r["house_s"] for r in runs]}))
        return 0
    print(
        f"one house, 1 thread: 3 floors, 12 rooms, {best['triangles']} triangles, "
        f"{best['viewpoints']} viewpoints, {best['points']:,} points, {best['episodes']} episodes"
    )
    print(f"{'stage':<40}{'seconds':>10}")
    for key, label in STAGES:
        print(f"{label:<40}{best[key]:>10.3f}")
    totals = ", ".join(f"{r['house_s']:.3f}" for r in runs)
    print(f"all runs (house_s): {totals}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

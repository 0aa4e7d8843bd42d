"""Benchmark: building the spatial scene graph of a 1M-point cloud on one core.

A 3-floor, 12-room procedural house explored with 1M points (2 cm noise, 10 % wrong labels);
the best of ``--repeat`` builds. The room-type model is trained before the clock starts. There
is no outside reference implementation to run beside it (HOV-SG needs a GPU and its own
environment): the aim is the issue's 1 s. Query times are means over 10 000 queries.
"""

from __future__ import annotations

import argparse
import json

from spatialnav import _core

STAGES = [
    ("fuse_s", "voxel fusion (5 cm, majority label)"),
    ("floors_s", "floors (height histogram, DBSCAN)"),
    ("objects_s", "objects (label clusters, boxes)"),
    ("rooms_s", "rooms (watershed, open-plan split)"),
    ("types_s", "room types, containment, doors"),
    ("ssg_build_s", "whole build"),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="spatialnav bench ssg", description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    r = _core.bench_ssg(seed=args.seed, floors=3, rooms=12, points=args.points, repeats=args.repeat)
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"one scene graph, 1 thread: {r['points']:,} points -> {r['floors']} floors, "
        f"{r['rooms']} rooms, {r['objects']} objects (best of {args.repeat})"
    )
    print(f"{'stage':<40}{'seconds':>10}")
    for key, label in STAGES:
        print(f"{label:<40}{r[key]:>10.3f}")
    print(f"{'locate(point)':<40}{r['locate_us']:>8.2f} us")
    print(f"{'objects_within(point, 3 m)':<40}{r['objects_within_us']:>8.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: the observation images, Rust against matplotlib as the SpatialNav paper draws them.

Rust (``_core.bench_observations``, means over ``--repeat`` runs):

- ``map_ms``: one 1024 px agent-centric spatial map, 1 thread;
- ``compass_ms``: 8 colour views of 256×256 rendered on a house mesh subdivided to at least 50k
  triangles, a real scan's size (``triangles``), plus the 3×3 composition at 768 px, 1 thread
  (``compose_ms`` is the composition alone);
- ``full_obs_steps_per_s``: env steps per second with map, compass and remote objects on
  ``threads`` threads, over ``--steps`` steps.

The reference, measured in the same run, is the paper's way (matplotlib, Agg backend, figure saved
to an in-memory PNG and read back, as the paper saves and reloads its images):

- ``matplotlib_compass_ms``: only the composition of a 3×3 compass image from 8 ready 256×256 RGB
  views (one labelled tile each, a centre tile with Front/Rear/Left/Right arrows around "me").
  The views are given, so this is a lower bound on the paper's compass cost, compared with the
  Rust figure that also renders the views;
- ``matplotlib_map_ms``: a top-down map of ~100k points (outlines and interiors of 10 rooms),
  room labels, the agent as a red dot with a heading arrow, 6 cyan candidates joined to it by
  dashed lines, at 1024×1024 px (0.015 m/px).

matplotlib is not a dependency of the package: ``pip install matplotlib`` to run this benchmark.
"""

from __future__ import annotations

import argparse
import io
import json
import time

import numpy as np

from spatialnav import _core

#: The compass grid, row by row; ``None`` is the centre tile.
GRID = [
    ["front-left", "front", "front-right"],
    ["left", None, "right"],
    ["rear-left", "rear", "rear-right"],
]
MAP_PX = 1024
MAP_RES = 0.015  # m per pixel
MAP_POINTS = 100_000
ROOMS = 10
CANDIDATES = 6
ROOM_TYPES = [
    "living room",
    "kitchen",
    "bedroom",
    "bathroom",
    "hallway",
    "office",
    "dining room",
    "closet",
    "laundry",
    "toilet",
]


def _pyplot():
    """matplotlib's pyplot on the Agg backend, or a clear error when matplotlib is missing."""
    try:
        import matplotlib
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise SystemExit(
            "spatialnav bench observations needs matplotlib for its reference: "
            "pip install 'spatialnav[bench]'"
        ) from err
    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    return matplotlib, plt, mpimg


def _save_and_reload(plt, mpimg, fig) -> np.ndarray:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    buf.seek(0)
    return mpimg.imread(buf, format="png")


def matplotlib_compass(plt, mpimg, views: dict[str, np.ndarray]) -> np.ndarray:
    """The paper's compass image: 8 labelled views around a centre compass, saved and reloaded."""
    fig = plt.figure(figsize=(8, 8), dpi=128)
    for r, row in enumerate(GRID):
        for c, name in enumerate(row):
            ax = fig.add_subplot(3, 3, r * 3 + c + 1)
            ax.axis("off")
            if name is None:
                ax.set_xlim(-1, 1)
                ax.set_ylim(-1, 1)
                ax.set_aspect("equal")
                ax.text(0, 0, "me", ha="center", va="center", fontsize=14, weight="bold")
                for dx, dy, label in ((0, 1, "Front"), (0, -1, "Rear"), (-1, 0, "Left"), (1, 0, "Right")):
                    ax.arrow(0.2 * dx, 0.2 * dy, 0.45 * dx, 0.45 * dy, head_width=0.08, color="k")
                    ax.text(0.85 * dx, 0.85 * dy, label, ha="center", va="center", fontsize=11)
                ax.set_title("compass")
            else:
                ax.imshow(views[name])
                ax.set_title(name)
    return _save_and_reload(plt, mpimg, fig)


def synthetic_layout(rng: np.random.Generator):
    """~100k 2-D points on the outlines and in the interiors of 10 rooms, and the room centres."""
    extent = MAP_PX * MAP_RES  # 15.36 m
    cols = 5
    w, h = extent / cols, extent / 2
    rooms = [(c * w, r * h, w, h) for r in range(2) for c in range(cols)]
    per_room = MAP_POINTS // len(rooms)
    chunks = []
    for x0, y0, rw, rh in rooms:
        n_wall = per_room // 2
        t = rng.random(n_wall)
        side = rng.integers(0, 4, n_wall)
        px = np.where(side < 2, x0 + t * rw, np.where(side == 2, x0, x0 + rw))
        py = np.where(side >= 2, y0 + t * rh, np.where(side == 0, y0, y0 + rh))
        chunks.append(np.stack([px, py], 1))
        n_in = per_room - n_wall
        chunks.append(np.stack([x0 + rng.random(n_in) * rw, y0 + rng.random(n_in) * rh], 1))
    points = np.concatenate(chunks) - extent / 2
    centres = np.array([(x0 + rw / 2, y0 + rh / 2) for x0, y0, rw, rh in rooms]) - extent / 2
    return points, centres


def matplotlib_map(plt, mpimg, points, centres, rng: np.random.Generator) -> np.ndarray:
    """The paper's top-down map: points, room labels, agent and candidates, saved and reloaded."""
    half = MAP_PX * MAP_RES / 2
    fig = plt.figure(figsize=(8, 8), dpi=128)  # 1024×1024 px, 0.015 m/px over 15.36 m
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.scatter(points[:, 0], points[:, 1], s=0.2, c="0.5", marker=".", linewidths=0)
    for (cx, cy), label in zip(centres, ROOM_TYPES, strict=True):
        ax.text(cx, cy, label, ha="center", va="center", fontsize=9, color="blue")
    agent = np.array([0.3, -0.2])
    heading = 0.7
    ax.scatter([agent[0]], [agent[1]], s=60, c="red", zorder=5)
    ax.arrow(
        agent[0],
        agent[1],
        0.8 * np.cos(heading),
        0.8 * np.sin(heading),
        head_width=0.2,
        color="red",
        zorder=5,
    )
    angles = rng.random(CANDIDATES) * 2 * np.pi
    dists = 1.0 + 2.0 * rng.random(CANDIDATES)
    for i, (a, d) in enumerate(zip(angles, dists, strict=True)):
        x, y = agent[0] + d * np.cos(a), agent[1] + d * np.sin(a)
        ax.plot([agent[0], x], [agent[1], y], linestyle="--", color="cyan", linewidth=1)
        ax.scatter([x], [y], s=40, c="cyan", zorder=5)
        ax.text(x, y + 0.15, str(i), ha="center", fontsize=8)
    return _save_and_reload(plt, mpimg, fig)


def _mean_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000.0 * sum(times) / len(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="spatialnav bench observations",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    repeat = max(1, args.repeat)
    matplotlib, plt, mpimg = _pyplot()

    r = _core.bench_observations(
        seed=args.seed, min_triangles=50_000, repeats=repeat, steps=max(1, args.steps), threads=args.threads
    )

    rng = np.random.default_rng(args.seed)
    views = {
        name: rng.integers(0, 256, (256, 256, 3), dtype=np.uint8) for row in GRID for name in row if name
    }
    points, centres = synthetic_layout(rng)
    # One untimed warm-up each (font cache, first figure).
    compass_img = matplotlib_compass(plt, mpimg, views)
    map_img = matplotlib_map(plt, mpimg, points, centres, rng)
    mpl_compass = _mean_ms(lambda: matplotlib_compass(plt, mpimg, views), repeat)
    mpl_map = _mean_ms(lambda: matplotlib_map(plt, mpimg, points, centres, rng), repeat)

    result = {
        **r,
        "matplotlib_compass_ms": mpl_compass,
        "matplotlib_map_ms": mpl_map,
        "speedup_compass": mpl_compass / r["compass_ms"],
        "speedup_map": mpl_map / r["map_ms"],
        "matplotlib_compass_px": list(compass_img.shape[:2]),
        "matplotlib_map_px": list(map_img.shape[:2]),
        "map_points": int(len(points)),
        "repeat": repeat,
        "matplotlib": matplotlib.__version__,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"observations: means of {repeat} runs, Rust on 1 thread ({r['triangles']:,}-triangle mesh) "
        f"vs matplotlib {matplotlib.__version__} (Agg, PNG saved and reloaded)"
    )
    print(f"{'measurement':<44}{'Rust ms':>10}{'mpl ms':>10}{'speed-up':>10}")
    print(
        f"{'compass image (Rust: 8 renders + compose)':<44}{r['compass_ms']:>10.2f}"
        f"{mpl_compass:>10.2f}{result['speedup_compass']:>9.1f}x"
    )
    print(f"{'  of which compass composition (Rust)':<44}{r['compose_ms']:>10.2f}")
    map_label = f"map 1024 px (mpl: {len(points):,} points)"
    print(f"{map_label:<44}{r['map_ms']:>10.2f}{mpl_map:>10.2f}{result['speedup_map']:>9.1f}x")
    print(
        f"env steps/s with map + compass + remote objects, {r['threads']} threads, "
        f"{r['steps']} steps: {r['full_obs_steps_per_s']:.1f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

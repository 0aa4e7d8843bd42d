"""Benchmark: the continuous simulator on one core, with its reference timed in the same run.

- ``steps_per_s``: low-level steps per second without images (VLN-CE's random mix of
  MOVE_FORWARD, TURN_LEFT, TURN_RIGHT); the aim is 20,000 or more;
- ``naive_steps_per_s``: the same actions from the same starts through the naive reference
  (the controller's default settings and a fresh physics world and query pipeline per
  forward move);
- ``fast_path_share``: the share of forward moves that took the open-floor fast path;
- ``compass_steps_per_s``: with the compass image rendered at the agent's exact pose (aim 100);
- ``reset_s``: an episode reset, the goal's distance field included;
- ``waypoints_ms``: the waypoint predictor;
- ``vec_steps_per_s`` (1 and 2 threads): sub-env steps per second of ``gym.make_vec`` over 8
  sub-envs stepped in Rust, against ``sync_steps_per_s``, Gymnasium's own loop over the same
  8 single envs, timed in the same run.

The best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import spatialnav  # noqa: F401 - registers the ids
from spatialnav import _core

ROWS = [
    ("steps_per_s", "low-level steps/s, no images (aim 20,000)", "{:,.0f}"),
    ("naive_steps_per_s", "naive reference, steps/s", "{:,.0f}"),
    ("fast_path_share", "forward moves on the open-floor fast path", "{:.1%}"),
    ("compass_steps_per_s", "steps/s with the compass image (aim 100)", "{:,.1f}"),
    ("reset_s", "episode reset, distance field included (s)", "{:.4f}"),
    ("waypoints_ms", "waypoint predictor (ms)", "{:.2f}"),
    ("scene_s", "scene build: collision world and grid (s)", "{:.3f}"),
    ("vec_steps_per_s_1", "make_vec, 8 sub-envs in Rust, 1 thread: sub-env steps/s", "{:,.0f}"),
    ("vec_steps_per_s_2", "make_vec, 8 sub-envs in Rust, 2 threads: sub-env steps/s", "{:,.0f}"),
    ("sync_steps_per_s", "reference: Gymnasium's sync loop over 8 envs, steps/s", "{:,.0f}"),
]

#: The vector env's batch and walk.
VEC_ENVS, VEC_STEPS = 8, 400


def time_vector_envs() -> dict[str, float]:
    """Sub-env steps per second of the Rust vector env (1 and 2 threads) and of Gymnasium's
    sync vector env over the same random actions."""
    env_id = "SpatialNav/Synthetic-R2R-CE-v0"
    actions = np.random.default_rng(0).integers(1, 4, size=(VEC_STEPS, VEC_ENVS))
    out = {}
    runs = [("vec_steps_per_s_1", {"vectorization_mode": "vector_entry_point", "threads": 1})]
    runs.append(("vec_steps_per_s_2", {"vectorization_mode": "vector_entry_point", "threads": 2}))
    runs.append(("sync_steps_per_s", {"vectorization_mode": "sync"}))
    for key, kwargs in runs:
        vec = gym.make_vec(env_id, num_envs=VEC_ENVS, **kwargs)
        vec.reset(seed=0)
        start = time.perf_counter()
        for a in actions:
            vec.step(a)
        out[key] = VEC_STEPS * VEC_ENVS / (time.perf_counter() - start)
        vec.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="spatialnav bench continuous", description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    runs = [_core.bench_continuous(seed=1, steps=args.steps) for _ in range(max(1, args.repeat))]
    best = max(runs, key=lambda r: r["steps_per_s"])
    best["ratio_to_naive"] = best["steps_per_s"] / best["naive_steps_per_s"]
    best.update(time_vector_envs())
    if args.json:
        print(json.dumps(best))
        return 0
    print("| measure | value |\n|---|---:|")
    for key, label, fmt in ROWS:
        print(f"| {label} | {fmt.format(best[key])} |")
    print(f"| ours over the naive reference | {best['ratio_to_naive']:.2f}× |")
    vec_ratio = best["vec_steps_per_s_2"] / best["sync_steps_per_s"]
    print(f"| make_vec (2 threads) over the sync loop | {vec_ratio:.2f}× |")
    return 0

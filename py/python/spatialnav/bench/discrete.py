"""``spatialnav bench discrete``: graph-only agent-steps per second on R2R val_unseen.

Measured in one run, each for ``--seconds`` of wall time after a short warm-up:

- the Gymnasium single env (``DiscreteNavEnv``) stepped from Python with random valid moves;
- the raw ``_core.VecEnv`` with 64 sub-envs on 1 and 2 threads, actions drawn with numpy from
  ``candidate_count``, reading ``arrays()`` every step;
- the Gymnasium ``DiscreteNavVectorEnv`` (64 sub-envs, 2 threads);
- the Rust-side loop (``_core.bench_vec_steps``) when the extension has it;
- the reference: a plain Python loop over networkx graphs (:mod:`.networkx_reference`).

An agent-step is one move of one agent. The random policy never calls STOP, so every episode
runs its 15 moves and is then replaced; the vectorised envs' autoreset steps (Gymnasium's
``NEXT_STEP`` mode: the step after an episode ends only starts the next one) are not counted.

It also times, each in a fresh interpreter, loading every scan's graph with all-pairs shortest
paths plus the R2R train episodes, with the peak resident memory of that interpreter.
"""

from __future__ import annotations

import argparse
import json as _json
import math
import os
import platform
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

NUM_ENVS = 64
THREADS = 2
WARMUP_S = 0.2
SPLIT = "val_unseen"
#: How long the networkx load measurement may take before it is abandoned.
NETWORKX_LOAD_TIMEOUT_S = 120.0

#: Speed keys always reported (``rust_*`` only when the extension has ``bench_vec_steps``).
SPEED_KEYS = (
    "python_single_steps_per_s",
    "python_vec64_1thread_steps_per_s",
    "python_vec64_steps_per_s",
    "python_gym_vec64_steps_per_s",
    "networkx_steps_per_s",
)
RUST_KEYS = ("rust_single_steps_per_s", "rust_vec64_1thread_steps_per_s", "rust_vec64_steps_per_s")


def _timed(step_chunk, seconds: float) -> float:
    """Calls ``step_chunk()`` (which returns the agent-steps it made) for a warm-up, then for
    ``seconds`` of wall time; returns agent-steps per second of the measured part."""
    rate = 0.0
    for duration in (min(WARMUP_S, seconds), seconds):
        steps = 0
        start = time.perf_counter()
        end = start + duration
        while True:
            steps += step_chunk()
            now = time.perf_counter()
            if now >= end:
                break
        rate = steps / (now - start)
    return rate


def bench_python_single(world, seconds: float, seed: int = 0) -> float:
    """The Gymnasium single env from Python, random moves among ``1..count``."""
    from spatialnav.discrete_env import DiscreteNavEnv

    env = DiscreteNavEnv(world=world)
    rng = random.Random(seed)
    obs, _ = env.reset(seed=seed)
    state = {"obs": obs}

    def chunk(n: int = 64) -> int:
        obs = state["obs"]
        for _ in range(n):
            count = np.count_nonzero(obs["candidate_mask"])
            action = rng.randrange(count) + 1 if count else 1
            obs, _reward, terminated, truncated, _info = env.step(action)
            if terminated or truncated:
                obs, _ = env.reset()
        state["obs"] = obs
        return n

    return _timed(chunk, seconds)


def bench_python_vec(world, seconds: float, threads: int, num_envs: int = NUM_ENVS, seed: int = 0) -> float:
    """The raw ``_core.VecEnv`` from Python: numpy actions from ``candidate_count``, ``arrays()``
    read after every step."""
    from spatialnav import _core
    from spatialnav.spaces import capacity

    k, m = capacity(world, None, None)
    env = _core.VecEnv(world, num_envs, k, m, threads, True, seed)
    env.reset(seed)
    rng = np.random.default_rng(seed)
    arrays = env.arrays()
    state = {"count": arrays[2], "done": arrays[10] | arrays[11]}

    def chunk(n: int = 16) -> int:
        count, done = state["count"], state["done"]
        moves = 0
        for _ in range(n):
            actions = rng.integers(1, np.maximum(count, 1) + 1)
            env.step(actions)
            arrays = env.arrays()
            moves += num_envs - int(np.count_nonzero(done))
            count, done = arrays[2], arrays[10] | arrays[11]
        state["count"], state["done"] = count, done
        return moves

    return _timed(chunk, seconds)


def bench_gym_vec(world, seconds: float, threads: int, num_envs: int = NUM_ENVS, seed: int = 0) -> float:
    """The Gymnasium ``DiscreteNavVectorEnv``: actions from ``candidate_mask``."""
    from spatialnav.vector_env import DiscreteNavVectorEnv

    env = DiscreteNavVectorEnv(num_envs, world=world, threads=threads, seed=seed)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    state = {"obs": obs, "done": np.zeros(num_envs, dtype=bool)}

    def chunk(n: int = 16) -> int:
        obs, done = state["obs"], state["done"]
        moves = 0
        for _ in range(n):
            count = obs["candidate_mask"].sum(axis=1, dtype=np.int64)
            actions = rng.integers(1, np.maximum(count, 1) + 1)
            obs, _reward, terminated, truncated, _info = env.step(actions)
            moves += num_envs - int(np.count_nonzero(done))
            done = terminated | truncated
        state["obs"], state["done"] = obs, done
        return moves

    return _timed(chunk, seconds)


def bench_rust(world, seconds: float) -> dict[str, float]:
    """The Rust-side loop, when the extension exports ``bench_vec_steps``."""
    from spatialnav import _core

    bench = getattr(_core, "bench_vec_steps", None)
    if bench is None:
        return {}
    out = {}
    for key, (num_envs, threads) in zip(RUST_KEYS, ((1, 1), (NUM_ENVS, 1), (NUM_ENVS, THREADS)), strict=True):
        bench(world, num_envs, threads, min(WARMUP_S, seconds))
        out[key] = float(bench(world, num_envs, threads, seconds))
    return out


def bench_networkx(data_dir: str, seconds: float) -> float:
    from spatialnav.bench.networkx_reference import NetworkxNav, steps_per_second

    return steps_per_second(NetworkxNav(data_dir, SPLIT), seconds, warmup=min(WARMUP_S, seconds))


# --- loading, in fresh interpreters -------------------------------------------------------------

#: The peak resident set size of this process in KiB. Linux carries ``ru_maxrss`` across fork and
#: exec (a child starts with its parent's peak), so a fresh interpreter started from a big
#: benchmark process would report the parent's peak; ``VmHWM`` belongs to the new address space.
_PEAK_KB = """
import resource
def peak_kb():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
"""

_SPATIALNAV_LOAD = (
    _PEAK_KB
    + """
import json, sys, time
from spatialnav import _core
data_dir, split = sys.argv[1], sys.argv[2]
base = peak_kb()
t = time.perf_counter()
world = _core.World("r2r", split, data_dir)
seconds = time.perf_counter() - t
out = {"seconds": seconds, "episodes": len(world), "base_kb": base, "peak_kb": peak_kb()}
if len(sys.argv) > 3 and hasattr(_core, "load_all_graphs"):
    t = time.perf_counter()
    out["graphs"] = _core.load_all_graphs(sys.argv[3])
    out["load_all_graphs_seconds"] = time.perf_counter() - t
print(json.dumps(out))
"""
)

_NETWORKX_LOAD = (
    _PEAK_KB
    + """
import json, sys, time
from spatialnav.bench import networkx_reference as ref
base = peak_kb()
t = time.perf_counter()
loaded = ref.load_everything(sys.argv[1])
seconds = time.perf_counter() - t
out = {"seconds": seconds, "graphs": len(loaded["graphs"]), "base_kb": base, "peak_kb": peak_kb()}
print(json.dumps(out))
"""
)


def _subprocess_json(code: str, args: list[str], timeout: float | None = None) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, timeout=timeout
    )
    return _json.loads(done.stdout.strip().splitlines()[-1])


def _all_scans_data_dir(data_dir: str, tmp: Path) -> tuple[str, int]:
    """A data directory whose R2R split ``bench_all`` is the train split plus one one-viewpoint
    episode on every scan train does not use, so that one ``World`` loads every scan's graph
    (with shortest paths) and the R2R train episodes. Returns the split name and scan count."""
    from spatialnav.bench.networkx_reference import all_scans, connectivity_dir

    src = Path(data_dir)
    conn = connectivity_dir(src)
    (tmp / "mp3d").mkdir()
    (tmp / "mp3d" / "connectivity").symlink_to(conn.resolve(), target_is_directory=True)
    (tmp / "r2r").mkdir()
    train_text = (src / "r2r" / "R2R_train.json").read_text()
    train_scans = {r["scan"] for r in _json.loads(train_text)}
    scans = all_scans(src)
    extra = []
    for n, scan in enumerate(s for s in scans if s not in train_scans):
        with open(conn / f"{scan}_connectivity.json") as f:
            vp = next(item["image_id"] for item in _json.load(f) if item["included"])
        extra.append(
            {
                "distance": 0.0,
                "scan": scan,
                "path_id": 10_000_000 + n,
                "path": [vp],
                "heading": 0.0,
                "instructions": ["benchmark"],
            }
        )
    body = train_text.rstrip()
    assert body.endswith("]")
    if extra:
        body = body[:-1].rstrip() + ", " + ", ".join(_json.dumps(e) for e in extra) + "]"
    (tmp / "r2r" / "R2R_bench_all.json").write_text(body)
    return "bench_all", len(scans)


def measure_loading(data_dir: str) -> tuple[dict[str, float], list[str]]:
    """Load time and peak RSS of all graphs + shortest paths + R2R train, spatialnav and
    networkx, each in a fresh interpreter."""
    out: dict[str, float] = {}
    notes: list[str] = []
    with tempfile.TemporaryDirectory(prefix="spatialnav-bench-") as tmp:
        split, n_scans = _all_scans_data_dir(data_dir, Path(tmp))
        r = _subprocess_json(_SPATIALNAV_LOAD, [tmp, split, data_dir])
    out["load_all_graphs_s"] = r["seconds"]
    out["load_all_graphs_scans"] = n_scans
    out["peak_rss_mb"] = r["peak_kb"] / 1024
    out["baseline_rss_mb"] = r["base_kb"] / 1024
    notes.append(
        f"load_all_graphs_s: one _core.World over R2R train plus a one-viewpoint episode on each scan "
        f"train does not use ({n_scans} scans); peak_rss_mb is that interpreter's peak "
        f"RSS (VmHWM; ru_maxrss off Linux), baseline_rss_mb its peak after importing spatialnav"
    )
    if "load_all_graphs_seconds" in r:
        out["core_load_all_graphs_s"] = r["load_all_graphs_seconds"]
    else:
        notes.append("_core.load_all_graphs is not in this build: core_load_all_graphs_s not measured")
    r = _subprocess_json(_SPATIALNAV_LOAD, [data_dir, "train"])
    out["load_r2r_train_world_s"] = r["seconds"]
    try:
        r = _subprocess_json(_NETWORKX_LOAD, [data_dir], timeout=NETWORKX_LOAD_TIMEOUT_S)
        out["networkx_load_all_graphs_s"] = r["seconds"]
        out["networkx_peak_rss_mb"] = r["peak_kb"] / 1024
    except subprocess.TimeoutExpired:
        notes.append(f"networkx load took over {NETWORKX_LOAD_TIMEOUT_S:.0f} s: skipped")
    return out, notes


# --- the report ---------------------------------------------------------------------------------


def machine_info() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    import spatialnav

    info = {
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "spatialnav": spatialnav.__version__,
    }
    try:
        import networkx

        info["networkx"] = networkx.__version__
    except ImportError:
        pass
    return info


_ROWS = (
    ("rust_single_steps_per_s", "Rust loop, 1 env"),
    ("rust_vec64_1thread_steps_per_s", "Rust loop, 64 envs, 1 thread"),
    ("rust_vec64_steps_per_s", f"Rust loop, 64 envs, {THREADS} threads"),
    ("python_single_steps_per_s", "Python, Gymnasium DiscreteNavEnv"),
    ("python_vec64_1thread_steps_per_s", "Python, _core.VecEnv 64 envs, 1 thread"),
    ("python_vec64_steps_per_s", f"Python, _core.VecEnv 64 envs, {THREADS} threads"),
    ("python_gym_vec64_steps_per_s", f"Python, Gymnasium DiscreteNavVectorEnv 64, {THREADS} threads"),
    ("networkx_steps_per_s", "Python + networkx reference"),
)


def format_table(result: dict) -> str:
    m = result["machine"]
    lines = [
        f"spatialnav {m['spatialnav']} discrete bench: R2R {SPLIT}, graph only, random moves, "
        f"{result['seconds']:g} s per row",
        f"{m['cpu']} ({m['cpu_count']} CPUs), Python {m['python']}, numpy {m['numpy']}, "
        f"networkx {m.get('networkx', '-')}",
        "",
        f"{'agent-steps/s':>14}  {'vs networkx':>11}  what",
    ]
    ref = result.get("networkx_steps_per_s")
    for key, label in _ROWS:
        if key in result:
            ratio = f"{result[key] / ref:10.1f}x" if ref else f"{'-':>11}"
            lines.append(f"{result[key]:14,.0f}  {ratio}  {label}")
    lines += [
        "",
        f"load all {result['load_all_graphs_scans']} graphs + shortest paths + R2R train: "
        f"{result['load_all_graphs_s']:.2f} s, peak RSS {result['peak_rss_mb']:.0f} MB "
        f"(after import {result['baseline_rss_mb']:.0f} MB)",
        f"  R2R train world alone: {result['load_r2r_train_world_s']:.2f} s",
    ]
    if "core_load_all_graphs_s" in result:
        lines.append(f"  _core.load_all_graphs: {result['core_load_all_graphs_s']:.2f} s")
    if "networkx_load_all_graphs_s" in result:
        lines.append(
            f"  networkx (graphs + all-pairs dijkstra paths and lengths + json R2R train): "
            f"{result['networkx_load_all_graphs_s']:.2f} s, peak RSS {result['networkx_peak_rss_mb']:.0f} MB"
        )
    lines.append(
        f"speedup of _core.VecEnv 64 ({THREADS} threads) over networkx: "
        f"{result['speedup_vec64_vs_networkx']:.1f}x"
    )
    lines += [f"note: {n}" for n in result["notes"]]
    return "\n".join(lines)


def run(data_dir: str | None, json: bool = False, seconds: float = 2.0, file=None) -> dict:
    """Runs every measurement, prints a table (or one JSON object) to ``file`` (stdout) and
    returns the results: ``*_steps_per_s`` in agent-steps per second, ``*_s`` in seconds,
    ``*_mb`` in MiB, plus ``machine`` and ``notes``."""
    from spatialnav import _core

    # The reference first: a missing extra is named before anything else is asked for.
    from spatialnav.bench import networkx_reference  # noqa: F401

    data_dir = data_dir or _core.default_data_dir()
    if data_dir is None:
        raise SystemExit("no data directory: pass --data-dir or set SPATIALNAV_DATA")
    data_dir = str(data_dir)
    file = file or sys.stdout
    world = _core.World("r2r", SPLIT, data_dir)
    result: dict = {"seconds": seconds}
    notes: list[str] = []
    result.update(bench_rust(world, seconds))
    if hasattr(_core, "bench_vec_steps"):
        notes.append(
            "vector envs step on the calling thread below "
            "spatialnav_env::discrete::vector::PARALLEL_MIN_ENVS (1024) sub-envs, so the 1- and 2-thread "
            "rows at 64 differ only by noise"
        )
    else:
        notes.append("_core.bench_vec_steps is not in this build: rust_* rows not measured")
    result["python_single_steps_per_s"] = bench_python_single(world, seconds)
    result["python_vec64_1thread_steps_per_s"] = bench_python_vec(world, seconds, threads=1)
    result["python_vec64_steps_per_s"] = bench_python_vec(world, seconds, threads=THREADS)
    result["python_gym_vec64_steps_per_s"] = bench_gym_vec(world, seconds, threads=THREADS)
    result["networkx_steps_per_s"] = bench_networkx(data_dir, seconds)
    result["speedup_vec64_vs_networkx"] = result["python_vec64_steps_per_s"] / result["networkx_steps_per_s"]
    loading, load_notes = measure_loading(data_dir)
    result.update(loading)
    result["notes"] = notes + load_notes
    result["machine"] = machine_info()
    for key, value in result.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise RuntimeError(f"{key} is not finite: {value}")
    if json:
        print(_json.dumps(result, indent=2), file=file)
    else:
        print(format_table(result), file=file)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="spatialnav bench discrete",
        description="Graph-only agent-steps per second on R2R val_unseen, against a networkx reference.",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--data-dir", default=None, help="data directory (default: SPATIALNAV_DATA)")
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement (default 2)")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error("--seconds must be positive")
    run(args.data_dir, json=args.json, seconds=args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The README's table of offline policies: grounding, random, forward and oracle side by side on
a freshly generated procedural dataset (val_unseen, R2R and REVERIE) and on the real R2R and
REVERIE val_unseen splits.

    python examples/baselines_table.py --houses 60 --seed 2026 [--out runs/table]

Every number is read from the metrics.json its rollout wrote, which `spatialnav evaluate` on
the same predictions.json reproduces.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from spatialnav.cli import main

POLICIES = ["grounding", "random", "forward", "oracle"]


def run(env: str, policy: str, out: Path, *extra: str) -> dict:
    """One rollout; its metrics."""
    argv = ["rollout", "--env", env, "--policy", policy, "--out", str(out), "--json", "--split", "val_unseen"]
    assert main([*argv, *extra]) == 0
    return json.loads((out / "metrics.json").read_text())


def percent(x: float) -> str:
    return f"{100 * x:.1f}"


def main_table() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--houses", type=int, default=60)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--data-dir", help="the real data (default: SPATIALNAV_DATA)")
    ap.add_argument("--out", default="runs/table")
    a = ap.parse_args()
    out = Path(a.out)
    houses = out / f"houses-{a.seed}"
    if not (houses / "dataset.json").exists():
        assert main(["generate", "--houses", str(a.houses), "--seed", str(a.seed), "--out", str(houses)]) == 0
    real = ["--data-dir", a.data_dir] if a.data_dir else []
    settings = [
        (f"procedural val_unseen (seed {a.seed})", "R2R", ["--data-dir", str(houses)]),
        (f"procedural val_unseen (seed {a.seed})", "REVERIE", ["--data-dir", str(houses)]),
        ("real val_unseen", "R2R", real),
        ("real val_unseen", "REVERIE", real),
    ]
    print("| split | task | policy | SR | SPL | nDTW | OSR | RGS | episodes |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for name, task, extra in settings:
        for policy in POLICIES:
            m = run(f"SpatialNav/{task}-v0", policy, out / f"{task}-{name.split()[0]}-{policy}", *extra)
            ndtw = percent(m["nDTW"]) if "nDTW" in m else "–"
            rgs = percent(m["RGS"]) if "RGS" in m else "–"
            print(
                f"| {name} | {task} | `{policy}` | {percent(m['SR'])} | {percent(m['SPL'])} | {ndtw} | "
                f"{percent(m['OSR'])} | {rgs} | {m['episodes']} |"
            )


if __name__ == "__main__":
    main_table()

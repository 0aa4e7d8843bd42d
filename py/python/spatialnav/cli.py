"""The ``spatialnav`` command line: evaluate predictions, roll out policies, run benchmarks."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

from spatialnav import _core
from spatialnav.registration import ENV_IDS
from spatialnav.spaces import open_world

DATA_HELP = (
    "the data directory (default: $SPATIALNAV_DATA, else a shared/data folder beside the current "
    "directory); it holds mp3d/connectivity/<scan>_connectivity.json (Matterport3DSimulator's "
    "connectivity/ folder), r2r/R2R_<split>.json and reverie/REVERIE_<split>.json with the "
    "REVERIE BBox files"
)

METRIC_ORDER = {
    "r2r": ["TL", "NE", "OE", "OSR", "SR", "SPL", "nDTW", "SDTW", "CLS"],
    "reverie": ["TL", "OSR", "SR", "SPL", "RGS", "RGSPL"],
}


def format_table(title: str, summary: dict, task: str, episodes: int) -> str:
    """A readable metrics table: lengths in metres, ratios in percent."""
    lines = [title, f"{'metric':<8}{'value':>10}"]
    for key in METRIC_ORDER[task]:
        if key not in summary:
            continue
        value = summary[key]
        shown = f"{value:10.2f}" if key in ("TL", "NE", "OE") else f"{100 * value:9.2f}%"
        lines.append(f"{key:<8}{shown}")
    lines.append(f"{'episodes':<8}{episodes:>10d}")
    return "\n".join(lines)


def cmd_evaluate(args: argparse.Namespace) -> int:
    report = _core.evaluate(
        args.task, args.split, args.predictions, args.data_dir, args.subset, args.per_episode
    )
    for warning in report["warnings"]:
        print(f"spatialnav: warning: {warning}", file=sys.stderr)
    summary = {k: report["summary"][k] for k in METRIC_ORDER[args.task] if k in report["summary"]}
    if args.json:
        print(json.dumps({**summary, "episodes": report["episodes"]}))
    else:
        title = f"{args.task} {args.split}: {args.predictions}"
        print(format_table(title, summary, args.task, report["episodes"]))
    return 0


def load_policy(spec: str):
    """A registered Rust policy name, or ``module:Class`` for a Python policy (instantiated
    without arguments; it needs ``reset(info)`` and ``act(obs)``)."""
    if ":" not in spec:
        known = [name for name, _ in _core.policy_names()]
        if spec not in known:
            raise _core.SpatialNavError(
                f"unknown policy {spec!r}: known policies are {', '.join(known)}, or module:Class"
            )
        return spec
    module, _, attr = spec.partition(":")
    return getattr(importlib.import_module(module), attr)()


def cmd_rollout(args: argparse.Namespace) -> int:
    if args.env not in ENV_IDS:
        raise _core.SpatialNavError(f"unknown env {args.env!r}: expected one of {', '.join(ENV_IDS)}")
    task = ENV_IDS[args.env]["task"]
    split = args.split or ENV_IDS[args.env].get("split", "val_unseen")
    args.split = split
    world = open_world(None, task, split, args.data_dir, args.max_steps)
    policy = load_policy(args.policy)
    threads = 1 if not isinstance(policy, str) else args.threads
    result = _core.rollout(world, policy, args.out, args.episodes, args.seed, threads, 16, {"env": args.env})
    if args.json:
        print(json.dumps({**result["summary"], "episodes": result["episodes"]}))
    else:
        rate = result["decisions"] / max(result["elapsed_s"], 1e-9)
        title = f"{args.env} {args.split}, policy {args.policy}, seed {args.seed} -> {args.out}"
        print(format_table(title, result["summary"], task, result["episodes"]))
        print(f"{result['decisions']} decisions in {result['elapsed_s']:.2f} s ({rate:,.0f}/s)")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    summary = _core.generate_dataset(
        args.out, args.houses, args.seed, args.points, not args.no_scene_files, not args.quiet
    )
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"{args.houses} houses -> {summary['dir']}")
    print(f"  train/val_seen houses: {', '.join(summary['train_scenes'])}")
    print(f"  val_unseen houses:     {', '.join(summary['val_unseen_scenes'])}")
    print(f"  {'split':<12}{'R2R':>6}{'REVERIE':>9}{'RxR':>6}")
    for split, r2r, reverie, rxr in summary["records"]:
        print(f"  {split:<12}{r2r:>6}{reverie:>9}{rxr:>6}")
    print(
        f"use it: spatialnav rollout --env SpatialNav/R2R-v0 --data-dir {summary['dir']} --split val_unseen"
    )
    return 0


def cmd_policies(_args: argparse.Namespace) -> int:
    for name, description in _core.policy_names():
        print(f"{name:<10} {description}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    module = importlib.import_module(f"spatialnav.bench.{args.what}")
    return module.main(args.rest) or 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spatialnav", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    ev = sub.add_parser("evaluate", help="score a leaderboard prediction file with the official metrics")
    ev.add_argument("--task", choices=sorted(METRIC_ORDER), required=True)
    ev.add_argument("--split", required=True)
    ev.add_argument("--predictions", required=True, help='[{"instr_id", "trajectory", "predObjId"?}]')
    ev.add_argument("--data-dir", help=DATA_HELP)
    ev.add_argument("--subset", action="store_true", help="score only the instr_ids the file gives")
    ev.add_argument("--per-episode", metavar="OUT.jsonl", help="write each episode's metrics here")
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(run=cmd_evaluate)

    ro = sub.add_parser("rollout", help="run a policy over a split and score it")
    ro.add_argument("--env", required=True, help=f"one of {', '.join(ENV_IDS)}")
    ro.add_argument("--split", help="default: val_unseen, or builtin for the Synthetic ids")
    ro.add_argument("--policy", required=True, help="random, forward, oracle, stop, or module:Class")
    ro.add_argument("--out", required=True, metavar="DIR")
    ro.add_argument("--seed", type=int, default=0)
    ro.add_argument("--episodes", type=int, help="run this many episodes, drawn with --seed")
    ro.add_argument("--threads", type=int, default=2)
    ro.add_argument("--max-steps", type=int, default=15)
    ro.add_argument("--data-dir", help=DATA_HELP)
    ro.add_argument("--json", action="store_true", help="print one JSON object")
    ro.set_defaults(run=cmd_rollout)

    ge = sub.add_parser("generate", help="generate a dataset of procedural houses and episodes")
    ge.add_argument("--houses", type=int, required=True, help="number of houses (at least 2)")
    ge.add_argument("--seed", type=int, default=0)
    ge.add_argument("--out", required=True, metavar="DIR")
    ge.add_argument("--points", type=int, default=200_000, help="point-cloud points per house (0: none)")
    ge.add_argument("--no-scene-files", action="store_true", help="skip meshes and floor plans")
    ge.add_argument("--quiet", action="store_true", help="no progress bar")
    ge.add_argument("--json", action="store_true", help="print one JSON object")
    ge.set_defaults(run=cmd_generate)

    po = sub.add_parser("policies", help="list the registered policies")
    po.set_defaults(run=cmd_policies)

    be = sub.add_parser("bench", help="run a benchmark and print its table")
    be.add_argument("what", choices=["discrete", "houses"])
    be.add_argument("rest", nargs=argparse.REMAINDER, help="the benchmark's own options (--json, …)")
    be.set_defaults(run=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except _core.SpatialNavError as e:
        print(f"spatialnav: error: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, ImportError, AttributeError) as e:
        print(f"spatialnav: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

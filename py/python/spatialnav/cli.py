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


SSG_METRICS = [
    ("floors_acc", "floors right"),
    ("rooms_precision", "rooms precision (IoU >= 0.5)"),
    ("rooms_recall", "rooms recall"),
    ("open_plan_rooms_precision", "open-plan rooms precision"),
    ("open_plan_rooms_recall", "open-plan rooms recall"),
    ("room_type_acc", "room type accuracy (matched rooms)"),
    ("objects_precision", "objects precision (3-D IoU >= 0.25)"),
    ("objects_recall", "objects recall"),
    ("objects_f1", "objects F1"),
]


def format_ssg_table(result: dict) -> str:
    lines = [f"scene-graph quality over {result['houses']} houses", f"{'metric':<40}{'value':>8}"]
    lines += [f"{label:<40}{result[key]:>8.3f}" for key, label in SSG_METRICS]
    lines.append(f"{'largest floor height error (m)':<40}{result['max_floor_height_error']:>8.3f}")
    lines.append("")
    lines.append(f"{'objects by category':<24}{'P':>6}{'R':>6}{'F1':>6}{'truth':>7}")
    for name, c in sorted(result["objects_per_category"].items(), key=lambda kv: -kv[1]["truth"]):
        lines.append(f"{name:<24}{c['precision']:>6.2f}{c['recall']:>6.2f}{c['f1']:>6.2f}{c['truth']:>7}")
    return "\n".join(lines)


def cmd_ssg_build(args: argparse.Namespace) -> int:
    r = _core.ssg_build(
        args.input, args.out, args.points, args.noise, args.label_noise, args.seed, args.objects
    )
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"{r['scene']}: {r['points']:,} points -> {r['floors']} floors, {r['rooms']} rooms, "
        f"{r['objects']} objects, {r['connections']} connections in {r['build_s']:.2f} s -> {r['out']}"
    )
    return 0


def cmd_ssg_render(args: argparse.Namespace) -> int:
    for path in _core.ssg_render(args.ssg, args.out, args.truth):
        print(path)
    return 0


def cmd_ssg_eval(args: argparse.Namespace) -> int:
    procthor = args.procthor
    data_dir = args.data_dir or (_core.default_data_dir() if procthor else None)
    if data_dir is None:
        print("spatialnav ssg eval: give --data-dir (a dataset from spatialnav generate)", file=sys.stderr)
        return 2
    result = _core.ssg_eval(
        data_dir,
        args.split,
        args.noise,
        args.label_noise,
        args.points,
        args.seed,
        args.report,
        procthor,
        not args.quiet and not args.json,
    )
    if args.json:
        result = {k: v for k, v in result.items() if args.per_house or k != "reports"}
        print(json.dumps(result))
        return 0
    print(format_ssg_table(result))
    if args.report:
        print(f"comparison pictures: {args.report}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from spatialnav.registration import BUILTIN_SPLIT
    from spatialnav.spaces import SPATIALNAV_OBSERVATIONS, observation_config

    kwargs = ENV_IDS[args.env]
    split = args.split or kwargs.get("split", "val_unseen")
    world = open_world(None, kwargs["task"], split, args.data_dir, args.max_steps)
    index = world.index_of(args.episode) if not args.episode.isdigit() else int(args.episode)
    config = observation_config({**SPATIALNAV_OBSERVATIONS, "radius": args.radius})
    scenes = None if split == BUILTIN_SPLIT else (args.data_dir or _core.default_data_dir())
    paths = _core.render_episode(world, index, args.out, config, scenes)
    steps = sum(p.endswith(".txt") for p in paths)
    print(f"{args.env} {split} episode {args.episode}: {steps} steps -> {args.out}")
    for p in paths:
        print(f"  {p}")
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

    ssg = sub.add_parser("ssg", help="build, draw and measure spatial scene graphs")
    ssg_sub = ssg.add_subparsers(dest="ssg_command", required=True)
    sb = ssg_sub.add_parser("build", help="build the scene graph of a point cloud")
    sb.add_argument(
        "input", metavar="SCENE_OR_PLY", help="a .ply cloud, a dataset scene folder, or houseNNNNN"
    )
    sb.add_argument("--out", required=True, metavar="SSG.json")
    sb.add_argument("--points", type=int, default=200_000, help="points when exploring a procedural house")
    sb.add_argument("--noise", type=float, default=0.01, help="position noise (m) when exploring")
    sb.add_argument("--label-noise", type=float, default=0.0, help="wrong-label fraction when exploring")
    sb.add_argument("--seed", type=int, default=0)
    sb.add_argument("--objects", metavar="LAYOUT.txt", help="take the objects from a SpatialLM layout file")
    sb.add_argument("--json", action="store_true", help="print one JSON object")
    sb.set_defaults(run=cmd_ssg_build)
    sr = ssg_sub.add_parser("render", help="draw each floor of a scene graph as a PNG")
    sr.add_argument("ssg", metavar="SSG.json")
    sr.add_argument("--out", required=True, metavar="DIR")
    sr.add_argument("--truth", metavar="GT.json", help="draw against this ground truth (or scene graph)")
    sr.set_defaults(run=cmd_ssg_render)
    se = ssg_sub.add_parser("eval", help="measure built scene graphs against ground truth")
    se.add_argument(
        "--data-dir", help="a dataset from spatialnav generate (or, with --procthor, the data directory)"
    )
    se.add_argument("--split", default="val_unseen")
    se.add_argument(
        "--procthor", action="store_true", help="the ProcTHOR houses of the data directory instead"
    )
    se.add_argument("--noise", type=float, help="re-explore each house with this position noise (m)")
    se.add_argument("--label-noise", type=float, help="re-explore with this fraction of wrong labels")
    se.add_argument("--points", type=int, help="points per re-explored house (default 200000)")
    se.add_argument("--seed", type=int, default=0)
    se.add_argument("--report", metavar="DIR", help="write a comparison PNG per floor here")
    se.add_argument("--per-house", action="store_true", help="with --json, include each house's report")
    se.add_argument("--quiet", action="store_true", help="no progress bar")
    se.add_argument("--json", action="store_true", help="print one JSON object")
    se.set_defaults(run=cmd_ssg_eval)

    rd = sub.add_parser("render", help="write what the agent observes at every step of an episode")
    rd.add_argument("--env", required=True, help=f"one of {', '.join(ENV_IDS)}")
    rd.add_argument("--episode", required=True, help="an episode index or instr_id")
    rd.add_argument("--out", required=True, metavar="DIR")
    rd.add_argument("--split", help="default: val_unseen, or builtin for the Synthetic ids")
    rd.add_argument("--data-dir", help="a dataset from spatialnav generate (scenes/ with meshes)")
    rd.add_argument("--radius", type=float, default=7.68, help="spatial map radius in metres")
    rd.add_argument("--max-steps", type=int, default=15)
    rd.set_defaults(run=cmd_render)

    po = sub.add_parser("policies", help="list the registered policies")
    po.set_defaults(run=cmd_policies)

    be = sub.add_parser("bench", help="run a benchmark and print its table")
    be.add_argument("what", choices=["discrete", "houses", "observations", "ssg"])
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

"""The ``spatialnav`` command line: evaluate predictions, roll out policies, run benchmarks."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import pathlib
import select
import shutil
import sys
from collections.abc import Sequence

from spatialnav import _core
from spatialnav.registration import CONTINUOUS_ENV_IDS, ENV_IDS, env_kwargs
from spatialnav.report import add_report_command
from spatialnav.rollout_setup import (
    check_template_dir,
    continuous_world_of,
    interruptible,
    llm_client,
    llm_policy_names,
    load_policy,
    observation_is_needed,
    open_env_world,
    own_settings,
    reads_observations,
    rollout_identity,
)
from spatialnav.spaces import check_scenes, open_world
from spatialnav.sweep.command import add_sweep_command

DESCRIPTION = (
    "Fast, offline vision-and-language navigation: run policies on the built-in procedural "
    "houses or the Matterport3D R2R/REVERIE data, score predictions with the official metrics, "
    "generate datasets, build scene graphs, render observations and run benchmarks."
)

EPILOG = """examples:
  spatialnav rollout --env SpatialNav/Synthetic-R2R-v0 --policy oracle --out runs/oracle
  spatialnav evaluate --env SpatialNav/Synthetic-R2R-v0 --predictions runs/oracle/predictions.json
  spatialnav generate --houses 20 --out houses
  spatialnav <command> --help    (each command's options and an example)
"""

ENV_HELP = f"the env id: one of {', '.join([*ENV_IDS, *CONTINUOUS_ENV_IDS])}"
SPLIT_HELP = "the split (default: builtin for the Synthetic ids, else val_unseen)"
SEED_HELP = "the seed of every random choice; the same seed gives the same results (default 0)"
MAX_STEPS_HELP = f"decisions per episode before it truncates (default {_core.DEFAULT_MAX_STEPS})"
CONCURRENCY_HELP = (
    "episodes in flight at once (default 2, the cores); an LLM-bound run is latency-bound: set "
    "it to what the endpoint serves at once, e.g. 16"
)
LLM_HELP = {
    "base_url": "the OpenAI-compatible endpoint, e.g. http://127.0.0.1:8000/v1 (default $OPENAI_BASE_URL)",
    "model": "the model name (default $SPATIALNAV_LLM_MODEL)",
    "api_key_env": "the environment variable that holds the API key (default OPENAI_API_KEY); the key "
    "is never written anywhere",
    "timeout": "seconds a request may take before it is retried (default 120)",
    "max_tokens": "cap the reply's tokens, overriding the prompt template's cap (its "
    "max_completion_tokens, a few hundred: a reply is a short thought and an id); sent as "
    "max_completion_tokens and, for servers that only read the older field (llama.cpp's), as "
    "max_tokens. Raise it for a reasoning model, whose reasoning counts against the cap",
    "cache": "a folder of cached replies: a rerun of the same evaluation makes no request",
    "replay": "answer only from --cache, never call the endpoint; a missing reply is an error",
}

DATA_HELP = (
    "the data directory (default: $SPATIALNAV_DATA, else a shared/data folder beside the current "
    "directory); it holds mp3d/connectivity/<scan>_connectivity.json (Matterport3DSimulator's "
    "connectivity/ folder), r2r/R2R_<split>.json and reverie/REVERIE_<split>.json with the "
    "REVERIE BBox files"
)


def format_table(title: str, summary: dict, task: str, episodes: int) -> str:
    """A readable metrics table in the task's report order (from Rust): lengths in metres,
    counts as they are, ratios in percent."""
    lines = [title, f"{'metric':<12}{'value':>10}"]
    for key, unit in _core.metric_names(task):
        if key not in summary:
            continue
        value = summary[key]
        shown = f"{100 * value:9.2f}%" if unit == "%" else f"{value:10.2f}"
        lines.append(f"{key:<12}{shown}")
    lines.append(f"{'episodes':<12}{episodes:>10d}")
    return "\n".join(lines)


def summary_json(summary: dict, task: str) -> dict:
    """The summary in the task's report order, as ``--json`` prints it."""
    return {key: summary[key] for key, _ in _core.metric_names(task) if key in summary}


def int_at_least(minimum: int):
    """An argparse type: a whole number that is at least ``minimum`` (a negative count must be
    a usage error, not an overflow deep in the core)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a number >= {minimum}, got {value}")
        return value

    return parse


non_negative_int = int_at_least(0)
positive_int = int_at_least(1)


def float_type(holds, expected: str):
    """An argparse type: a number for which ``holds(value)`` is true, else an error that says
    what was ``expected``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not holds(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text}")
        return value

    return parse


#: A finite number above 0 (a timeout).
positive_float = float_type(lambda v: 0 < v < float("inf"), "a number > 0")
#: A finite number of at least 0 (a noise, in metres).
non_negative_float = float_type(lambda v: 0 <= v < float("inf"), "a number >= 0")
#: A number from 0 to 1 (a share of labels, say).
fraction = float_type(lambda v: 0 <= v <= 1, "a number from 0 to 1")


def existing_folder(text: str) -> str:
    """An argparse type: a folder that exists (every loader behind --data-dir would otherwise
    report what it did not find inside it, not that the folder itself is missing)."""
    if not os.path.exists(text):
        raise argparse.ArgumentTypeError(f"the folder {text} does not exist")
    if not os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    return text


def plural(count: int, noun: str) -> str:
    """``1 floor``, ``2 floors``: the counts the commands print (their nouns take an s)."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.env in CONTINUOUS_ENV_IDS:
        # A waypoint run's predictions hold every low-level step too: scored the same way.
        kwargs = CONTINUOUS_ENV_IDS[args.env]
        world = continuous_world_of(args, kwargs)
        task = kwargs["task"]
        report = world.evaluate(args.predictions, args.subset)
        split = args.split or ("val_unseen" if kwargs.get("source") == "data" else _core.BUILTIN_SPLIT)
    else:
        if args.env is not None:
            if args.task is not None and args.task != env_kwargs(args.env)["task"]:
                raise _core.SpatialNavError(f"--task {args.task} disagrees with --env {args.env}")
            world, task = open_env_world(args.env, args.split, args.data_dir, _core.DEFAULT_MAX_STEPS)
        elif args.task is None or args.split is None:
            raise _core.SpatialNavError("give --env (any id rollout runs), or --task with --split")
        else:
            # open_world's own rule: split builtin without a data directory is the built-in houses.
            task = args.task
            world = open_world(None, task, args.split, args.data_dir, _core.DEFAULT_MAX_STEPS)
        split = world.split
        report = _core.evaluate_world(world, args.predictions, args.subset, args.per_episode)
    for warning in report["warnings"]:
        print(f"spatialnav: warning: {warning}", file=sys.stderr)
    summary = summary_json(report["summary"], task)
    if args.json:
        print(json.dumps({**summary, "episodes": report["episodes"]}))
    else:
        title = f"{task} {split}: {args.predictions}"
        print(format_table(title, summary, task, report["episodes"]))
    return 0


def parse_policy_config(items: Sequence[str] | None) -> dict:
    """``--policy-config`` values: one JSON object, or ``key=value`` pairs whose values are read
    as JSON where they parse (numbers, true/false, lists) and as strings otherwise."""
    config: dict = {}
    for item in items or []:
        if item.lstrip().startswith("{"):
            try:
                parsed = json.loads(item)
            except json.JSONDecodeError as e:
                raise _core.SpatialNavError(f"--policy-config {item!r}: not a JSON object: {e}") from None
            if not isinstance(parsed, dict):
                raise _core.SpatialNavError(f"--policy-config {item!r}: expected a JSON object")
            config.update(parsed)
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise _core.SpatialNavError(
                f"--policy-config {item!r}: expected key=value (key a Python identifier) or a JSON object"
            )
        try:
            config[key] = json.loads(value)
        except json.JSONDecodeError:
            config[key] = value
    return config


def run_observation(
    args: argparse.Namespace, policy, base: dict | None = None, template_dir: str | None = None
) -> tuple[dict, bool]:
    """The observation settings of a run and whether --observe-preset or --observe changed
    them: what the policy declares (its ``template_dir``'s setting, or ``base``), replaced by
    the preset, then each KEY=VALUE over it. A registered policy that sees no observation
    ignores both, with a warning."""
    declared = base if base is not None else _core.policy_observation(policy, template_dir)
    given = args.observe_preset is not None or bool(args.observe)
    if not given:
        return declared, False
    if base is None and not reads_observations(policy):
        print(
            f"spatialnav: warning: --policy {args.policy} sees no observation: "
            "--observe-preset and --observe ignored",
            file=sys.stderr,
        )
        return declared, False
    try:
        return _core.resolve_observation(declared, args.observe_preset, args.observe), True
    except _core.SpatialNavError as e:
        raise _core.SpatialNavError(f"--observe: {e}") from None


def format_llm_line(llm: dict) -> str:
    """The summary's LLM line: what this run sent, and what its episodes stand for (a resumed
    run's kept episodes were paid for by an earlier run). A report without a ``sent`` part
    (the scene-graph commands') was all sent now."""
    sent = llm.get("sent", llm)
    faults = ", ".join(f"{k} {v}" for k, v in llm["faults_by_kind"].items()) or "none"
    line = (
        f"LLM: {sent['requests']} requests sent by this run ({sent['retries']} retries), "
        f"{sent['prompt_tokens']:,} prompt + {sent['completion_tokens']:,} completion tokens, "
        f"${sent['cost_usd']:.4f}; {llm['cache_hits']} cache hits; faults: {faults}"
    )
    kept = llm.get("kept")
    if kept and (kept["requests"] or kept["cache_hits"]):
        line += (
            f"\n     the episodes kept from the earlier run stand for {kept['requests']} more "
            f"requests, {kept['prompt_tokens']:,} + {kept['completion_tokens']:,} tokens, "
            f"${kept['cost_usd']:.4f}"
        )
    return line


def cmd_rollout(args: argparse.Namespace) -> int:
    """``rollout`` on any env id: the one runner streams, resumes, stops on Ctrl-C and accounts
    every family alike; the family only decides the world (and, in continuous space, whether
    the id is a ``-Waypoint`` one)."""
    config = parse_policy_config(args.policy_config)
    policy = load_policy(args.policy, config)
    continuous = CONTINUOUS_ENV_IDS.get(args.env)
    if continuous is not None:
        world = continuous_world_of(args, continuous)
        for note in world.mesh_notes():
            print(f"spatialnav: warning: {note}", file=sys.stderr)
        task, split, source = continuous["task"], world.split, world.data_source
    template_dir = config.get("template_dir") if isinstance(policy, str) else None
    settings = own_settings(policy, config)
    # A policy's own settings may change what it sees (grounding's scene_graph).
    declared = _core.policy_observation(policy, template_dir, settings) if settings else None
    observation, observe_given = run_observation(args, policy, declared, template_dir=template_dir)
    if continuous is None:
        world, task = open_env_world(args.env, args.split, args.data_dir, args.max_steps)
        if observation_is_needed(observation):
            check_scenes(world, f"--policy {args.policy}", observation)
        split = world.split
    llm = llm_client(args, required=isinstance(policy, str) and policy in llm_policy_names())
    identity = rollout_identity(
        args.env,
        args.policy,
        policy,
        config,
        args.max_steps if continuous is None else None,
        llm.model if llm else None,
        args.llm_max_tokens,
        args.fallback,
        source if continuous is not None else None,
    )
    with interruptible():
        result = _core.rollout(
            world,
            policy,
            args.out,
            args.episodes,
            args.seed,
            args.concurrency,
            llm,
            args.fallback,
            identity,
            None,
            config.get("template_dir") if isinstance(policy, str) else None,
            bool(continuous and continuous["waypoints"]),
            observation if observe_given else None,
            settings=settings or None,
        )
    if args.json:
        summary = summary_json(result["summary"], task)
        print(json.dumps({**summary, "episodes": result["episodes"], "llm": result["llm"]}))
    else:
        rate = result["decisions"] / max(result["elapsed_s"], 1e-9)
        title = f"{args.env} {split}, policy {args.policy}, seed {args.seed} -> {args.out}"
        print(format_table(title, result["summary"], task, result["episodes"]))
        resumed = f"; {result['resumed']} kept from the earlier run" if result["resumed"] else ""
        print(f"{result['decisions']} decisions in {result['elapsed_s']:.2f} s ({rate:,.0f}/s){resumed}")
        if llm is not None or result["llm"]["sent"]["requests"] or result["llm"]["requests"]:
            print(format_llm_line(result["llm"]))
    return 0


def cmd_prompt(args: argparse.Namespace) -> int:
    if args.policy not in llm_policy_names():
        raise _core.SpatialNavError(
            f"--policy {args.policy}: prompts exist for the LLM policies: {', '.join(llm_policy_names())}"
        )
    world, _task = open_env_world(args.env, args.split, args.data_dir, args.max_steps)
    if args.template_dir is not None:
        check_template_dir("--template-dir", args.template_dir)
    observation, observe_given = run_observation(args, args.policy, template_dir=args.template_dir)
    check_scenes(world, f"spatialnav prompt --policy {args.policy}", observation)
    index = int(args.episode) if args.episode.isdigit() else world.index_of(args.episode)
    if index is None:
        raise _core.SpatialNavError(f"--episode {args.episode}: no such episode index or instr_id")
    client = llm_client(args, required=True, preview=True)
    out = _core.write_prompt(
        world,
        args.policy,
        index,
        args.step,
        args.out,
        client,
        args.template_dir,
        observation if observe_given else None,
    )
    print(f"{out['template']} at decision {args.step} of episode {args.episode} -> {args.out}")
    print(f"  prompt sha256 {out['prompt_sha256']}")
    print(f"  legal actions: {', '.join(out['legal_actions'])}")
    for f in out["files"]:
        print(f"  {f}")
    return 0


def add_observe_options(parser: argparse.ArgumentParser, what: str) -> None:
    """--observe-preset and --observe, with every setting, its values and default (read from
    the Rust settings table) listed at the end of ``--help``."""
    presets = _core.observation_presets()
    parser.add_argument(
        "--observe-preset",
        metavar="NAME",
        choices=[name for name, _ in presets],
        help=f"{what}: a preset, one of {', '.join(name for name, _ in presets)} (listed below)",
    )
    parser.add_argument(
        "--observe",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY=VALUE",
        help="observation settings over the preset (keys listed below), "
        "e.g. --observe radius=3.84 panorama=text",
    )
    lines = [f"  {name}: {description}" for name, description in presets]
    settings = [f"  {line}" for line in _core.observation_help()]
    parser.epilog = "\n".join(
        [
            parser.epilog or "",
            "",
            "observation presets (--observe-preset):",
            *lines,
            "",
            "observation settings (--observe KEY=VALUE):",
            *settings,
        ]
    )


def add_llm_options(parser: argparse.ArgumentParser, run: bool, fallback: bool = True) -> None:
    """The --llm-* options (and for a run, --cache, --replay and, with ``fallback``, --fallback)."""
    parser.add_argument("--llm-base-url", metavar="URL", help=LLM_HELP["base_url"])
    parser.add_argument("--llm-model", metavar="NAME", help=LLM_HELP["model"])
    parser.add_argument("--llm-api-key-env", metavar="VAR", help=LLM_HELP["api_key_env"])
    if not run:
        return
    parser.add_argument("--llm-timeout", type=positive_float, metavar="SECONDS", help=LLM_HELP["timeout"])
    parser.add_argument("--llm-max-tokens", type=positive_int, metavar="N", help=LLM_HELP["max_tokens"])
    parser.add_argument("--cache", metavar="DIR", help=LLM_HELP["cache"])
    parser.add_argument("--replay", action="store_true", help=LLM_HELP["replay"])
    if not fallback:
        return
    parser.add_argument(
        "--fallback",
        choices=["nearest-heading", "stop"],
        default="nearest-heading",
        help="what an LLM policy does when a reply stays unusable after one correction (default "
        "nearest-heading); recorded as a fault",
    )


def dataset_staging(out: str, force: bool) -> pathlib.Path | None:
    """Where ``generate --out`` writes, checked before anything is: ``None`` (``out`` itself)
    for a new or empty folder; with ``--force``, for a folder that holds a dataset, a fresh
    sibling folder that replaces it once the new dataset is whole. Anything else is refused,
    naming the folder: a dataset written over another one mixes the two (the old houses'
    folders stay beside the new dataset.json)."""
    folder = pathlib.Path(out)
    if not folder.exists():
        return None
    if not folder.is_dir():
        raise _core.SpatialNavError(f"--out {out}: this is a file, not a folder")
    if not any(folder.iterdir()):
        return None
    if not force:
        raise _core.SpatialNavError(
            f"--out {out}: the folder exists and is not empty; give --force to replace the dataset "
            "in it, or another --out"
        )
    real, cwd = folder.resolve(), pathlib.Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise _core.SpatialNavError(
            f"--out {out} --force: will not clear {real}, which is the current directory or holds it"
        )
    if not (real / "dataset.json").is_file():
        raise _core.SpatialNavError(
            f"--out {out} --force: {real} holds no dataset.json, so it is not a spatialnav dataset "
            "and is left alone; empty it yourself, or give another --out"
        )
    # Beside it, so that the swap is a rename on one file system.
    staging = real.parent / f".{real.name}.generating-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    return staging


def cmd_generate(args: argparse.Namespace) -> int:
    procthor_dir = None
    if args.procthor:
        procthor_dir = args.data_dir or _core.default_data_dir()
        if procthor_dir is None:
            raise _core.SpatialNavError(
                "--procthor reads procthor/*.json from a data directory: give --data-dir"
            )
    elif args.data_dir:
        raise _core.SpatialNavError("--data-dir goes with --procthor (procedural houses need no data)")
    if args.skybox_size is not None and not args.skyboxes:
        raise _core.SpatialNavError("--skybox-size goes with --skyboxes")
    staging = dataset_staging(args.out, args.force)
    # With --force the old dataset is removed only once the new one is whole: a failed or
    # interrupted run (bad arguments found by the core, Ctrl-C) leaves it as it was.
    folder = str(staging) if staging is not None else args.out
    try:
        summary = _core.generate_dataset(
            folder,
            args.houses or 0,
            args.seed,
            args.points,
            not args.no_scene_files,
            not args.quiet,
            procthor_dir,
            args.skyboxes,
            args.skybox_size,
        )
        if not args.no_scene_files:
            # The same R2R and RxR episodes in continuous space, as VLN-CE's R2R-CE and RxR-CE files.
            for split, *_ in summary["records"]:
                for task in ("r2r-ce", "rxr-ce"):
                    world = _core.ContinuousWorld.from_dataset(folder, split, task)
                    world.write_vlnce(folder, split)
    except BaseException:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        raise
    if staging is not None:
        real = pathlib.Path(args.out).resolve()
        shutil.rmtree(real)
        os.replace(staging, real)
    summary["dir"] = args.out
    if args.json:
        print(json.dumps(summary))
        return 0
    kind = "ProcTHOR" if args.procthor else "procedural"
    count = len(summary["train_scenes"]) + len(summary["val_unseen_scenes"])
    print(f"{plural(count, kind + ' house')} -> {summary['dir']}")
    print(f"  train/val_seen houses: {', '.join(summary['train_scenes'])}")
    print(f"  val_unseen houses:     {', '.join(summary['val_unseen_scenes'])}")
    print(f"  {'split':<12}{'R2R':>6}{'REVERIE':>9}{'RxR':>6}")
    for split, r2r, reverie, rxr in summary["records"]:
        print(f"  {split:<12}{r2r:>6}{reverie:>9}{rxr:>6}")
    if not args.no_scene_files:
        print("  R2R-CE and RxR-CE files (continuous space) in r2r_ce/ and rxr_ce/")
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
    lines = [f"scene-graph quality over {plural(result['houses'], 'house')}", f"{'metric':<40}{'value':>8}"]
    lines += [f"{label:<40}{result[key]:>8.3f}" for key, label in SSG_METRICS]
    lines.append(f"{'largest floor height error (m)':<40}{result['max_floor_height_error']:>8.3f}")
    lines.append("")
    lines.append(f"{'objects by category':<24}{'P':>6}{'R':>6}{'F1':>6}{'truth':>7}")
    for name, c in sorted(result["objects_per_category"].items(), key=lambda kv: -kv[1]["truth"]):
        lines.append(f"{name:<24}{c['precision']:>6.2f}{c['recall']:>6.2f}{c['f1']:>6.2f}{c['truth']:>7}")
    return "\n".join(lines)


def _print_scan_graph(r: dict) -> None:
    print(
        f"{r['scene']}: {plural(r['viewpoints'], 'viewpoint')} -> {plural(r['floors'], 'floor')}, "
        f"{plural(r['rooms'], 'room')}, {plural(r['objects'], 'object')} ({r['objects_triangulated']} "
        f"triangulated from two viewpoints or more), {plural(r['connections'], 'connection')} in "
        f"{r['build_s']:.2f} s -> {r['out']}"
    )
    q = r["quality"]
    if q is None:
        print("  no Matterport3D annotations for this scan: quality not measured")
        return
    if q["viewpoints_compared"]:
        acc = q["room_type_right"] / q["viewpoints_compared"]
        print(
            f"  room type right at {q['room_type_right']} of {q['viewpoints_compared']} annotated "
            f"viewpoints ({100 * acc:.1f} %)"
        )
    for kind, n, err in (
        ("triangulated", q["objects_fixed"], q["median_error_fixed"]),
        ("lone-bearing", q["objects_bearing"], q["median_error_bearing"]),
    ):
        if n:
            print(f"  {plural(n, kind + ' object')} with an annotated box, median error {err:.2f} m")


def cmd_ssg_build(args: argparse.Namespace) -> int:
    if args.input.startswith("mp3d:"):
        scan = args.input.removeprefix("mp3d:")
        if not args.split:
            print(
                "spatialnav ssg build mp3d:<scan>: give --split (the object boxes come from "
                "reverie/BBox_<split>_scans.json)",
                file=sys.stderr,
            )
            return 2
        r = _core.ssg_build_scan(
            scan, args.split, args.out, args.data_dir, args.room_classifier, room_classifier_client(args)
        )
        if args.json:
            print(json.dumps(r))
        else:
            _print_scan_graph(r)
            if "llm" in r:
                print(format_llm_line(r["llm"]))
        return 0
    r = _core.ssg_build(
        args.input, args.out, args.points, args.noise, args.label_noise, args.seed, args.objects
    )
    if args.json:
        print(json.dumps(r))
        return 0
    print(
        f"{r['scene']}: {r['points']:,} points -> {plural(r['floors'], 'floor')}, "
        f"{plural(r['rooms'], 'room')}, {plural(r['objects'], 'object')}, "
        f"{plural(r['connections'], 'connection')} in {r['build_s']:.2f} s -> {r['out']}"
    )
    return 0


def cmd_ssg_render(args: argparse.Namespace) -> int:
    for path in _core.ssg_render(args.ssg, args.out, args.truth):
        print(path)
    return 0


def room_classifier_client(args: argparse.Namespace):
    """The LLM client of ``--room-classifier llm`` (``None`` for the offline classifier); the
    --llm-* options without it, or it without an endpoint and a model, are errors."""
    options = ("llm_base_url", "llm_model", "cache")
    llm_given = [f"--{k.replace('_', '-')}" for k in options if getattr(args, k)]
    if args.room_classifier != "llm":
        if llm_given or args.replay:
            raise _core.SpatialNavError(
                f"{', '.join(llm_given or ['--replay'])}: the LLM options are for --room-classifier llm"
            )
        return None
    # The client would default to OpenAI's URL; the endpoint must be chosen.
    if not (args.llm_base_url or os.environ.get("OPENAI_BASE_URL")):
        raise _core.SpatialNavError(
            "--room-classifier llm asks an LLM: give its endpoint with --llm-base-url URL "
            "(or set OPENAI_BASE_URL)"
        )
    if not (args.llm_model or os.environ.get("SPATIALNAV_LLM_MODEL")):
        raise _core.SpatialNavError(
            "--room-classifier llm asks an LLM: name the model with --llm-model NAME "
            "(or set SPATIALNAV_LLM_MODEL)"
        )
    return llm_client(args, required=True)


def cmd_ssg_eval(args: argparse.Namespace) -> int:
    procthor = args.procthor
    data_dir = args.data_dir or (_core.default_data_dir() if procthor else None)
    if data_dir is None:
        print("spatialnav ssg eval: give --data-dir (a dataset from spatialnav generate)", file=sys.stderr)
        return 2
    llm = room_classifier_client(args)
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
        args.room_classifier,
        llm,
    )
    if args.json:
        result = {k: v for k, v in result.items() if args.per_house or k != "reports"}
        print(json.dumps(result))
        return 0
    print(format_ssg_table(result))
    if args.report:
        print(f"comparison pictures: {args.report}")
    if "llm" in result:
        r = result["llm"]
        print(
            f"room classifier llm ({r['model']}): {r['rooms']} rooms, {r['rooms_with_images']} shown as "
            f"pictures; {r['answered']} answered, {r['corrected']} corrected, {r['fallbacks']} fell back "
            "to naive-bayes"
        )
        print(format_llm_line(r))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from spatialnav.spaces import observation_config, scene_dir

    world, _task = open_env_world(args.env, args.split, args.data_dir, args.max_steps)
    index = world.index_of(args.episode) if not args.episode.isdigit() else int(args.episode)
    config, _ = run_observation(args, None, base=observation_config("spatialnav"))
    check_scenes(world, f"spatialnav render ({args.env})", config)
    paths = _core.render_episode(world, index, args.out, config, scene_dir(world))
    steps = sum(p.endswith(".txt") for p in paths)
    source = "the built-in houses" if world.is_builtin else world.data_source
    print(f"{args.env} {world.split} ({source}) episode {args.episode}: {steps} steps -> {args.out}")
    for p in paths:
        print(f"  {p}")
    return 0


def cmd_policies(_args: argparse.Namespace) -> int:
    policies = _core.policy_names()
    # As wide as the longest name, so that every description starts in one column.
    width = max(len(name) for name, _, _ in policies)
    for name, description, needs_llm in policies:
        # Its own settings (--policy-config KEY=VALUE), as Rust declares them, default first;
        # one line a policy, so that the list stays a table (the README says what each does).
        settings = [f"{s['key']}={'|'.join(ordered_values(s))}" for s in _core.policy_settings(name)]
        takes = f"; --policy-config {' '.join(settings)}" if settings else ""
        print(f"{name:<{width}}  {'LLM' if needs_llm else '   '}  {description}{takes}")
    return 0


def ordered_values(setting: dict) -> list[str]:
    """A declared setting's values in words, its default first."""
    values = setting.get("values") or ["true", "false"]
    default = json.dumps(setting["default"]).strip('"')
    return [default, *(v for v in values if v != default)]


#: The packages the benchmarks' references need, all in the ``bench`` extra.
BENCH_REFERENCES = {"networkx", "matplotlib"}


def cmd_bench(args: argparse.Namespace) -> int:
    try:
        module = importlib.import_module(f"spatialnav.bench.{args.what}")
        return module.main(args.rest) or 0
    except ModuleNotFoundError as e:
        if e.name not in BENCH_REFERENCES:
            raise
        raise _core.SpatialNavError(
            f"spatialnav bench {args.what} measures against a reference that needs {e.name}: "
            "pip install 'spatialnav[bench]'"
        ) from None


def add_command(sub, name: str, help: str, description: str, example: str) -> argparse.ArgumentParser:
    """A subcommand with its one-line help, a description and an example in ``--help``."""
    return sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def add_room_classifier_option(parser: argparse.ArgumentParser, what: str) -> None:
    """--room-classifier with the --llm-* options it uses."""
    parser.add_argument(
        "--room-classifier",
        choices=["naive-bayes", "llm"],
        default="naive-bayes",
        help=f"{what}: naive-bayes (offline, the default) or llm (the paper's MLLM classifier: pictures "
        "of each room from the house's mesh, or its objects, sent to the --llm-* endpoint; a reply "
        "outside the room types gets one correction, then the naive-bayes guess)",
    )
    add_llm_options(parser, run=True, fallback=False)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spatialnav",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"spatialnav {_core.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    ev = add_command(
        sub,
        "evaluate",
        "score a leaderboard prediction file with the official metrics",
        "Score predictions ([{instr_id, trajectory, predObjId?}], the leaderboard format that "
        "rollout writes) with the official R2R or REVERIE metrics. Name the episodes with --env "
        "(any id rollout runs, the built-in houses included) or with --task and --split.",
        "spatialnav evaluate --env SpatialNav/Synthetic-R2R-v0 --predictions runs/oracle/predictions.json",
    )
    ev.add_argument("--env", help=ENV_HELP)
    ev.add_argument("--task", choices=["r2r", "reverie"], help="the task, when --env is not given")
    ev.add_argument("--split", help=SPLIT_HELP)
    ev.add_argument("--predictions", required=True, help='[{"instr_id", "trajectory", "predObjId"?}]')
    ev.add_argument("--data-dir", type=existing_folder, help=DATA_HELP)
    ev.add_argument("--subset", action="store_true", help="score only the instr_ids the file gives")
    ev.add_argument("--per-episode", metavar="OUT.jsonl", help="write each episode's metrics here")
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(run=cmd_evaluate)

    ro = add_command(
        sub,
        "rollout",
        "run a policy over a split and score it",
        "Run a policy over the episodes of an env id and print the official metrics. --out gets "
        "episodes.jsonl (written as episodes finish), predictions.json and metrics.json. Ctrl-C "
        "stops the run: the finished episodes are written, marked partial, and the exit code is "
        "130; the same command again resumes it. LLM policies ask an OpenAI-compatible endpoint "
        "(--llm-*), with --concurrency episodes in flight; --cache makes a rerun free. A Python "
        "policy is module:Class, imported from the current directory first.",
        "spatialnav rollout --env SpatialNav/Synthetic-R2R-v0 --policy mymod:MyAgent "
        "--policy-config temperature=0 --out runs/mine",
    )
    ro.add_argument("--env", required=True, help=ENV_HELP)
    ro.add_argument("--split", help=SPLIT_HELP)
    ro.add_argument(
        "--policy", required=True, help="a name that `spatialnav policies` lists, or module:Class"
    )
    ro.add_argument(
        "--policy-config",
        nargs="+",
        action="extend",
        metavar="JSON|KEY=VALUE",
        help="keyword arguments of a module:Class policy's constructor: a JSON object or key=value pairs",
    )
    ro.add_argument(
        "--out", required=True, metavar="DIR", help="the folder for episodes, predictions and metrics"
    )
    ro.add_argument("--seed", type=non_negative_int, default=0, help=SEED_HELP)
    ro.add_argument(
        "--episodes", type=positive_int, help="run this many episodes, drawn with --seed (default: all)"
    )
    ro.add_argument("--concurrency", type=positive_int, default=2, metavar="N", help=CONCURRENCY_HELP)
    add_llm_options(ro, run=True)
    ro.add_argument("--max-steps", type=positive_int, default=_core.DEFAULT_MAX_STEPS, help=MAX_STEPS_HELP)
    ro.add_argument("--data-dir", type=existing_folder, help=DATA_HELP)
    ro.add_argument("--json", action="store_true", help="print one JSON object")
    add_observe_options(
        ro, "what the policy sees (default: what it declares; LLM policies, grounding and module:Class)"
    )
    ro.set_defaults(run=cmd_rollout)

    ge = add_command(
        sub,
        "generate",
        "generate a dataset of procedural houses and episodes",
        "Write a dataset of procedural houses (meshes, ground truth, point clouds, floor plans) "
        "with R2R, REVERIE and RxR episodes in their own formats, which SpatialNav/R2R-v0 and "
        "SpatialNav/REVERIE-v0 read with --data-dir, and the R2R and RxR ones in continuous space "
        "as VLN-CE's R2R-CE and RxR-CE files (SpatialNav/R2R-CE-v0, SpatialNav/RxR-CE-v0). With "
        "--procthor, the houses are the ProcTHOR houses of the data directory instead.",
        "spatialnav generate --houses 20 --seed 0 --out houses",
    )
    which = ge.add_mutually_exclusive_group(required=True)
    which.add_argument("--houses", type=positive_int, help="number of procedural houses (at least 2)")
    which.add_argument(
        "--procthor",
        action="store_true",
        help="the ProcTHOR houses of the data directory (procthor/*.json) instead",
    )
    ge.add_argument(
        "--data-dir",
        type=existing_folder,
        help="with --procthor: the data directory (default: the one found)",
    )
    ge.add_argument("--seed", type=non_negative_int, default=0, help=SEED_HELP)
    ge.add_argument(
        "--out", required=True, metavar="DIR", help="the dataset folder to write: new, empty, or with --force"
    )
    ge.add_argument(
        "--force",
        action="store_true",
        help="replace the dataset in --out (a folder with a dataset.json), once the new one is written",
    )
    ge.add_argument(
        "--points", type=non_negative_int, default=200_000, help="point-cloud points per house (0: none)"
    )
    ge.add_argument("--no-scene-files", action="store_true", help="skip meshes and floor plans")
    ge.add_argument(
        "--skyboxes",
        action="store_true",
        help="also each viewpoint's six skybox faces, rendered from the mesh, as Matterport3D lays them out "
        "(mp3d/v1/scans/<scan>/matterport_skybox_images/; views=skybox reads them)",
    )
    ge.add_argument(
        "--skybox-size",
        type=positive_int,
        metavar="PIXELS",
        help="with --skyboxes: the face side (default 512, MatterSim's strip; the download's is 1024)",
    )
    ge.add_argument("--quiet", action="store_true", help="no progress bar")
    ge.add_argument("--json", action="store_true", help="print one JSON object")
    ge.set_defaults(run=cmd_generate)

    ssg = add_command(
        sub,
        "ssg",
        "build, draw and measure spatial scene graphs",
        "Spatial scene graphs: build one from a point cloud, draw its floors, or measure built "
        "graphs against ground truth.",
        "spatialnav ssg build house00001 --out ssg.json",
    )
    ssg_sub = ssg.add_subparsers(dest="ssg_command", required=True, metavar="COMMAND")
    sb = add_command(
        ssg_sub,
        "build",
        "build the scene graph of a point cloud",
        "Build floors, rooms, room types and objects from a .ply point cloud, a dataset scene "
        "folder, a procedural house id (explored by ray casting first), or a real Matterport3D "
        "scan (mp3d:<scan>, from its navigation graph and REVERIE's object boxes of --split).",
        "spatialnav ssg build houses/scenes/house00003 --out ssg.json\n"
        "  spatialnav ssg build mp3d:QUCTc6BB5sX --split val_unseen --out ssg.json",
    )
    sb.add_argument(
        "input",
        metavar="SCENE_OR_PLY",
        help="a .ply cloud, a dataset scene folder, houseNNNNN, or mp3d:<scan>",
    )
    sb.add_argument("--split", help="mp3d:<scan> only: the split whose object boxes to read")
    sb.add_argument(
        "--data-dir",
        type=existing_folder,
        help="mp3d:<scan> only: the data directory (default: SPATIALNAV_DATA)",
    )
    add_room_classifier_option(
        sb, "mp3d:<scan> only: how each viewpoint's room type is decided from the objects it sees"
    )
    sb.add_argument("--out", required=True, metavar="SSG.json", help="the scene-graph file to write")
    sb.add_argument(
        "--points", type=positive_int, default=200_000, help="points when exploring a procedural house"
    )
    sb.add_argument(
        "--noise", type=non_negative_float, default=0.01, help="position noise (m) when exploring"
    )
    sb.add_argument(
        "--label-noise", type=fraction, default=0.0, help="wrong-label fraction (0 to 1) when exploring"
    )
    sb.add_argument("--seed", type=non_negative_int, default=0, help=SEED_HELP)
    sb.add_argument("--objects", metavar="LAYOUT.txt", help="take the objects from a SpatialLM layout file")
    sb.add_argument("--json", action="store_true", help="print one JSON object")
    sb.set_defaults(run=cmd_ssg_build)
    sr = add_command(
        ssg_sub,
        "render",
        "draw each floor of a scene graph as a PNG",
        "Draw each floor of a scene-graph file as a PNG, optionally against a ground truth.",
        "spatialnav ssg render ssg.json --out pictures --truth houses/scenes/house00003/ground_truth.json",
    )
    sr.add_argument("ssg", metavar="SSG.json")
    sr.add_argument("--out", required=True, metavar="DIR", help="the folder for the PNGs")
    sr.add_argument("--truth", metavar="GT.json", help="draw against this ground truth (or scene graph)")
    sr.set_defaults(run=cmd_ssg_render)
    se = add_command(
        ssg_sub,
        "eval",
        "measure built scene graphs against ground truth",
        "Build the scene graph of every house of a split and score floors, rooms, room types "
        "and objects against the ground truth.",
        "spatialnav ssg eval --data-dir houses --split val_unseen --report pictures",
    )
    se.add_argument(
        "--data-dir",
        type=existing_folder,
        help="a dataset from spatialnav generate (or, with --procthor, the data directory)",
    )
    se.add_argument("--split", default="val_unseen", help="the split (default val_unseen)")
    se.add_argument(
        "--procthor", action="store_true", help="the ProcTHOR houses of the data directory instead"
    )
    se.add_argument(
        "--noise", type=non_negative_float, help="re-explore each house with this position noise (m)"
    )
    se.add_argument(
        "--label-noise", type=fraction, help="re-explore with this fraction (0 to 1) of wrong labels"
    )
    se.add_argument("--points", type=positive_int, help="points per re-explored house (default 200000)")
    se.add_argument("--seed", type=non_negative_int, default=0, help=SEED_HELP)
    se.add_argument("--report", metavar="DIR", help="write a comparison PNG per floor here")
    se.add_argument("--per-house", action="store_true", help="with --json, include each house's report")
    se.add_argument("--quiet", action="store_true", help="no progress bar")
    se.add_argument("--json", action="store_true", help="print one JSON object")
    add_room_classifier_option(se, "how room types are decided")
    se.set_defaults(run=cmd_ssg_eval)

    rd = add_command(
        sub,
        "render",
        "write what the agent observes at every step of an episode",
        "Walk an episode with the shortest-path expert and write the spatial map, the compass "
        "image and the text observations of every step. Needs scenes with meshes: the built-in "
        "houses or a dataset from spatialnav generate.",
        "spatialnav render --env SpatialNav/Synthetic-R2R-v0 --episode 0 --out frames",
    )
    rd.add_argument("--env", required=True, help=ENV_HELP)
    rd.add_argument("--episode", required=True, help="an episode index or instr_id")
    rd.add_argument("--out", required=True, metavar="DIR", help="the folder for the frames")
    rd.add_argument("--split", help=SPLIT_HELP)
    rd.add_argument(
        "--data-dir", type=existing_folder, help="a dataset from spatialnav generate (scenes/ with meshes)"
    )
    add_observe_options(rd, "the observation drawn (default: the preset spatialnav)")
    rd.add_argument("--max-steps", type=positive_int, default=_core.DEFAULT_MAX_STEPS, help=MAX_STEPS_HELP)
    rd.set_defaults(run=cmd_render)

    po = add_command(
        sub,
        "policies",
        "list the registered policies",
        "List the registered policies with what each sees; LLM marks those that ask a model.",
        "spatialnav policies",
    )
    po.set_defaults(run=cmd_policies)

    pr = add_command(
        sub,
        "prompt",
        "write the exact request an LLM policy sends at one step, calling no endpoint",
        "Walk an episode with the shortest-path expert to decision --step and write the request "
        "the LLM policy would send there: request.json (the body as sent), response_format.json, "
        "prompt.md (readable, images linked) and the images as PNG files. Spends nothing.",
        "spatialnav prompt --env SpatialNav/Synthetic-R2R-v0 --episode 0 --step 2 --policy spatialnav "
        "--out prompt",
    )
    pr.add_argument("--env", required=True, help=ENV_HELP)
    pr.add_argument("--episode", required=True, help="an episode index or instr_id")
    pr.add_argument(
        "--step", type=non_negative_int, default=0, help="the decision, 0 = the first (default 0)"
    )
    pr.add_argument("--policy", required=True, help="an LLM policy (spatialnav policies marks them)")
    pr.add_argument("--out", required=True, metavar="DIR", help="the folder for the request")
    pr.add_argument("--split", help=SPLIT_HELP)
    pr.add_argument("--data-dir", type=existing_folder, help=DATA_HELP)
    pr.add_argument("--template-dir", metavar="DIR", help="a prompt template folder to use instead")
    add_observe_options(pr, "what the policy sees (default: its template's setting)")
    pr.add_argument("--max-steps", type=positive_int, default=_core.DEFAULT_MAX_STEPS, help=MAX_STEPS_HELP)
    add_llm_options(pr, run=False)
    pr.set_defaults(run=cmd_prompt)

    be = add_command(
        sub,
        "bench",
        "run a benchmark and print its table",
        "Run a benchmark; each prints a table with a reference measured in the same run.",
        "spatialnav bench discrete --json",
    )
    benches = ["continuous", "discrete", "houses", "llm", "observations", "ssg", "sweep"]
    be.add_argument("what", choices=benches)
    be.add_argument("rest", nargs=argparse.REMAINDER, help="the benchmark's own options (--json, …)")
    be.set_defaults(run=cmd_bench)

    add_sweep_command(sub, add_command)
    add_report_command(sub, add_command)
    return parser


def stdout_is_closed() -> bool:
    """Whether standard output is a pipe whose reader has gone (``spatialnav … | head``): its
    write end then polls as an error. Where poll() is missing (Windows), any broken pipe is
    taken for it."""
    if not hasattr(select, "poll"):
        return True
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        return False  # not a file (captured): the broken pipe was another one
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.run(args)
        # Here, not at exit, so that a closed pipe is caught below like one met mid-output.
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        if not stdout_is_closed():
            raise  # another pipe (a plugin's socket, say): not the reader of our output
        # Python's documented way (the signal module's "Note on SIGPIPE"): point stdout at
        # devnull, so that the flush at exit does not fail again, and leave quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except KeyboardInterrupt as e:
        print(f"spatialnav: {str(e) or 'interrupted'}", file=sys.stderr)
        return 130
    except (_core.SpatialNavError, FileNotFoundError, PermissionError) as e:
        print(f"spatialnav: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

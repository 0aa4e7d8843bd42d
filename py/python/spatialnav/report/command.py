"""``spatialnav report RUN_OR_SWEEP_DIR --out HTML_DIR``: the command.

Design: the command only joins the stages: read the folder (:mod:`.sources`), build the pages
(:mod:`.build`, which chooses the detailed episodes with :mod:`.select` and writes images with
:mod:`.assets`), then print one line with the pages, the size and the time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .build import Options, build_report
from .sources import ReportError, read_source

EXAMPLE = "spatialnav report runs/oracle --out reports/oracle"


def count(text: str) -> int:
    """An argparse type: a count of episodes, 0 or more."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {value}")
    return value


def add_report_command(sub, add_command) -> argparse.ArgumentParser:
    """Adds ``report`` to the command line's subcommands (``add_command`` makes one as the other
    commands are made)."""
    p = add_command(
        sub,
        "report",
        "write a static HTML report of a run or a sweep: every episode, its path and its steps",
        "Writes a folder of HTML pages that opens from disk (no server, nothing fetched): an "
        "index of every episode with its metrics (sortable, filterable), a page per episode with "
        "its path over the floor plan beside the reference path and its steps' telemetry, and "
        "for a bounded set of episodes each step's spatial map, compass image, text observations, "
        "prompt and reply. A sweep's folder gives its tables, plots and a report per cell. Images "
        "are written once each (img/<sha256>.png), shared by every page that shows them.",
        EXAMPLE,
    )
    p.add_argument("source", metavar="RUN_OR_SWEEP_DIR", help="a rollout's or a sweep's --out folder")
    p.add_argument("--out", required=True, metavar="HTML_DIR", help="the report's folder")
    p.add_argument(
        "--failures",
        type=count,
        default=Options.failures,
        metavar="N",
        help="failed episodes that get step images (a seeded draw when more failed; "
        f"default {Options.failures})",
    )
    p.add_argument(
        "--sample",
        type=count,
        default=Options.sample,
        metavar="N",
        help=f"other episodes, drawn with the seed, that get step images too (default {Options.sample})",
    )
    p.add_argument(
        "--steps",
        choices=["chosen", "all"],
        default="chosen",
        help="all: step images for every episode (default: the failures and the sample)",
    )
    p.add_argument(
        "--seed", type=int, default=Options.seed, help=f"the seed of the draws (default {Options.seed})"
    )
    p.add_argument(
        "--data-dir", help="the data directory of runs on the real scans whose run.json names none"
    )
    p.add_argument(
        "--cache",
        metavar="DIR",
        help="the run's LLM response cache (rollout's --cache): the model's replies are read from "
        "it, nothing is sent (default for a sweep: its llm-cache)",
    )
    p.set_defaults(run=cmd_report)
    return p


def cmd_report(args: argparse.Namespace) -> int:
    source = read_source(Path(args.source))
    out = Path(args.out)
    if out.resolve() == Path(args.source).resolve():
        raise ReportError(f"--out {out}: is the folder being reported on; name another")
    options = Options(args.failures, args.sample, args.steps == "all", args.seed, args.data_dir, args.cache)
    done = build_report(source, out, options)
    errors = done["replay_errors"]
    if errors:
        shown = "; ".join(errors[:3]) + ("; …" if len(errors) > 3 else "")
        print(
            f"report: warning: {len(errors)} episodes could not be walked again, their pages have "
            f"no step images: {shown}",
            file=sys.stderr,
        )
    print(
        f"report: {done['pages']} pages, {done['bytes'] / 1e6:.1f} MB ({done['images']} images, "
        f"{done['shared']} reused), {done['seconds']:.1f} s -> {out / 'index.html'}",
        file=sys.stderr,
    )
    return 0


__all__ = ["add_report_command", "cmd_report"]

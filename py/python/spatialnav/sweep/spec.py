"""Sweep specs: a TOML file read into a list of cells, every key checked before anything runs.

Design: a spec is data with one shape. Its ``[base]`` table is one rollout configuration; a
``[grid]`` varies keys over lists of values (their product), and ``[[cells]]`` adds cells of
their own, each over the base. Keys are dotted paths into the configuration
(``observe.radius``, ``policy_config.instruction``, ``sample.n``), so a grid, a cell and
``--set`` all name a key the same way, and an error names the path. This module only reads and
checks the spec's shape; what a key's value means (an observation setting, a policy setting, a
split) is checked where it is resolved (:mod:`.plan`), against Rust's own tables.
"""

from __future__ import annotations

import itertools
import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .. import _core

#: The keys of one cell's configuration that take one value, with what each means.
CELL_KEYS: dict[str, str] = {
    "env": "the env id (e.g. SpatialNav/Synthetic-R2R-v0)",
    "split": "the split (default: builtin for the Synthetic ids, else val_unseen)",
    "data_dir": "the data directory (default: $SPATIALNAV_DATA or --data-dir)",
    "policy": "a registered policy or module:Class",
    "template_dir": "a prompt template folder replacing an LLM policy's own",
    "observe_preset": "an observation preset, applied before observe.*",
    "max_steps": "decisions per episode before it truncates",
    "seed": "the rollout seed (policies' generators)",
    "fallback": "what an LLM policy does on an unusable reply (nearest-heading or stop)",
}

#: The keys under each group (``group.key``); ``None`` means any key (checked where resolved).
GROUP_KEYS: dict[str, dict[str, str] | None] = {
    "observe": None,
    "policy_config": None,
    "sample": {
        "n": "episodes drawn with sample.seed (default: all)",
        "scans": "draw this many scans first, then the episodes from them",
        "seed": "the seed of the draw (default 0)",
        "file": "a file of instr_ids, one per line (instead of n and scans)",
    },
    "llm": {
        "base_url": "the endpoint (OpenAI-compatible, ends in /v1)",
        "model": "the model name",
        "api_key_env": "the NAME of the environment variable holding the key",
        "max_tokens": "the completion cap (default: the prompt template's)",
        "timeout": "seconds per request",
    },
}

#: The spec's own keys (outside ``base``, ``grid`` and ``cells``).
SWEEP_KEYS: dict[str, str] = {
    "title": "what the sweep is, for the tables' header",
    "layout": "the table layout (main-results, smap-baselines, components, radius, visual-format, cells)",
    "reference": "the name of the cell every other is compared with",
    "bootstrap_seed": "the seed of the confidence intervals and paired tests (default 0)",
    "resamples": "bootstrap resamples (default 2000)",
    "concurrency": "LLM requests in flight across all cells (default: --concurrency)",
    "shard_episodes": "split a cell into shards of at most this many episodes (default: by cores)",
}

TABLES = ("base", "grid", "cells")


def is_whole(value: Any, at_least: int) -> bool:
    """Whether ``value`` is a whole number (not a boolean) of at least ``at_least``."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= at_least


class SpecError(_core.SpatialNavError):
    """A spec that cannot run: names the file, the key and what was expected."""


@dataclass
class CellSpec:
    """One cell as the spec writes it: its name (given, or made from the varied values), the
    values of the keys the sweep varies, and its whole configuration as dotted keys."""

    name: str
    varied: dict[str, Any]
    config: dict[str, Any]


@dataclass
class Spec:
    """A read and shape-checked sweep spec."""

    path: Path
    settings: dict[str, Any]
    base: dict[str, Any]
    grid: dict[str, list[Any]]
    cells: list[CellSpec] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"observe": {"radius": 3.84}}`` → ``{"observe.radius": 3.84}``; keys already dotted stay."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and path.split(".")[0] in GROUP_KEYS and "." not in path:
            out.update(flatten(value, f"{path}."))
        else:
            out[path] = value
    return out


def check_key(where: str, key: str) -> None:
    """Fails unless ``key`` is a cell key or ``group.key`` of a known group."""
    if key in CELL_KEYS:
        return
    group, dot, leaf = key.partition(".")
    if dot and group in GROUP_KEYS and leaf:
        allowed = GROUP_KEYS[group]
        if allowed is None or leaf in allowed:
            return
        raise SpecError(f"{where}: unknown key {key!r}: {group}.* takes {', '.join(allowed)}")
    known = [*CELL_KEYS, *(f"{g}.*" for g in GROUP_KEYS)]
    raise SpecError(f"{where}: unknown key {key!r}: a cell takes {', '.join(known)}")


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML or JSON where it parses (numbers, booleans, lists), else the text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_sets(raw: dict[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` over the spec: a sweep key (``layout``), ``grid.KEY`` (a list), or
    else a cell key of the base (``env``, ``observe.radius``)."""
    raw = json.loads(json.dumps(raw))
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SpecError(f"--set {item!r}: expected KEY=VALUE")
        value = parse_value(text)
        if key in SWEEP_KEYS:
            raw[key] = value
        elif key.startswith("grid."):
            inner = key.removeprefix("grid.")
            check_key(f"--set {item}", inner)
            raw.setdefault("grid", {})[inner] = value
        else:
            check_key(f"--set {item}", key)
            base = flatten(raw.get("base", {}))
            base[key] = value
            raw["base"] = base
            # A key fixed from the command line is no longer varied by the grid.
            grid = raw.get("grid", {})
            if key in flatten(grid):
                raw["grid"] = {k: v for k, v in flatten(grid).items() if k != key}
    return raw


def short_name(value: Any) -> str:
    """How a value shows in a cell's made-up name."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, bool):
        return "on" if value else "off"
    return str(value).rsplit("/", 1)[-1] if isinstance(value, str) else json.dumps(value)


def made_name(values: Mapping[str, Any]) -> str:
    """A cell's name from the values it sets: ``radius=3.84,panorama=text``."""
    return ",".join(f"{key.rsplit('.', 1)[-1]}={short_name(v)}" for key, v in values.items())


def read_spec(path: str | Path, sets: Sequence[str] = ()) -> Spec:
    """Reads ``path``, applies ``sets`` and checks every key: unknown keys, empty grids,
    repeated cell names and a reference that is not a cell fail here, naming the file and key."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise SpecError(f"{path}: cannot read the spec: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    raw = apply_sets(raw, sets)
    for key in raw:
        if key not in SWEEP_KEYS and key not in TABLES:
            known = [*SWEEP_KEYS, *(f"[{t}]" for t in TABLES)]
            raise SpecError(f"{path}: unknown key {key!r}: a spec takes {', '.join(known)}")
    settings = {k: raw[k] for k in SWEEP_KEYS if k in raw}
    base = flatten(raw.get("base", {}))
    for key in base:
        check_key(f"{path}: [base]", key)
    grid_raw = flatten(raw.get("grid", {}))
    grid: dict[str, list[Any]] = {}
    for key, values in grid_raw.items():
        check_key(f"{path}: [grid]", key)
        if not isinstance(values, list):
            raise SpecError(f"{path}: [grid] {key} = {values!r}: expected a list of values")
        if not values:
            raise SpecError(f"{path}: [grid] {key} is empty: expected at least one value")
        grid[key] = values
    explicit = raw.get("cells", [])
    if not isinstance(explicit, list) or not all(isinstance(c, Mapping) for c in explicit):
        raise SpecError(f"{path}: cells: expected [[cells]] tables")
    if "cells" in raw and not explicit:
        raise SpecError(f"{path}: [[cells]] is empty: expected at least one cell")
    cells: list[CellSpec] = []
    combos = (
        [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())] if grid else []
    )
    for combo in combos:
        cells.append(CellSpec(made_name(combo), dict(combo), {**base, **combo}))
    for k, table in enumerate(explicit):
        table = dict(table)
        name = table.pop("name", None)
        over = flatten(table)
        for key in over:
            check_key(f"{path}: cells[{k}]", key)
        if name is not None and not isinstance(name, str):
            raise SpecError(f"{path}: cells[{k}].name = {name!r}: expected a string")
        cells.append(CellSpec(name or made_name(over) or f"cell{k}", dict(over), {**base, **over}))
    if not cells:
        cells.append(CellSpec("base", {}, dict(base)))
    # A key any cell sets is varied for every cell, in one order: the others show the base's
    # value.
    varied: list[str] = []
    for cell in cells:
        varied += [k for k in cell.varied if k not in varied]
    for cell in cells:
        cell.varied = {k: cell.config.get(k) for k in varied}
    names = [c.name for c in cells]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SpecError(f"{path}: cell names repeat: {', '.join(repeated)}; give each [[cells]] a name")
    reference = settings.get("reference")
    if reference is not None and reference not in names:
        raise SpecError(f"{path}: reference = {reference!r} is not a cell: the cells are {', '.join(names)}")
    for key, check in (("bootstrap_seed", 0), ("resamples", 1), ("concurrency", 1), ("shard_episodes", 1)):
        value = settings.get(key)
        if value is not None and not is_whole(value, check):
            raise SpecError(f"{path}: {key} = {value!r}: expected a whole number of at least {check}")
    return Spec(path, settings, base, grid, cells, raw)

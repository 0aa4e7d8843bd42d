"""A spec's cells resolved into complete rollout configurations, checked before anything runs.

Design: resolution is the one place a sweep's settings meet the package's own tables. Each cell
opens its world (shared between cells), loads its policy as ``rollout`` loads it
(:mod:`spatialnav.rollout_setup`), resolves its observation through Rust
(``_core.resolve_observation``), checks that its scans can give it, draws its episodes
(``_core.sample_episodes``) and builds its identity as ``rollout`` builds a run's. The cell's
name on disk is the hash of that identity, so a rerun of the same spec finds its cells, and a
changed setting makes a new one. Everything a cell needs to run again in another process (a Ray
worker) is plain data in :class:`Cell`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import _core
from ..registration import CONTINUOUS_ENV_IDS, ENV_IDS
from ..rollout_setup import (
    continuous_world_of,
    llm_policy_names,
    load_policy,
    open_env_world,
    own_settings,
    reads_observations,
    rollout_identity,
)
from ..spaces import check_scenes
from .spec import CELL_KEYS, Spec, SpecError, is_whole


@dataclass
class Options:
    """What the command line gives a sweep: it fills in what the spec leaves out."""

    llm_base_url: str | None = None
    llm_model: str | None = None
    llm_api_key_env: str | None = None
    data_dir: str | None = None


@dataclass
class Cell:
    """One resolved cell: plain data, enough to run it in any process."""

    name: str
    varied: dict[str, Any]
    env: str
    task: str
    continuous: bool
    waypoints: bool
    split: str
    data_dir: str | None
    data_source: str
    policy: str
    policy_config: dict[str, Any]
    template_dir: str | None
    observation: dict[str, Any] | None
    seen: dict[str, Any]
    max_steps: int
    seed: int
    fallback: str
    instr_ids: list[str]
    llm: dict[str, Any] | None
    identity: dict[str, Any]
    hash: str
    prompt: dict[str, Any] | None = None

    @property
    def dirname(self) -> str:
        """The cell's folder under ``cells/``: a readable name and the identity's hash."""
        readable = "".join(ch if ch.isalnum() or ch in "=,.-_" else "-" for ch in self.name)[:60]
        return f"{readable}--{self.hash[:12]}"


def canonical(value: Any) -> str:
    """JSON with sorted keys: equal configurations give equal bytes and equal hashes."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


class Worlds:
    """The worlds of a sweep, opened once for all cells that share an env, split, data
    directory and step limit (from any thread)."""

    def __init__(self) -> None:
        self._open: dict[tuple, Any] = {}
        self._lock = threading.Lock()

    def get(self, env: str, split: str | None, data_dir: str | None, max_steps: int):
        """The world and its task."""
        key = (env, split, data_dir, max_steps)
        # Held while a world builds: a build already uses every core, and two threads asking
        # for one world must not build it twice.
        with self._lock:
            if key not in self._open:
                self._open[key] = self._make(env, split, data_dir, max_steps)
            return self._open[key]

    @staticmethod
    def _make(env: str, split: str | None, data_dir: str | None, max_steps: int):
        continuous = CONTINUOUS_ENV_IDS.get(env)
        if continuous is not None:
            args = argparse.Namespace(env=env, split=split, data_dir=data_dir)
            return continuous_world_of(args, continuous), continuous["task"]
        return open_env_world(env, split, data_dir, max_steps)


#: The worlds of this process: resolution opens them, and the shards run here (the local
#: scheduler's) use the same ones instead of building them again.
WORLDS = Worlds()


def _observe_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def read_ids(path: Path, where: str) -> list[str]:
    """A sample file: one instr_id per line; blank lines and ``#`` comments are skipped."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as e:
        raise SpecError(f"{where}: sample.file {path}: {e.strerror}") from None
    ids = [line.strip() for line in lines if line.strip() and not line.lstrip().startswith("#")]
    if not ids:
        raise SpecError(f"{where}: sample.file {path} lists no instr_id")
    return ids


def resolve_cell(spec: Spec, index: int, options: Options, worlds: Worlds) -> Cell:
    """Cell ``index`` of ``spec`` resolved and checked; every error names the spec and cell."""
    cs = spec.cells[index]
    where = f"{spec.path}: cell {cs.name!r}"
    c = dict(cs.config)
    group = {
        g: {k.split(".", 1)[1]: v for k, v in c.items() if k.startswith(f"{g}.")}
        for g in ("observe", "policy_config", "sample", "llm")
    }
    env = c.get("env")
    if env is None:
        raise SpecError(f"{where}: no env: set env in [base] or the cell (e.g. SpatialNav/Synthetic-R2R-v0)")
    if env not in ENV_IDS and env not in CONTINUOUS_ENV_IDS:
        known = ", ".join([*ENV_IDS, *CONTINUOUS_ENV_IDS])
        raise SpecError(f"{where}: env {env!r}: expected one of {known}")
    policy_spec = c.get("policy")
    if not isinstance(policy_spec, str):
        raise SpecError(f"{where}: no policy: set policy in [base] or the cell (see spatialnav policies)")
    data_dir = c.get("data_dir") or options.data_dir
    if data_dir is not None:
        data_dir = str(Path(data_dir).expanduser().resolve())
    max_steps = c.get("max_steps", _core.DEFAULT_MAX_STEPS)
    if not is_whole(max_steps, 1):
        raise SpecError(f"{where}: max_steps = {max_steps!r}: expected a whole number of at least 1")
    seed = c.get("seed", 0)
    if not is_whole(seed, 0):
        raise SpecError(f"{where}: seed = {seed!r}: expected a whole number of at least 0")
    fallback = c.get("fallback", "nearest-heading")
    if fallback not in ("nearest-heading", "stop"):
        raise SpecError(f"{where}: fallback = {fallback!r}: expected nearest-heading or stop")
    config = dict(group["policy_config"])
    template_dir = c.get("template_dir")
    if template_dir is not None:
        config["template_dir"] = str(Path(template_dir).expanduser().resolve())
    try:
        policy = load_policy(policy_spec, config)
        world, task = worlds.get(env, c.get("split"), data_dir, max_steps)
    except _core.SpatialNavError as e:
        raise SpecError(f"{where}: {e}") from None
    continuous = env in CONTINUOUS_ENV_IDS
    template = config.get("template_dir") if isinstance(policy, str) else None
    settings = own_settings(policy, config) or None
    # A policy's own settings may change what it sees (grounding's scene_graph).
    declared = _core.policy_observation(policy, template, settings)
    resolved_settings = {}
    if isinstance(policy, str):
        resolved_settings = _core.resolve_policy_settings(policy_spec, settings)
    observation = None
    if group["observe"] or c.get("observe_preset"):
        if not reads_observations(policy):
            keys = ", ".join([*(f"observe.{k}" for k in group["observe"]), "observe_preset"][:3])
            raise SpecError(
                f"{where}: policy {policy_spec} sees no observation, so {keys} would change nothing"
            )
        overrides = [f"{k}={_observe_text(v)}" for k, v in group["observe"].items()]
        try:
            observation = _core.resolve_observation(declared, c.get("observe_preset"), overrides)
        except _core.SpatialNavError as e:
            raise SpecError(f"{where}: observe: {e}") from None
    seen = observation if observation is not None else declared
    if not continuous and reads_observations(policy):
        try:
            check_scenes(world, f"{where}: policy {policy_spec}", seen)
        except _core.SpatialNavError as e:
            raise SpecError(str(e)) from None
    instr_ids = sample_ids(world, group["sample"], where, spec.path.parent)
    llm = resolve_llm(policy, policy_spec, group["llm"], options, where)
    max_tokens = _core.policy_max_tokens(policy, (llm or {}).get("max_tokens"), template)
    if llm is not None:
        llm["max_tokens"] = max_tokens
    source = world.data_source
    identity = rollout_identity(
        env,
        policy_spec,
        policy,
        config,
        None if continuous else max_steps,
        llm["model"] if llm else None,
        max_tokens,
        fallback,
        source if continuous else None,
    )
    cell_identity = {
        **identity,
        "split": world.split,
        "data_source": source,
        "seed": seed,
        "observation": seen,
        "instr_ids_sha256": hashlib.sha256("\n".join(instr_ids).encode()).hexdigest(),
        "llm_base_url": llm["base_url"] if llm else None,
    }
    try:
        prompt = _core.prompt_template(policy, template, seen) if isinstance(policy, str) else None
    except _core.SpatialNavError as e:
        raise SpecError(f"{where}: policy {policy_spec}: {e}") from None
    if prompt is not None:
        cell_identity["prompt_sha256"] = prompt["sha256"]
    varied = {}
    for key in cs.varied:
        if key.startswith("observe."):
            varied[key] = seen.get(key.split(".", 1)[1])
        elif key.startswith("policy_config.") and key.split(".", 1)[1] in resolved_settings:
            varied[key] = resolved_settings[key.split(".", 1)[1]]
        elif key == "split":
            varied[key] = world.split
        else:
            varied[key] = cs.config.get(key)
    return Cell(
        name=cs.name,
        varied=varied,
        env=env,
        task=task,
        continuous=continuous,
        waypoints=bool(continuous and CONTINUOUS_ENV_IDS[env]["waypoints"]),
        split=world.split,
        data_dir=data_dir,
        data_source=source,
        policy=policy_spec,
        policy_config=config,
        template_dir=template,
        observation=observation,
        seen=seen,
        max_steps=max_steps,
        seed=seed,
        fallback=fallback,
        instr_ids=instr_ids,
        llm=llm,
        identity=cell_identity,
        hash=hashlib.sha256(canonical(cell_identity).encode()).hexdigest(),
        prompt=prompt,
    )


def sample_ids(world, sample: Mapping[str, Any], where: str, spec_dir: Path) -> list[str]:
    """The cell's episodes: a file of ids (checked against the split), or a seeded draw."""
    if "file" in sample:
        if "n" in sample or "scans" in sample:
            raise SpecError(f"{where}: sample.file lists the episodes: leave sample.n and sample.scans out")
        path = Path(sample["file"])
        path = path if path.is_absolute() else spec_dir / path
        ids = read_ids(path, where)
        every = _core.sample_episodes(world)
        known = set(every)
        for number, instr_id in enumerate(ids, start=1):
            if instr_id not in known:
                raise SpecError(
                    f"{where}: sample.file {path}: {instr_id!r} (entry {number}) is not an episode of "
                    f"{world.split} ({len(every)} episodes)"
                )
        order = {instr_id: k for k, instr_id in enumerate(every)}
        return sorted(set(ids), key=order.__getitem__)
    for key in ("n", "scans", "seed"):
        value = sample.get(key)
        if value is not None and not is_whole(value, 0):
            raise SpecError(f"{where}: sample.{key} = {value!r}: expected a whole number")
    try:
        return _core.sample_episodes(world, sample.get("n"), sample.get("scans"), sample.get("seed", 0))
    except _core.SpatialNavError as e:
        raise SpecError(f"{where}: sample: {e}") from None


def resolve_llm(policy, policy_spec: str, llm: Mapping[str, Any], options: Options, where: str):
    """The endpoint settings of a cell whose policy asks an LLM (None for one that does not):
    the spec's, else the command line's, else the environment's; an LLM policy without an
    endpoint or a model fails here."""
    asks = isinstance(policy, str) and policy in llm_policy_names()
    given = bool(llm) or options.llm_base_url or options.llm_model
    if not asks and not (given and not isinstance(policy, str)):
        return None
    base_url = llm.get("base_url") or options.llm_base_url or os.environ.get("OPENAI_BASE_URL")
    model = llm.get("model") or options.llm_model or os.environ.get("SPATIALNAV_LLM_MODEL")
    if not base_url:
        raise SpecError(
            f"{where}: policy {policy_spec} asks an LLM, but no endpoint is given: set llm.base_url "
            "in the spec, or --llm-base-url (or OPENAI_BASE_URL)"
        )
    if not model:
        raise SpecError(
            f"{where}: policy {policy_spec} asks an LLM, but no model is named: set llm.model in the "
            "spec, or --llm-model (or SPATIALNAV_LLM_MODEL)"
        )
    return {
        "base_url": base_url,
        "model": model,
        "api_key_env": llm.get("api_key_env") or options.llm_api_key_env,
        "max_tokens": llm.get("max_tokens"),
        "timeout": llm.get("timeout"),
    }


def resolve(spec: Spec, options: Options) -> list[Cell]:
    """Every cell of ``spec``, resolved; the first problem stops it, naming its cell and key."""
    worlds = WORLDS
    cells = [resolve_cell(spec, k, options, worlds) for k in range(len(spec.cells))]
    seen: dict[str, str] = {}
    for cell in cells:
        if cell.hash in seen:
            raise SpecError(
                f"{spec.path}: cells {seen[cell.hash]!r} and {cell.name!r} are the same run "
                "(every resolved setting is equal): remove one"
            )
        seen[cell.hash] = cell.name
    return cells


__all__ = ["CELL_KEYS", "WORLDS", "Cell", "Options", "Worlds", "canonical", "resolve", "resolve_cell"]

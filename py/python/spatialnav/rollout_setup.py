"""What every run of a policy sets up before the runner takes over: the world of an env id,
the policy (a registered name or a ``module:Class`` plugin), its LLM client, and what a run
sees. The ``rollout`` command and sweeps both build their runs from here, so a sweep's cell is
the same run ``rollout`` makes from the same settings.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import importlib
import inspect
import os
import pathlib
import re
import signal
import sys
from collections.abc import Iterator

from spatialnav import _core
from spatialnav.registration import env_kwargs
from spatialnav.spaces import open_world


def open_env_world(env: str, split: str | None, data_dir: str | None, max_steps: int):
    """The world an env id runs, with the task it runs."""
    kwargs = env_kwargs(env)
    return open_world(None, kwargs["task"], split, data_dir, max_steps, kwargs["source"]), kwargs["task"]


def check_template_dir(option: str, folder) -> None:
    """Fails, naming ``option``, unless ``folder`` is a folder (of prompt templates)."""
    what = "a folder of prompt templates (a copy of policies/prompts/<policy>/<version>/)"
    if not isinstance(folder, str) or not os.path.isdir(folder):
        missing = isinstance(folder, str) and not os.path.exists(folder)
        state = "does not exist" if missing else "is not a folder"
        raise _core.SpatialNavError(f"{option}={folder}: {folder} {state}; expected {what}")


def llm_policy_names() -> list[str]:
    """The registered policies that ask an LLM."""
    return [name for name, _, needs_llm in _core.policy_names() if needs_llm]


def own_settings(policy, config: dict) -> dict | None:
    """The part of ``--policy-config`` that is a registered policy's own settings (all of it
    but an LLM policy's ``template_dir``); None for a Python class, whose config is its keyword
    arguments."""
    if not isinstance(policy, str):
        return None
    return {k: v for k, v in config.items() if k != "template_dir" or policy not in llm_policy_names()}


def load_policy(spec: str, config: dict | None = None):
    """A registered policy name, or for ``module:Class`` the Python class (with ``config`` bound
    as its keyword arguments), which the runner calls once per episode. Modules are imported as
    ``python -m`` does: the current directory first, then ``sys.path``. A Python policy has
    ``act(obs)`` and optionally ``reset(obs)``, ``observation`` and ``privileged``. A registered
    policy's ``config`` is its own settings (checked by Rust, see ``spatialnav policies``) and,
    for an LLM policy, ``template_dir``."""
    config = config or {}
    if ":" not in spec:
        known = [name for name, _, _ in _core.policy_names()]
        if spec not in known:
            raise _core.SpatialNavError(
                f"unknown policy {spec!r}: known policies are {', '.join(known)}, or module:Class"
            )
        if _core.policy_settings(spec):
            try:
                _core.resolve_policy_settings(spec, own_settings(spec, config))
            except _core.SpatialNavError as e:
                raise _core.SpatialNavError(f"--policy-config: {e}") from None
        allowed = {"template_dir"} if spec in llm_policy_names() else set()
        unknown = sorted(set(config) - allowed)
        if unknown and not _core.policy_settings(spec):
            takes = "takes only template_dir=DIR" if allowed else "takes no --policy-config"
            raise _core.SpatialNavError(
                f"--policy {spec} {takes} (got {', '.join(unknown)}); "
                "--policy-config is for module:Class policies"
            )
        if "template_dir" in config:
            check_template_dir("--policy-config template_dir", config["template_dir"])
        return spec
    module_name, _, attr = spec.partition(":")
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name != module_name.split(".")[0] and e.name != module_name:
            raise  # the plugin itself imports something missing: show where
        raise _core.SpatialNavError(
            f"cannot import {module_name!r} for --policy {spec}: no such module in the current "
            f"directory ({cwd}) or on sys.path"
        ) from None
    cls = getattr(module, attr, None)
    if cls is None:
        raise _core.SpatialNavError(f"--policy {spec}: module {module_name!r} has no {attr!r}")
    if not callable(getattr(cls, "act", None)):
        raise _core.SpatialNavError(f"--policy {spec}: {attr} has no act(obs) method")
    try:
        inspect.signature(cls).bind(**config)
    except TypeError as e:
        raise _core.SpatialNavError(f"--policy {spec}: cannot construct it with {config}: {e}") from None
    except ValueError:
        pass  # no readable signature: let the call itself say what is wrong
    if not isinstance(cls, type):
        raise _core.SpatialNavError(f"--policy {spec}: expected a class, not {type(cls).__name__}")
    if not config:
        return cls
    factory = functools.partial(cls, **config)
    # The runner reads what the class declares from the factory it calls.
    for name in ("observation", "privileged", "__name__"):
        if hasattr(cls, name):
            setattr(factory, name, getattr(cls, name))
    return factory


def llm_client(args: argparse.Namespace, required: bool, preview: bool = False, in_flight_of=None):
    """The LLM client of a run from the --llm-* options and the environment, checked before
    any episode starts: the endpoint answers (unless every reply may come from the cache),
    takes the key and serves the model. ``None`` when the policy asks no LLM: a registered
    policy that asks none gets no client (the options given are named in one warning, and
    nothing touches the network); a ``module:Class`` policy gets one when an option was
    given, since it may use the run's client settings. ``in_flight_of`` is a client whose bound
    on requests in flight this one shares (a sweep's cells)."""
    client_options = ("llm_base_url", "llm_model", "llm_api_key_env", "cache")
    options = (*client_options[:3], "llm_timeout", "llm_max_tokens", "cache", "replay")
    given = [f"--{k.replace('_', '-')}" for k in options if getattr(args, k, None)]
    if not required and ":" not in getattr(args, "policy", ""):
        if given:
            print(
                f"spatialnav: warning: --policy {args.policy} asks no LLM: {', '.join(given)} ignored",
                file=sys.stderr,
            )
        return None
    if not required and not any(getattr(args, k, None) for k in client_options):
        return None
    model = args.llm_model or os.environ.get("SPATIALNAV_LLM_MODEL")
    if not model:
        if not preview:
            raise _core.SpatialNavError(
                f"--policy {args.policy} asks an LLM: name the model with --llm-model or SPATIALNAV_LLM_MODEL"
            )
        model = "unset"
    key_env = args.llm_api_key_env
    if key_env and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key_env):
        # Not echoed: it may be the key itself.
        raise _core.SpatialNavError(
            "--llm-api-key-env takes the NAME of the environment variable that holds the key "
            "(e.g. OPENAI_API_KEY), not the key; what was given is not shown"
        )
    if key_env and not preview and not os.environ.get(key_env):
        raise _core.SpatialNavError(
            f"--llm-api-key-env {key_env}: the environment variable {key_env} is not set"
        )
    replay = getattr(args, "replay", False)
    cache = getattr(args, "cache", None)
    if replay and not cache:
        raise _core.SpatialNavError("--replay answers from the cache: give --cache DIR too")
    client = _core.LlmClient(
        model=model,
        base_url=args.llm_base_url,
        api_key_env=key_env,
        timeout=getattr(args, "llm_timeout", None),
        max_completion_tokens=getattr(args, "llm_max_tokens", None),
        max_tokens=getattr(args, "llm_max_tokens", None),
        max_in_flight=max(getattr(args, "concurrency", 1), 1),
        cache=cache,
        replay=replay,
        in_flight_of=in_flight_of,
    )
    filled = cache is not None and os.path.isdir(cache) and any(os.scandir(cache))
    if not preview and not replay and not filled:
        # A run whose replies may all be cached starts without touching the endpoint; a
        # missing reply then reaches the endpoint, and its errors name it the same way.
        client.check()
    return client


def folder_sha256(folder: str) -> str:
    """The SHA-256 of a folder's files (names and bytes, in name order)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in pathlib.Path(folder).iterdir() if p.is_file()):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def observation_is_needed(settings: dict) -> bool:
    """Whether settings ask for a picture or a text the scenes must give (the explored scene
    alone can do with the navigation graph); Rust's shapes of the settings say which."""
    shapes = _core.observation_shapes(settings)
    return bool(shapes["images"] or shapes["texts"])


def reads_observations(policy) -> bool:
    """Whether a policy sees observations at all: a Python class always may; a registered
    policy when it declares a component (the LLM policies) or the explored scene
    (``grounding``)."""
    if not isinstance(policy, str):
        return True
    settings = _core.policy_observation(policy)
    return observation_is_needed(settings) or settings["scene_graph"] != "off"


def continuous_world_of(args: argparse.Namespace, kwargs: dict):
    """The continuous world a continuous id runs: the built-in houses, or a data directory's
    R2R-CE or RxR-CE files with their scenes' meshes."""
    from spatialnav.continuous_env import continuous_world

    if kwargs.get("source") == "data":
        data_dir = args.data_dir or _core.default_data_dir()
        if data_dir is None:
            folder = kwargs["task"].replace("-", "_")
            raise _core.SpatialNavError(f"{args.env} reads {folder}/ files: give --data-dir")
        return _core.ContinuousWorld.open(data_dir, args.split or "val_unseen", kwargs["task"])
    if args.split not in (None, _core.BUILTIN_SPLIT) or args.data_dir:
        data_id = args.env.replace("Synthetic-", "")
        raise _core.SpatialNavError(
            f"{args.env} runs the built-in houses only (split {_core.BUILTIN_SPLIT}, no --data-dir); "
            f"{data_id} reads a data directory"
        )
    return continuous_world(kwargs["task"])


def rollout_identity(
    env: str,
    policy_spec: str,
    policy,
    config: dict,
    max_steps: int | None,
    llm_model: str | None,
    llm_max_tokens: int | None,
    fallback: str,
    data_source: str | None = None,
) -> dict:
    """What a run is, beyond what the runner adds itself (the task, split, seed, episodes and
    observation): what must match for a run to resume in the same folder. ``max_steps`` is
    None in continuous space (its episodes end by the simulator's own limit); ``data_source``
    is given there (the graph's world reports its own)."""
    identity = {
        "env": env,
        "policy": policy_spec,
        "policy_config": config,
        "max_steps": max_steps,
        "llm_model": llm_model,
        "llm_max_tokens": _core.policy_max_tokens(policy, llm_max_tokens, config.get("template_dir")),
        "fallback": fallback,
    }
    if data_source is not None:
        identity["data_source"] = data_source
    if isinstance(policy, str) and config.get("template_dir"):
        # An edited prompt folder is a different run: its contents are part of the identity.
        identity["template_sha256"] = folder_sha256(config["template_dir"])
    return identity


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(f"stopped by signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Ctrl-C and SIGTERM raise KeyboardInterrupt while the block runs, even when the process
    was started with SIGINT ignored (as background jobs of a shell are)."""
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, _interrupt)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

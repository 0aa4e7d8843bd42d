"""Sweeps on Ray (``spatialnav sweep … --ray auto|local|ADDRESS``, the optional ``ray`` extra).

Design: Ray gets one task per shard, and a task is :func:`.run.run_shard`, the function the
local scheduler calls, so a Ray run writes the same records into the same kind of folders and
the tables (built from the records alone) are the same bytes. The sweep's folder must be a path
every node sees (a shared file system): a shard's rollout streams its ``episodes.jsonl`` there,
so when a worker dies Ray runs its task again and the runner resumes the shard from what was
written, running each episode once. LLM replies are shared the same way, through ``--cache`` on
the shared path; scene assets and rendered views are shared within each worker process.
"""

from __future__ import annotations

from .. import _core
from .run import Progress, Shard, run_shard

#: A task whose worker died is run again this many times before the sweep fails.
MAX_RETRIES = 3


def connect(address: str):
    """The Ray module, connected: to the cluster already initialised in this process, else to
    ``address`` (``auto``: the running cluster; ``local``: a new one on this machine)."""
    try:
        import ray
    except ImportError:
        raise _core.SpatialNavError("--ray needs Ray: pip install 'spatialnav[ray]'") from None
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False}
        if address == "local":
            ray.init(**kwargs)
        else:
            try:
                ray.init(address=address, **kwargs)
            except ConnectionError as e:
                raise _core.SpatialNavError(
                    f"--ray {address}: no Ray cluster answers ({e}); start one with `ray start --head`, "
                    "or use --ray local"
                ) from None
    return ray


def run_ray(shards: list[Shard], address: str, cache: str | None, concurrency: int) -> None:
    """Runs every shard as a Ray task and waits for all, drawing the sweep's progress. The
    bound on LLM requests in flight is split between the LLM shards that can run at once, so
    the cluster as a whole keeps it."""
    ray = connect(address)
    llm_shards = [s for s in shards if s.cell.llm is not None]
    slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
    per_task = max(1, concurrency // max(1, min(len(llm_shards), slots)))
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(run_shard)
    refs = [task.remote(s, cache, per_task if s.cell.llm is not None else 1) for s in shards]
    progress = Progress(shards)
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=len(pending), timeout=0.5)
            for ref in done:
                ray.get(ref)
            progress.show()
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
    progress.show(final=True)

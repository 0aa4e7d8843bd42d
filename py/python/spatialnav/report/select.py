"""Which episodes get step images: a bounded, seeded choice.

Design: every episode gets its page and metrics, but a step's images and prompt are replayed
only for a bounded set, so a report of thousands of episodes stays small: the failures (up to
``failures``, a seeded draw when there are more, since failures are what one reads a report
for), plus a seeded sample of ``sample`` of the rest (successes and failures left over).
``--steps all`` chooses every episode. The draw depends only on the seed and the set of
instr_ids (sorted first), never on the order the runner finished episodes in.
"""

from __future__ import annotations

import random
from collections.abc import Iterable
from typing import Any


def succeeded(record: dict[str, Any]) -> bool:
    """Whether an episode succeeded: its score's ``SR`` (the success every task scores)."""
    return bool((record.get("score") or {}).get("SR"))


def choose_detailed(
    records: Iterable[dict[str, Any]], failures: int, sample: int, every: bool, seed: int
) -> set[str]:
    """The instr_ids whose steps are replayed with images: all when ``every``; else up to
    ``failures`` failed episodes and ``sample`` of the others, each drawn with ``seed``."""
    ids = sorted({r["instr_id"] for r in records})
    if every:
        return set(ids)
    by_id = {r["instr_id"]: r for r in records}
    failed = [i for i in ids if not succeeded(by_id[i])]
    rng = random.Random(seed)
    chosen = set(failed if len(failed) <= failures else rng.sample(failed, failures))
    rest = [i for i in ids if i not in chosen]
    chosen |= set(rest if len(rest) <= sample else rng.sample(rest, sample))
    return chosen


__all__ = ["choose_detailed", "succeeded"]

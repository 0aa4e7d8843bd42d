"""Seeded statistics over per-episode values: percentile bootstrap intervals and paired tests.

Design: everything here is a pure function of the values as a multiset and an explicit seed, so a
table is reproducible byte for byte. The values are sorted before any resampling (pairs are sorted
as pairs), which makes the result independent of the order the episodes arrive in (the runner
writes them as they finish); the caller's job is only to pass the same episodes. Resampling uses
numpy's PCG64 generator seeded with the given seed, drawing episode indices in blocks so that a
large split does not need ``resamples × n`` indices at once; the draws are the same whatever the
block size.

Empty input gives NaN rather than an exception: the caller (:mod:`.tables`) knows which cell or
pair was empty and raises the error that names it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from fractions import Fraction

import numpy as np

DEFAULT_RESAMPLES = 2000
"""Bootstrap resamples when none are given."""

DEFAULT_LEVEL = 0.95
"""Coverage of an interval when none is given."""

_BLOCK_ELEMENTS = 1 << 22
"""At most this many indices are drawn at once (32 MiB of int64)."""


def _as_vector(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise ValueError(f"{what} must be one-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite numbers, got {array[~np.isfinite(array)][:3].tolist()}")
    return array


def _index_blocks(n: int, seed: int, resamples: int) -> Iterator[tuple[slice, np.ndarray]]:
    """The bootstrap resamples of ``n`` episodes as index arrays, a block of rows at a time: each
    block is ``(the rows it fills, indices of shape (rows, n))``."""
    rng = np.random.Generator(np.random.PCG64(seed))
    rows = max(1, _BLOCK_ELEMENTS // n)
    for start in range(0, resamples, rows):
        stop = min(resamples, start + rows)
        # Drawing a block of rows consumes the generator exactly as one big draw would.
        yield slice(start, stop), rng.integers(0, n, size=(stop - start, n))


def _resampled_means(values: np.ndarray, seed: int, resamples: int) -> np.ndarray:
    """The mean of each of ``resamples`` bootstrap resamples (with replacement) of ``values``."""
    means = np.empty(resamples, dtype=np.float64)
    for rows, indices in _index_blocks(len(values), seed, resamples):
        means[rows] = values[indices].mean(axis=1)
    return means


def _check_resampling(resamples: int, level: float | None = None) -> None:
    if resamples < 1:
        raise ValueError(f"resamples must be at least 1, got {resamples}")
    if level is not None and not 0.0 < level < 1.0:
        raise ValueError(f"level must be between 0 and 1 (exclusive), got {level}")


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    seed: int,
    resamples: int = DEFAULT_RESAMPLES,
    level: float = DEFAULT_LEVEL,
) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``values`` (one value per episode).

    Draws ``resamples`` resamples of the episodes with replacement (PCG64 seeded with ``seed``)
    and returns the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of their means (numpy's
    default linear interpolation). The same values and seed give the same interval in any order;
    no values give ``(nan, nan)``.
    """
    _check_resampling(resamples, level)
    array = np.sort(_as_vector(values, "values"))
    if len(array) == 0:
        return (math.nan, math.nan)
    means = _resampled_means(array, seed, resamples)
    lo, hi = np.quantile(means, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return (float(lo), float(hi))


def mcnemar_exact_p(a_only: int, b_only: int) -> float:
    """The two-sided exact McNemar p-value from the discordant pairs: ``a_only`` episodes that
    succeeded under a only and ``b_only`` under b only.

    Under the null each discordant pair goes either way with probability 1/2, so with
    ``m = a_only + b_only`` and ``k = min(a_only, b_only)``, ``p = min(1, 2 · Σ_{i≤k} C(m, i) / 2^m)``,
    computed in exact rational arithmetic. No discordant pairs give p = 1.
    """
    if a_only < 0 or b_only < 0:
        raise ValueError(f"discordant counts must be non-negative, got {a_only} and {b_only}")
    m = a_only + b_only
    if m == 0:
        return 1.0
    tail = sum(math.comb(m, i) for i in range(min(a_only, b_only) + 1))
    return float(min(Fraction(1), Fraction(2 * tail, 2**m)))


def paired_test(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    seed: int,
    binary: bool,
    resamples: int = DEFAULT_RESAMPLES,
) -> tuple[float, float]:
    """``(delta, p)`` for two aligned arrays over the same episodes (``a[i]`` and ``b[i]`` are one
    episode): ``delta = mean(a) - mean(b)`` and a two-sided p-value for "no difference".

    - ``binary`` (0/1 values such as SR, OSR): exact McNemar over the discordant pairs
      (:func:`mcnemar_exact_p`); no discordant pairs give p = 1.
    - otherwise: paired bootstrap of the mean difference. The per-episode differences
      ``d = a - b`` are resampled ``resamples`` times (PCG64 seeded with ``seed``);
      ``p = min(1, 2 · min(share of resampled means ≤ 0, share ≥ 0))``. All-zero differences give
      p = 1; p = 0 means no resample reached zero, i.e. p < 1 / resamples.

    No episodes give ``(nan, nan)``.
    """
    _check_resampling(resamples)
    x = _as_vector(a, "a")
    y = _as_vector(b, "b")
    if len(x) != len(y):
        raise ValueError(f"a paired test needs aligned arrays, got {len(x)} and {len(y)} values")
    if len(x) == 0:
        return (math.nan, math.nan)
    delta = float(x.mean() - y.mean())
    if binary:
        for name, array in (("a", x), ("b", y)):
            if not np.all((array == 0.0) | (array == 1.0)):
                bad = array[(array != 0.0) & (array != 1.0)][:3].tolist()
                raise ValueError(f"a binary paired test needs 0/1 values, {name} has {bad}")
        a_only = int(np.sum((x == 1.0) & (y == 0.0)))
        b_only = int(np.sum((x == 0.0) & (y == 1.0)))
        return (delta, mcnemar_exact_p(a_only, b_only))
    differences = np.sort(x - y)
    means = _resampled_means(differences, seed, resamples)
    share_le = float(np.mean(means <= 0.0))
    share_ge = float(np.mean(means >= 0.0))
    return (delta, min(1.0, 2.0 * min(share_le, share_ge)))


def bootstrap_ratio_ci(
    numerators: Sequence[float] | np.ndarray,
    denominators: Sequence[float] | np.ndarray,
    seed: int,
    resamples: int = DEFAULT_RESAMPLES,
    level: float = DEFAULT_LEVEL,
) -> tuple[float, float]:
    """The percentile bootstrap interval of ``Σ numerators / Σ denominators`` with episodes as
    the resampled unit (one numerator and one denominator per episode), for pooled per-step means
    such as image bytes per step: an episode's steps stay together in every resample.

    Seeded and order-independent like :func:`bootstrap_ci` (pairs are sorted as pairs); a
    resample whose denominators sum to zero counts as 0. No episodes give ``(nan, nan)``.
    """
    _check_resampling(resamples, level)
    num = _as_vector(numerators, "numerators")
    den = _as_vector(denominators, "denominators")
    if len(num) != len(den):
        raise ValueError(f"a ratio needs one denominator per numerator, got {len(num)} and {len(den)}")
    if len(num) == 0:
        return (math.nan, math.nan)
    order = np.lexsort((den, num))
    num, den = num[order], den[order]
    ratios = np.empty(resamples, dtype=np.float64)
    for rows, indices in _index_blocks(len(num), seed, resamples):
        top, bottom = num[indices].sum(axis=1), den[indices].sum(axis=1)
        ratios[rows] = np.divide(top, bottom, out=np.zeros_like(top), where=bottom != 0)
    lo, hi = np.quantile(ratios, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return (float(lo), float(hi))

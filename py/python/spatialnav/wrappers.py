"""Wrappers that adapt the discrete env's observations for other libraries."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

_TOKEN = re.compile(r"[a-z0-9]+|[^\sa-z0-9]")


def tokenize(text: str) -> list[str]:
    """Lower-cased words, numbers and single punctuation marks."""
    return _TOKEN.findall(text.lower())


class Vocabulary:
    """Token ids for instructions: 0 pads, 1 stands for any word not in the vocabulary."""

    PAD, UNK = 0, 1

    def __init__(self, words: Iterable[str]):
        self.words = ["<pad>", "<unk>", *words]
        self.ids = {w: i for i, w in enumerate(self.words)}

    @classmethod
    def from_texts(cls, texts: Iterable[str], min_count: int = 1) -> Vocabulary:
        """The words seen at least ``min_count`` times, most frequent first (ties by word)."""
        counts = Counter(tok for t in texts for tok in tokenize(t))
        words = sorted((w for w, c in counts.items() if c >= min_count), key=lambda w: (-counts[w], w))
        return cls(words)

    def __len__(self) -> int:
        return len(self.words)

    def encode(self, text: str, length: int) -> np.ndarray:
        """``length`` token ids, truncated or padded with 0."""
        ids = [self.ids.get(tok, self.UNK) for tok in tokenize(text)][:length]
        out = np.zeros(length, dtype=np.int64)
        out[: len(ids)] = ids
        return out

    def decode(self, ids: Iterable[int]) -> str:
        return " ".join(self.words[i] for i in ids if i != self.PAD)


class NumericObservation(gym.ObservationWrapper):
    """Replaces the ``Text`` instruction with ``max_tokens`` token ids, so that every entry of
    the observation is a numeric array (for libraries without ``Text`` support, such as
    Stable-Baselines3). The vocabulary is built from the split's instructions unless given."""

    def __init__(self, env: gym.Env, max_tokens: int = 80, vocabulary: Vocabulary | None = None):
        super().__init__(env)
        world = env.unwrapped.world
        self.vocabulary = vocabulary or Vocabulary.from_texts(world.instructions())
        self.max_tokens = max_tokens
        entries = dict(env.observation_space.spaces)
        entries["instruction"] = spaces.Box(
            low=0, high=len(self.vocabulary) - 1, shape=(max_tokens,), dtype=np.int64
        )
        self.observation_space = spaces.Dict(entries)

    def observation(self, observation: dict) -> dict:
        out = dict(observation)
        out["instruction"] = self.vocabulary.encode(observation["instruction"], self.max_tokens)
        return out

"""A new user's second round (issue 22, §2.1, §4 and §5): generate over an existing dataset,
Gymnasium rendering on the continuous ids, max_steps, and the errors and output of the command
line. Built-in houses only, except where a test says otherwise."""

from __future__ import annotations

import json
import re

import gymnasium as gym
from spatialnav.cli import main

# -- observation text -----------------------------------------------------------------------


def test_visible_objects_read_with_spaces_not_hashes(tmp_path):
    env = gym.make("SpatialNav/Synthetic-REVERIE-v0")
    names, episode = set(), None
    for seed in range(20):
        _, info = env.reset(seed=seed)
        here = {name for _, name in info["visible_objects"]}
        if episode is None and any(" " in n for n in here):
            episode = info["episode_index"]
        names |= here
    assert not [n for n in names if "#" in n]
    assert episode is not None, "no multi-word object name to check"
    # The text the LLM reads at the start of that episode.
    argv = ["prompt", "--env", "SpatialNav/Synthetic-REVERIE-v0", "--episode", str(episode)]
    assert main([*argv, "--policy", "navgpt", "--out", str(tmp_path / "p")]) == 0
    request = json.loads((tmp_path / "p" / "request.json").read_text())
    texts = [
        part["text"] if isinstance(part, dict) else part
        for m in request["messages"]
        for part in (m["content"] if isinstance(m["content"], list) else [m["content"]])
        if not isinstance(part, dict) or part.get("type") == "text"
    ]
    assert not re.search(r"\w#\w", "\n".join(texts))

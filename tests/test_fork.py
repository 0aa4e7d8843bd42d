"""The core after ``fork``: Gymnasium's async vector env and ``multiprocessing`` start their
workers with fork on Linux, after the parent has already used the core's worker threads.

Each check runs in a fresh interpreter under a timeout, so a deadlock fails the test instead of
hanging the suite.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

if sys.platform == "win32":  # pragma: no cover - fork is POSIX
    pytest.skip("fork is POSIX only", allow_module_level=True)

TIMEOUT_S = 120


def run_script(source: str) -> str:
    """Runs ``source`` in a new interpreter; fails on a non-zero exit or a hang."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", textwrap.dedent(source)],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"deadlock: the script did not finish in {TIMEOUT_S} s\n{e.stdout}\n{e.stderr}")
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_a_forked_child_builds_and_steps_worlds_with_observations():
    out = run_script(
        """
        import os, sys, time
        import gymnasium as gym
        import spatialnav

        # The parent uses the worker threads: house generation, shortest paths, rendering.
        env = gym.make("SpatialNav/Synthetic-R2R-v0", observations="spatialnav")
        _, info = env.reset(seed=0)
        env.step(int(info["oracle_action"]))
        pid = os.fork()
        if pid == 0:
            try:
                w = spatialnav.World.builtin("reverie")  # new parallel work in the child
                child = gym.make("SpatialNav/Synthetic-R2R-v0", observations="spatialnav")
                obs, info = child.reset(seed=1)
                obs, *_ = child.step(int(info["oracle_action"]))
                assert obs["compass"].shape == (768, 768, 3) and len(w) > 0
                os._exit(0)
            except BaseException as e:  # noqa: BLE001 - report anything, then exit
                print("child failed:", repr(e), flush=True)
                os._exit(1)
        deadline = time.monotonic() + 100
        while time.monotonic() < deadline:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                sys.exit(os.waitstatus_to_exitcode(status))
            time.sleep(0.1)
        os.kill(pid, 9)
        print("the forked child hung")
        sys.exit(3)
        """
    )
    assert "failed" not in out


@pytest.mark.parametrize("observations", [None, "spatialnav"])
def test_async_vector_env_with_fork_resets_and_steps(observations):
    out = run_script(
        f"""
        import gymnasium as gym
        import numpy as np
        import spatialnav

        # The parent has built a world (and rendered, with observations) before forking.
        single = gym.make("SpatialNav/Synthetic-R2R-v0", observations={observations!r})
        single.reset(seed=0)
        venv = gym.make_vec(
            "SpatialNav/Synthetic-R2R-v0",
            num_envs=2,
            vectorization_mode="async",
            vector_kwargs={{"context": "fork"}},
            observations={observations!r},
        )
        obs, info = venv.reset(seed=0)
        for _ in range(4):
            obs, reward, terminated, truncated, info = venv.step(np.asarray(info["oracle_action"]))
        assert obs["candidates"].shape[0] == 2
        if {observations!r}:
            assert obs["compass"].shape == (2, 768, 768, 3)
        venv.close()
        print("ok")
        """
    )
    assert out.strip().endswith("ok")

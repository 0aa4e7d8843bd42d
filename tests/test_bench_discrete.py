"""The discrete benchmark runs end to end and reports every figure (never a speed threshold)."""

import io
import json
import math

import pytest
import spatialnav
from conftest import skip_without_data

pytest.importorskip("networkx")

DATA = spatialnav.default_data_dir()


@pytest.fixture(autouse=True, scope="module")
def _needs_data():
    # A fixture rather than a skipif mark, so that SPATIALNAV_REQUIRE_DATA=1 can fail the module.
    if DATA is None:
        skip_without_data("no data directory (set SPATIALNAV_DATA)")


KEYS = (
    "python_single_steps_per_s",
    "python_vec64_1thread_steps_per_s",
    "python_vec64_steps_per_s",
    "python_gym_vec64_steps_per_s",
    "networkx_steps_per_s",
    "speedup_vec64_vs_networkx",
    "load_all_graphs_s",
    "load_all_graphs_scans",
    "peak_rss_mb",
    "baseline_rss_mb",
    "load_r2r_train_world_s",
)


@pytest.fixture(scope="module")
def bench_run():
    from spatialnav.bench import discrete

    out = io.StringIO()
    result = discrete.run(DATA, json=True, seconds=0.2, file=out)
    return result, out.getvalue()


def test_run_reports_every_figure(bench_run):
    from spatialnav import _core
    from spatialnav.bench import discrete
    from spatialnav.bench.networkx_reference import all_scans

    result, printed = bench_run
    keys = list(KEYS)
    if hasattr(_core, "bench_vec_steps"):
        keys += discrete.RUST_KEYS
    if hasattr(_core, "load_all_graphs"):
        keys.append("core_load_all_graphs_s")
    for key in keys:
        assert key in result, key
    for key, value in result.items():
        if key in ("machine", "notes"):
            continue
        assert isinstance(value, (int, float)), key
        assert math.isfinite(value) and value > 0, (key, value)
    assert result["load_all_graphs_scans"] == len(all_scans(DATA))
    assert result["machine"]["cpu_count"] >= 1
    assert json.loads(printed)["python_vec64_steps_per_s"] == result["python_vec64_steps_per_s"]


def test_table_names_every_row(bench_run):
    from spatialnav.bench import discrete

    result, _ = bench_run
    table = discrete.format_table(result)
    assert "agent-steps/s" in table and "networkx reference" in table
    assert f"{result['python_vec64_steps_per_s']:14,.0f}" in table


def test_cli_arguments(monkeypatch):
    from spatialnav.bench import discrete

    calls = []
    monkeypatch.setattr(discrete, "run", lambda *a, **k: calls.append((a, k)) or {})
    assert discrete.main(["--json", "--data-dir", "/x", "--seconds", "0.5"]) == 0
    assert discrete.main([]) == 0
    assert calls == [(("/x",), {"json": True, "seconds": 0.5}), ((None,), {"json": False, "seconds": 2.0})]
    with pytest.raises(SystemExit):
        discrete.main(["--seconds", "0"])


def test_networkx_reference_walks_like_the_env():
    """The reference's candidates, teacher actions and turns are the env's."""
    import random

    import numpy as np
    from spatialnav.bench.networkx_reference import NetworkxNav

    nav = NetworkxNav(DATA, "val_unseen")
    env = spatialnav.DiscreteNavEnv(split="val_unseen", data_dir=DATA)
    rng = random.Random(0)
    for index in range(0, len(env.world), 97):
        obs, info = env.reset(options={"episode": index})
        episode = env.world.episode(index)
        nav.scan, nav.viewpoint, nav.heading, nav.elevation = (
            episode["scan"],
            episode["path"][0],
            episode["heading"],
            0.0,
        )
        nav.goal = episode["path"][-1]
        for _ in range(15):
            cands = nav.candidates()
            assert [c["viewpointId"] for c in cands] == info["candidate_viewpoints"]
            got = np.array([[c["heading"], c["elevation"], c["distance"]] for c in cands], dtype=np.float32)
            want = obs["candidates"][: len(cands)]
            turn = np.angle(np.exp(1j * (got[:, 0] - want[:, 0])))  # +pi and -pi are one heading
            np.testing.assert_allclose(turn, 0.0, atol=1e-5)
            np.testing.assert_allclose(got[:, 1:], want[:, 1:], atol=1e-5)
            assert nav.teacher(cands) == info["oracle_action"]
            k = rng.randrange(len(cands))
            obs, _, _, _, info = env.step(k + 1)
            nav.viewpoint = cands[k]["viewpointId"]
            nav.heading = (nav.heading + cands[k]["heading"]) % (2 * math.pi)

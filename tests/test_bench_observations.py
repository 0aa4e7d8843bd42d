"""The observations benchmark runs end to end and reports every figure (never a speed threshold
other than matplotlib's composition being slower than Rust's render + composition)."""

import json

import pytest
from spatialnav.cli import main

pytest.importorskip("matplotlib")

KEYS = ("map_ms", "compass_ms", "matplotlib_compass_ms", "matplotlib_map_ms", "full_obs_steps_per_s")


def test_bench_observations_json(capsys):
    assert main(["bench", "observations", "--json", "--repeat", "2", "--steps", "40"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in KEYS:
        assert isinstance(result[key], (int, float)) and result[key] > 0, key
    assert result["matplotlib_compass_ms"] > result["compass_ms"]
    assert result["steps"] == 40 and result["triangles"] > 0
    assert result["matplotlib_map_px"] == [1024, 1024]
    assert isinstance(result["matplotlib"], str)


def test_bench_observations_table(capsys):
    assert main(["bench", "observations", "--repeat", "1", "--steps", "10"]) == 0
    out = capsys.readouterr().out
    assert "speed-up" in out and "steps/s" in out

"""Sweep statistics, tables and plots (:mod:`spatialnav.sweep.stats`, ``.tables``, ``.plots``):
known-value statistics, and tables built from real rollouts on the procedural houses (the command
line's runner, a few episodes each, an LLM policy against the loopback server for the per-step
telemetry)."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import numpy as np
import pytest
from spatialnav import _core
from spatialnav.cli import main
from spatialnav.sweep import plots, stats, tables
from spatialnav.sweep.tables import CellResult, build_table, to_csv, to_markdown
from spatialnav.testing.openai_server import OpenAIServer

R2R = "SpatialNav/Synthetic-R2R-v0"


def rollout(out: Path, env: str, policy: str, episodes: int, *extra: str) -> Path:
    argv = ["rollout", "--env", env, "--policy", policy, "--episodes", str(episodes), "--out", str(out)]
    assert main([*argv, "--json", *extra]) == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    found = {
        "grounding": rollout(root / "grounding", R2R, "grounding", 40),
        "random": rollout(root / "random", R2R, "random", 40),
        "reverie": rollout(root / "reverie", "SpatialNav/Synthetic-REVERIE-v0", "grounding", 12),
        "ce": rollout(root / "ce", "SpatialNav/Synthetic-R2R-CE-v0", "grounding", 4),
    }
    with OpenAIServer() as server:
        for size in (512, 1024):
            llm = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
            observe = ["--observe", "panorama=compass", f"compass_size={size}"]
            found[f"compass{size}"] = rollout(root / f"compass{size}", R2R, "spatialnav", 4, *llm, *observe)
    return found


def cell(runs, name: str, task: str = "r2r", **keys) -> CellResult:
    return CellResult.from_run_dir(name, keys or {"policy": name}, task, runs[name])


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in (path / "episodes.jsonl").read_text().splitlines()]


# --- statistics against known values -----------------------------------------------------------


def test_mcnemar_exact_p_matches_the_binomial_by_hand():
    # 1 episode succeeds only under a, 5 only under b, 2 under both, 2 under neither:
    # m = 6 discordant, p = 2 * (C(6,0) + C(6,1)) / 2^6 = 2 * 7 / 64.
    a = [1, 0, 0, 0, 0, 0, 1, 1, 0, 0]
    b = [0, 1, 1, 1, 1, 1, 1, 1, 0, 0]
    delta, p = stats.paired_test(a, b, seed=0, binary=True)
    assert p == 14 / 64 and delta == pytest.approx(0.3 - 0.7)
    assert stats.mcnemar_exact_p(0, 5) == 2 / 32
    assert stats.mcnemar_exact_p(3, 3) == 1.0  # 2 * 42 / 64 > 1: capped
    assert stats.mcnemar_exact_p(0, 0) == 1.0
    assert stats.paired_test([1, 0, 1], [1, 0, 1], seed=0, binary=True) == (0.0, 1.0)


def test_paired_bootstrap_p_follows_the_documented_rule():
    rng = np.random.Generator(np.random.PCG64(5))
    b = rng.random(30)
    # Every difference is +0.5: every resampled mean is > 0, so p = 2 * min(0, 1) = 0.
    assert stats.paired_test(b + 0.5, b, seed=1, binary=False) == (pytest.approx(0.5), 0.0)
    # No difference at all: both shares are 1, p capped at 1.
    assert stats.paired_test(b, b, seed=1, binary=False) == (0.0, 1.0)
    # Differences symmetric about 0: about half the resampled means fall on each side.
    d = np.concatenate([rng.random(40), -rng.random(40)])
    _, p = stats.paired_test(d, np.zeros_like(d), seed=2, binary=False)
    assert 0.1 < p <= 1.0
    with pytest.raises(ValueError, match="0/1 values"):
        stats.paired_test([0.5, 1.0], [1.0, 0.0], seed=0, binary=True)
    with pytest.raises(ValueError, match="aligned"):
        stats.paired_test([1.0], [1.0, 0.0], seed=0, binary=False)


def test_empty_input_gives_nan():
    assert all(math.isnan(x) for x in stats.bootstrap_ci([], seed=0))
    assert all(math.isnan(x) for x in stats.paired_test([], [], seed=0, binary=True))
    assert all(math.isnan(x) for x in stats.bootstrap_ratio_ci([], [], seed=0))


def test_bootstrap_ci_of_a_constant_is_that_constant_and_intervals_narrow_with_n():
    assert stats.bootstrap_ci([0.25] * 17, seed=3) == (pytest.approx(0.25), pytest.approx(0.25))
    small = stats.bootstrap_ci([0.0, 1.0] * 5, seed=3)
    large = stats.bootstrap_ci([0.0, 1.0] * 200, seed=3)
    assert small[0] < large[0] < 0.5 < large[1] < small[1]
    # A binary mean of 0.5 over n = 400: the interval is about ±1.96 · 0.5 / 20 = ±0.049.
    assert large[1] - large[0] == pytest.approx(0.098, abs=0.01)


def test_bootstrap_ci_is_reproducible_and_moves_slightly_with_the_seed(monkeypatch):
    values = np.random.Generator(np.random.PCG64(9)).random(60)
    first = stats.bootstrap_ci(values, seed=11)
    assert repr(stats.bootstrap_ci(values, seed=11)) == repr(first)
    shuffled = values.copy()
    np.random.Generator(np.random.PCG64(1)).shuffle(shuffled)
    assert repr(stats.bootstrap_ci(shuffled, seed=11)) == repr(first)
    other = stats.bootstrap_ci(values, seed=12)
    assert other != first
    assert abs(other[0] - first[0]) < 0.03 and abs(other[1] - first[1]) < 0.03
    # Drawing the resamples a few rows at a time (as a large split does) draws the same ones.
    monkeypatch.setattr(stats, "_BLOCK_ELEMENTS", 7 * len(values))
    assert repr(stats.bootstrap_ci(values, seed=11)) == repr(first)


# --- tables from real rollouts -----------------------------------------------------------------


def test_values_intervals_and_n_come_from_the_records(runs):
    table = build_table([cell(runs, "grounding")], "main-results")
    (row,) = table.rows
    records = lines(runs["grounding"])
    assert row.n == len(records) == 40
    sr = row.stats["SR"]
    assert sr.value == pytest.approx(100 * np.mean([r["score"]["SR"] for r in records]))
    assert sr.lo <= sr.value <= sr.hi and sr.hi - sr.lo > 5  # 40 episodes: wide
    tl = row.stats["TL"]
    assert tl.value == pytest.approx(np.mean([r["score"]["TL"] for r in records]))  # metres: as is
    assert [c.name for c in table.columns["r2r"]] == ["TL", "NE", "OSR", "SR", "SPL", "nDTW"]
    assert sr.delta is None and sr.p is None


def test_csv_is_byte_identical_whatever_order_the_records_come_in(runs):
    cells = [cell(runs, "grounding"), cell(runs, "random")]
    first = to_csv(build_table(cells, "cells", reference="grounding", seed=4))
    for shuffle_seed in (1, 2):
        shuffled = []
        for c in cells:
            records = list(c.records)
            random.Random(shuffle_seed).shuffle(records)
            shuffled.append(CellResult(c.name, c.keys, c.task, records))
        assert to_csv(build_table(shuffled, "cells", reference="grounding", seed=4)) == first
    # Each cell's numbers are its own: the cells' order only orders the rows.
    rows = to_csv(build_table(cells[::-1], "cells", reference="grounding", seed=4)).splitlines()
    assert rows[0] == first.splitlines()[0] and sorted(rows[1:]) == sorted(first.splitlines()[1:])
    assert to_csv(build_table(cells, "cells", reference="grounding", seed=5)) != first


def test_csv_columns_and_formatting(runs):
    table = build_table([cell(runs, "grounding"), cell(runs, "random")], "components", reference="grounding")
    text = to_csv(table)
    header, ref_row, random_row = (line.split(",") for line in text.splitlines())
    metric_cols = ["TL", "TL_lo", "TL_hi", "delta_TL", "p_TL", "NE", "NE_lo", "NE_hi", "delta_NE", "p_NE"]
    assert header[:3] == ["cell", "policy", "n"] and header[3:13] == metric_cols
    assert header[-1] == "note" and len(header) == 3 + 5 * 5 + 1
    ref = dict(zip(header, ref_row, strict=True))
    assert ref["delta_SR"] == "0.00" and ref["p_SR"] == ""  # the reference itself
    got = dict(zip(header, random_row, strict=True))
    sr = table.rows[1].stats["SR"]
    assert got["SR"] == f"{sr.value:.2f}" and got["p_SR"] == f"{sr.p:.4f}"
    assert all(len(v.split(".")[1]) == 2 for k, v in got.items() if k.startswith(("TL", "SR", "delta")))


def test_a_cell_against_itself_has_delta_zero_and_p_one(runs):
    g = cell(runs, "grounding")
    twin = CellResult("twin", {"policy": "grounding"}, "r2r", list(reversed(g.records)))
    table = build_table([g, twin], "cells", reference="grounding")
    ref_row, twin_row = table.rows
    for name, st in twin_row.stats.items():
        assert (st.delta, st.p) == (0.0, 1.0), name
        assert ref_row.stats[name].delta == 0.0 and ref_row.stats[name].p is None
    assert twin_row.note == ""


def test_paired_over_the_shared_episodes_with_a_note(runs):
    g, r = cell(runs, "grounding"), cell(runs, "random")
    kept = sorted(rec["instr_id"] for rec in r.records)[:25]
    fewer = CellResult("random", r.keys, "r2r", [rec for rec in r.records if rec["instr_id"] in kept])
    table = build_table([g, fewer], "main-results", reference="grounding")
    row = table.rows[1]
    assert row.n == 25 and row.note == "paired over 25 shared episodes (cell 25, reference 40)"
    by_id = {rec["instr_id"]: rec["score"] for rec in g.records}
    mine = {rec["instr_id"]: rec["score"] for rec in fewer.records}
    a = np.array([mine[k]["SR"] for k in kept])
    b = np.array([by_id[k]["SR"] for k in kept])
    assert row.stats["SR"].delta == pytest.approx(100 * (a.mean() - b.mean()))
    a_only, b_only = int(np.sum((a == 1) & (b == 0))), int(np.sum((a == 0) & (b == 1)))
    m, k = a_only + b_only, min(a_only, b_only)
    by_hand = min(1.0, 2 * sum(math.comb(m, i) for i in range(k + 1)) / 2**m)
    assert row.stats["SR"].p == pytest.approx(by_hand)
    assert row.stats["SR"].delta < -30 and row.stats["SR"].p < 0.001  # random is far worse
    assert "paired over 25 shared episodes" in to_csv(table).splitlines()[2]


def test_unknown_reference_and_empty_cells_fail_naming_them(runs):
    cells = [cell(runs, "grounding"), cell(runs, "random")]
    with pytest.raises(ValueError, match=r"unknown reference cell 'nope'.*grounding, random"):
        build_table(cells, "cells", reference="nope")
    with pytest.raises(ValueError, match="cell 'empty' has no episodes"):
        build_table([*cells, CellResult("empty", {}, "r2r", [])], "cells")
    with pytest.raises(ValueError, match="unknown layout 'table9'"):
        build_table(cells, "table9")
    other = CellResult("other", {}, "r2r", [{**cells[0].records[0], "instr_id": "nowhere"}])
    with pytest.raises(ValueError, match="cell 'other' shares no episode"):
        build_table([*cells, other], "cells", reference="grounding")


def test_a_malformed_line_fails_naming_the_file_and_line(runs, tmp_path):
    text = (runs["grounding"] / "episodes.jsonl").read_text().splitlines()
    for bad, message in [
        ('{"instr_id": "x", "score": ', "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        (json.dumps({**json.loads(text[0]), "instr_id": "x", "score": {"TL": 1.0}}), "field score.NE"),
        (text[0], "repeats line 1"),
    ]:
        folder = tmp_path / f"bad{len(list(tmp_path.iterdir()))}"
        folder.mkdir()
        (folder / "episodes.jsonl").write_text("\n".join([*text[:2], bad, *text[2:]]) + "\n")
        with pytest.raises(ValueError, match=rf"{folder / 'episodes.jsonl'}:3: .*{message}"):
            CellResult.from_run_dir("bad", {}, "r2r", folder)
    with pytest.raises(ValueError, match=r"run.json: field task is 'r2r', but cell 'g' is a 'reverie'"):
        CellResult.from_run_dir("g", {}, "reverie", runs["grounding"])


def test_tasks_mix_in_one_table_with_their_own_metrics(runs):
    cells = [cell(runs, "grounding"), cell(runs, "reverie", "reverie"), cell(runs, "ce", "r2r-ce")]
    table = build_table(cells, "main-results", reference="grounding")
    header, *rows = (line.split(",") for line in to_csv(table).splitlines())
    assert header[:3] == ["cell", "task", "policy"]
    assert header.index("nDTW") < header.index("RGS") < header.index("RGSPL")
    r2r, reverie, ce = (dict(zip(header, r, strict=True)) for r in rows)
    assert r2r["RGS"] == "" and reverie["NE"] == "" and reverie["RGS"] != "" and ce["nDTW"] != ""
    assert reverie["delta_SR"] == "" and "reference 'grounding' is a r2r cell" in reverie["note"]
    assert [c.name for c in table.columns["reverie"]] == ["TL", "OSR", "SR", "SPL", "RGS", "RGSPL"]


def test_layouts_name_only_metrics_rust_knows():
    for name, layout in tables.LAYOUTS.items():
        for task, metrics in layout.metrics.items():
            if task != "*" and metrics is not None:
                units = dict(_core.metric_names(task))
                assert set(metrics) <= set(units), (name, task)
    assert [c.name for c in tables.layout_columns("components", "reverie")] == ["TL", "SR", "OSR", "SPL"]
    every = [c.name for c in tables.layout_columns("cells", "r2r-ce")]
    assert every == [m for m, _ in _core.metric_names("r2r-ce")]


def test_visual_format_shows_the_mean_per_step_over_all_steps(runs):
    small, large = cell(runs, "compass512", compass=512), cell(runs, "compass1024", compass=1024)
    table = build_table([small, large], "visual-format", reference="compass512")
    assert [c.name for c in table.columns["r2r"]] == ["SR", "SPL", "image_bytes", "visual_tokens"]
    by_size = {}
    for c, row in zip((small, large), table.rows, strict=True):
        steps = [s for rec in c.records for s in rec["steps"]]
        assert row.stats["image_bytes"].value == pytest.approx(np.mean([s["image_bytes"] for s in steps]))
        assert row.stats["visual_tokens"].value == pytest.approx(np.mean([s["visual_tokens"] for s in steps]))
        st = row.stats["image_bytes"]
        assert st.lo <= st.value <= st.hi
        by_size[c.name] = st.value
    assert by_size["compass1024"] > by_size["compass512"] > 0
    larger = table.rows[1].stats["image_bytes"]
    assert larger.delta == pytest.approx(by_size["compass1024"] - by_size["compass512"]) and larger.p is None


def test_markdown_names_layout_reference_and_method(runs):
    cells = [cell(runs, "grounding"), cell(runs, "random")]
    table = build_table(cells, "radius", reference="grounding", seed=7)
    text = to_markdown(table)
    assert text.startswith("Layout `radius`: map radius")
    assert "Reference: `grounding`" in text
    assert "95 % bootstrap CI over episodes (seed 7, 2000 resamples)" in text
    assert "p: McNemar exact for SR/OSR/RGS, paired bootstrap otherwise" in text
    sr = table.rows[1].stats["SR"]
    assert f"| {sr.value:.1f} [{sr.lo:.1f}, {sr.hi:.1f}] | -{abs(sr.delta):.1f} (p" in text
    assert "| TL (m) | ΔTL | NE (m) | ΔNE | SR (%) | ΔSR |" in text


# --- plots -------------------------------------------------------------------------------------


def is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bar_chart_and_metric_against_write_real_pngs(runs, tmp_path):
    pytest.importorskip("matplotlib")
    table = build_table([cell(runs, "grounding"), cell(runs, "random")], "main-results")
    bars = plots.bar_chart(table, tmp_path / "bars.png")
    assert is_png(bars) and bars.stat().st_size > 10_000
    radii = [
        CellResult(f"r{r}", {"radius": r}, "r2r", cell(runs, name).records)
        for r, name in [(11.52, "grounding"), (3.84, "random"), (7.68, "compass512")]
    ]
    against = plots.metric_against(build_table(radii, "radius"), "radius", tmp_path / "sr.png")
    assert is_png(against) and against.stat().st_size > 10_000
    assert plots.key_unit("radius") == "m" and plots.key_unit("map_size") == "px"
    with pytest.raises(ValueError, match="different units"):
        plots.bar_chart(table, tmp_path / "mixed.png", metrics=("SR", "TL"))
    with pytest.raises(ValueError, match="no column 'RGS'"):
        plots.bar_chart(table, tmp_path / "none.png", metrics=("RGS",))
    with pytest.raises(ValueError, match="cell 'grounding': key 'radius' is None"):
        plots.metric_against(table, "radius", tmp_path / "none.png")


def test_plots_without_matplotlib_say_what_to_install(runs, tmp_path, monkeypatch):
    table = build_table([cell(runs, "grounding")], "main-results")
    monkeypatch.setitem(__import__("sys").modules, "matplotlib.figure", None)
    with pytest.raises(ImportError, match=r"pip install 'spatialnav\[plot\]'"):
        plots.bar_chart(table, tmp_path / "bars.png")

"""The ``spatialnav`` command line, in the exact forms that outside checks call."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from spatialnav.cli import main

R2R_KEYS = ["TL", "NE", "OE", "OSR", "SR", "SPL", "nDTW", "SDTW", "CLS", "episodes"]
START_TO_GOAL = 9.479686302659548  # mean shortest start→goal distance of R2R val_unseen


def r2r_eval(predictions, data_dir, *extra):
    """The argv of ``spatialnav evaluate`` on R2R val_unseen."""
    return [
        "evaluate", "--task", "r2r", "--split", "val_unseen",
        "--predictions", str(predictions), "--data-dir", str(data_dir), *extra,
    ]  # fmt: skip


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def oracle_run(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle")
    assert (
        main(
            [
                "rollout",
                "--env",
                "SpatialNav/R2R-v0",
                "--split",
                "val_unseen",
                "--policy",
                "oracle",
                "--out",
                str(out),
                "--data-dir",
                str(data_dir),
            ]
        )
        == 0
    )
    return out


def test_rollout_writes_predictions_episodes_and_metrics(oracle_run):
    predictions = json.loads((oracle_run / "predictions.json").read_text())
    assert len(predictions) == 2349
    assert set(predictions[0]) == {"instr_id", "trajectory"}
    assert len(predictions[0]["trajectory"][0]) == 3
    lines = (oracle_run / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2349 and json.loads(lines[0])["score"]["SR"] == 1.0
    metrics = json.loads((oracle_run / "metrics.json").read_text())
    assert metrics["SR"] == 1.0 and metrics["policy"] == "oracle" and metrics["episodes"] == 2349


def test_evaluate_shortest_path_agent(capsys, data_dir, oracle_run):
    got = run_json(
        capsys,
        r2r_eval(str(oracle_run / "predictions.json"), data_dir, "--json"),
    )
    assert list(got) == R2R_KEYS
    assert got["TL"] == pytest.approx(START_TO_GOAL, abs=1e-9)
    assert (got["NE"], got["SR"], got["SPL"]) == (0.0, 1.0, 1.0)
    assert got["nDTW"] == pytest.approx(0.9985834258375851, abs=1e-9)
    assert got["episodes"] == 2349


def test_evaluate_stop_at_start_and_readable_table(capsys, data_dir, tmp_path):
    out = tmp_path / "stop"
    assert (
        main(
            [
                "rollout",
                "--env",
                "SpatialNav/R2R-v0",
                "--policy",
                "stop",
                "--out",
                str(out),
                "--data-dir",
                str(data_dir),
            ]
        )
        == 0
    )
    capsys.readouterr()
    got = run_json(
        capsys,
        r2r_eval(
            str(out / "predictions.json"), data_dir, "--json", "--per-episode", str(tmp_path / "per.jsonl")
        ),
    )
    assert got["TL"] == 0.0 and got["SR"] == 0.0
    assert got["NE"] == pytest.approx(START_TO_GOAL, abs=1e-9)
    assert f"{got['nDTW']:.4f}".startswith("0.225")
    assert len((tmp_path / "per.jsonl").read_text().splitlines()) == 2349
    assert main(r2r_eval(str(out / "predictions.json"), data_dir)) == 0
    table = capsys.readouterr().out
    assert "nDTW" in table and "episodes" in table and "2349" in table


def test_missing_ids_fail_unless_subset(capsys, data_dir, oracle_run, tmp_path):
    some = json.loads((oracle_run / "predictions.json").read_text())[:10]
    path = tmp_path / "some.json"
    path.write_text(json.dumps(some))
    argv = r2r_eval(str(path), data_dir, "--json")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "spatialnav: error:" in err and "missing" in err
    got = run_json(capsys, [*argv, "--subset"])
    assert got["episodes"] == 10 and got["SR"] == 1.0


def test_unknown_and_duplicate_ids_warn(capsys, data_dir, oracle_run, tmp_path):
    preds = json.loads((oracle_run / "predictions.json").read_text())
    preds += [dict(preds[0]), {"instr_id": "nosuch_0", "trajectory": preds[0]["trajectory"]}]
    path = tmp_path / "extra.json"
    path.write_text(json.dumps(preds))
    assert main(r2r_eval(str(path), data_dir, "--json")) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["episodes"] == 2349
    assert "nosuch_0" in captured.err and preds[0]["instr_id"] in captured.err


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("not json", "not valid JSON"),
        ('[{"trajectory": []}]', "instr_id"),
        ('[{"instr_id": "4332_0", "trajectory": "x"}]', "trajectory"),
    ],
)
def test_malformed_prediction_files(capsys, data_dir, tmp_path, content, expected):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert main(r2r_eval(str(path), data_dir, "--json", "--subset")) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and expected in err


def test_trajectory_not_at_start_is_an_error(capsys, data_dir, oracle_run, tmp_path):
    preds = json.loads((oracle_run / "predictions.json").read_text())[:1]
    preds[0]["trajectory"] = preds[0]["trajectory"][1:]
    path = tmp_path / "late.json"
    path.write_text(json.dumps(preds))
    assert main(r2r_eval(str(path), data_dir, "--subset")) == 2
    assert preds[0]["instr_id"] in capsys.readouterr().err


def test_unknown_policy_and_env(capsys, data_dir, tmp_path):
    assert (
        main(
            [
                "rollout",
                "--env",
                "SpatialNav/R2R-v0",
                "--policy",
                "teleport",
                "--out",
                str(tmp_path),
                "--data-dir",
                str(data_dir),
            ]
        )
        == 2
    )
    assert "oracle" in capsys.readouterr().err
    assert main(["rollout", "--env", "Nope-v0", "--policy", "oracle", "--out", str(tmp_path)]) == 2


def test_installed_command_runs(data_dir, tmp_path):
    exe = shutil.which("spatialnav")
    if exe is None:
        pytest.skip("the spatialnav command is not on PATH")
    done = subprocess.run(
        [
            exe,
            "rollout",
            "--env",
            "SpatialNav/REVERIE-v0",
            "--policy",
            "oracle",
            "--episodes",
            "50",
            "--out",
            str(tmp_path),
            "--data-dir",
            str(data_dir),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(done.stdout)
    assert got["episodes"] == 50 and got["SR"] == 1.0 and got["RGS"] == 1.0

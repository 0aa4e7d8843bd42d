"""The spatial scene graph from the command line: build, render, eval, bench, bad input."""

from __future__ import annotations

import json

import pytest
import spatialnav
from conftest import skip_without_data
from spatialnav import _core
from spatialnav.cli import main

PNG = b"\x89PNG\r\n\x1a\n"
EVAL_KEYS = [
    "floors_acc", "rooms_precision", "rooms_recall", "open_plan_rooms_precision",
    "open_plan_rooms_recall", "room_type_acc", "objects_precision", "objects_recall",
    "objects_f1", "houses",
]  # fmt: skip


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("houses")
    _core.generate_dataset(str(out), 8, 5, 100_000, True, False)
    return out


def test_eval_json_meets_the_targets_on_unseen_houses(capsys, dataset):
    argv = ["ssg", "eval", "--data-dir", str(dataset), "--split", "val_unseen"]
    noisy = run_json(capsys, [*argv, "--noise", "0.02", "--label-noise", "0.1", "--json"])
    assert list(noisy)[: len(EVAL_KEYS)] == EVAL_KEYS
    assert noisy["houses"] == 2
    assert noisy["floors_acc"] == 1.0
    assert noisy["rooms_precision"] >= 0.8 and noisy["rooms_recall"] >= 0.8
    assert noisy["room_type_acc"] >= 0.85
    assert noisy["objects_f1"] >= 0.8
    # The dataset's own clouds (1 cm noise, no wrong labels) do at least as well on floors.
    clean = run_json(capsys, [*argv, "--json", "--per-house"])
    assert clean["floors_acc"] == 1.0
    assert [h["floors_correct"] for h in clean["reports"]] == [True, True]


def test_eval_table_and_comparison_pictures(capsys, dataset, tmp_path):
    assert main(["ssg", "eval", "--data-dir", str(dataset), "--quiet", "--report", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "rooms precision (IoU >= 0.5)" in out and "objects by category" in out
    pictures = sorted(tmp_path.glob("*_compare_floor*.png"))
    assert pictures and all(p.read_bytes()[:8] == PNG for p in pictures)


def test_build_then_render(capsys, tmp_path):
    graph = tmp_path / "ssg.json"
    built = run_json(capsys, ["ssg", "build", "house00003", "--out", str(graph), "--json"])
    ssg = json.loads(graph.read_text())
    assert ssg["schema"] == "spatialnav.ssg/1"
    assert built["rooms"] == len(ssg["rooms"]) > 0 and built["floors"] == len(ssg["floors"])
    assert all(r["type"] and len(r["polygon"]) >= 3 for r in ssg["rooms"])
    assert main(["ssg", "render", str(graph), "--out", str(tmp_path / "png")]) == 0
    paths = capsys.readouterr().out.split()
    assert len(paths) == len(ssg["floors"])
    assert all(open(p, "rb").read(8) == PNG for p in paths)


def test_spatiallm_boxes_replace_the_detector(capsys, tmp_path):
    layout = tmp_path / "layout.txt"
    layout.write_text(
        "wall_0=Wall(0.0,0.0,0.0,4.0,0.0,0.0,2.7,0.0)\n"
        "bbox_0=Bbox(sofa,1.5,1.0,0.4,0.0,2.0,0.9,0.8)\n"
        "bbox_1=Bbox(dining_chair,3.0,3.0,0.45,1.5708,0.5,0.5,0.9)\n"
    )
    out = tmp_path / "ssg.json"
    argv = ["ssg", "build", "house00003", "--out", str(out), "--objects", str(layout), "--json"]
    assert run_json(capsys, argv)["objects"] == 2
    objects = json.loads(out.read_text())["objects"]
    assert [o["category"] for o in objects] == ["sofa", "chair"]
    assert objects[0]["obb"]["radii"] == pytest.approx([1.0, 0.45, 0.4])
    layout.write_text("bbox_0=Bbox(sofa,1.5,nan,0.4,0.0,2.0,0.9,0.8)\n")
    with pytest.raises(_core.SpatialNavError, match="line 1"):
        _core.ssg_build("house00003", str(out), objects=str(layout))


def test_scene_graph_queries_from_python(capsys, dataset, tmp_path):
    scan = json.loads((dataset / "dataset.json").read_text())["val_unseen_scenes"][0]
    folder = dataset / "scenes" / scan
    truth = spatialnav.SceneGraph.from_ground_truth(str(folder / "ground_truth.json"))
    gt = json.loads((folder / "ground_truth.json").read_text())
    assert truth.scene == scan and len(truth) == len(gt["rooms"])
    for o in gt["objects"]:
        floor, room = truth.locate(o["obb"]["center"])
        assert room == o["room"] and gt["rooms"][room]["floor"] == floor
        assert o["room"] in [r for r, _ in truth.rooms_within(o["obb"]["center"], 0.0)]
    centre = gt["objects"][0]["obb"]["center"]
    near = truth.objects_within(centre, 3.0)
    assert near[0] == (0, 0.0) and all(a[1] <= b[1] <= 3.0 for a, b in zip(near, near[1:], strict=False))
    brute = sorted(
        i for i, o in enumerate(gt["objects"])
        if sum((a - b) ** 2 for a, b in zip(o["obb"]["center"], centre, strict=True)) <= 9.0
    )  # fmt: skip
    assert sorted(i for i, _ in near) == brute
    assert truth.locate([1e6, 1e6, 1.0])[1] is None
    graph = tmp_path / "g.json"
    run_json(capsys, ["ssg", "build", str(folder), "--out", str(graph), "--json"])
    built = spatialnav.SceneGraph.read(str(graph))
    assert built.to_dict()["schema"] == "spatialnav.ssg/1"
    assert repr(built).startswith(f'SceneGraph("{scan}"')


def test_build_from_a_dataset_scene_folder(capsys, dataset, tmp_path):
    scan = json.loads((dataset / "dataset.json").read_text())["val_unseen_scenes"][0]
    folder = dataset / "scenes" / scan
    r = run_json(capsys, ["ssg", "build", str(folder), "--out", str(tmp_path / "g.json"), "--json"])
    assert r["scene"] == scan and r["floors"] >= 1
    truth = folder / "ground_truth.json"
    assert (
        main(["ssg", "render", str(tmp_path / "g.json"), "--out", str(tmp_path), "--truth", str(truth)]) == 0
    )
    assert all(p.endswith(".png") for p in capsys.readouterr().out.split())


def test_bad_inputs_fail_with_clear_errors(tmp_path):
    bad = tmp_path / "bad.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n")
    with pytest.raises(_core.SpatialNavError, match="bad.ply"):
        _core.ssg_build(str(bad), str(tmp_path / "out.json"))
    header = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
    labelled = tmp_path / "labels.ply"
    labelled.write_text(header + "property uchar label\nend_header\n0 0 0 200\n1 1 1 3\n")
    with pytest.raises(_core.SpatialNavError, match="label 200 is not an mpcat40 index"):
        _core.ssg_build(str(labelled), str(tmp_path / "out.json"))
    # Two points and no labels: a documented degenerate graph (one floor, nothing in it).
    tiny = tmp_path / "tiny.ply"
    tiny.write_text(header + "end_header\n0 0 0\n1 1 1\n")
    r = _core.ssg_build(str(tiny), str(tmp_path / "tiny.json"))
    assert (r["floors"], r["rooms"], r["objects"]) == (1, 0, 0)
    with pytest.raises(_core.SpatialNavError, match="not a .ply point cloud"):
        _core.ssg_build("no-such-thing", str(tmp_path / "out.json"))
    with pytest.raises(_core.SpatialNavError, match="dataset.json"):
        _core.ssg_eval(str(tmp_path), "val_unseen", progress=False)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"schema": "other/1"}))
    with pytest.raises(_core.SpatialNavError, match="wrong.json"):
        _core.ssg_render(str(wrong), str(tmp_path))


def test_procthor_houses_are_measured(capsys, data_dir):
    if not (data_dir / "procthor" / "asset-database.json").is_file():
        skip_without_data(f"no ProcTHOR houses in {data_dir}")
    r = run_json(
        capsys, ["ssg", "eval", "--procthor", "--data-dir", str(data_dir), "--points", "60000", "--json"]
    )
    assert r["houses"] == 14
    assert r["floors_acc"] == 1.0
    assert 0.0 < r["rooms_recall"] <= 1.0


def test_bench_ssg_prints_ssg_build_s(capsys):
    r = run_json(capsys, ["bench", "ssg", "--json", "--repeat", "1", "--points", "100000"])
    assert r["ssg_build_s"] > 0 and r["floors"] == 3 and r["rooms"] > 0

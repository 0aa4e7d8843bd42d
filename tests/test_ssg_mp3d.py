"""``spatialnav ssg build mp3d:<scan>``: the scene graph of a real Matterport3D scan from its
navigation graph and REVERIE's object boxes, and the inputs that must fail clearly."""

from __future__ import annotations

import json
import shutil

from spatialnav.cli import main

SCAN = "pLe4wQe7qrG"  # the val_unseen scan that also has Matterport3D annotations


def test_build_writes_the_graph_with_ids_names_and_sightings(capsys, data_dir, tmp_path):
    out = tmp_path / "ssg.json"
    argv = ["ssg", "build", f"mp3d:{SCAN}", "--split", "val_unseen", "--data-dir", str(data_dir)]
    assert main([*argv, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    ssg = json.loads(out.read_text())
    assert ssg["schema"] == "spatialnav.ssg/1" and ssg["scene"] == SCAN
    assert summary["objects"] == len(ssg["objects"]) > 0
    boxes = json.loads((data_dir / "reverie" / "BBox_val_unseen_scans.json").read_text())
    seen = {}
    for key, entry in boxes.items():
        if key.startswith(SCAN + "_"):
            for vp, objs in entry.items():
                for oid, o in objs.items():
                    if o["visible_pos"]:
                        seen.setdefault(oid, (o["name"].replace("#", " "), set()))[1].add(vp)
    for o in ssg["objects"]:
        # Object ids are the Matterport3D ids, names stay readable, and the sightings are kept.
        name, viewpoints = seen[str(o["id"])]
        assert o["name"] == name and set(o["seen_from"]) == viewpoints
    quality = summary["quality"]
    assert quality["objects_fixed"] >= 3 and quality["median_error_fixed"] < 0.6
    assert quality["viewpoints_compared"] >= 10


def test_a_split_or_scan_without_object_boxes_fails_clearly(capsys, data_dir, tmp_path):
    out = str(tmp_path / "ssg.json")
    assert main(["ssg", "build", f"mp3d:{SCAN}", "--out", out]) == 2
    assert "give --split" in capsys.readouterr().err
    for scan, split, expected in [
        (SCAN, "val_seen", "split val_seen: no object boxes (looked for reverie/BBox_val_seen_scans.json"),
        ("17DRP5sb8fy", "val_unseen", "scan 17DRP5sb8fy: no object boxes for this scan"),
    ]:
        argv = ["ssg", "build", f"mp3d:{scan}", "--split", split, "--data-dir", str(data_dir), "--out", out]
        try:
            code = main(argv)
        except Exception as e:  # noqa: BLE001 - the message is the point
            message = str(e)
        else:
            message = capsys.readouterr().err
            assert code != 0
        assert expected in message, message


def test_a_malformed_box_file_names_the_file_and_the_key(data_dir, tmp_path):
    (tmp_path / "mp3d" / "connectivity").mkdir(parents=True)
    shutil.copy(
        data_dir / "mp3d" / "connectivity" / f"{SCAN}_connectivity.json",
        tmp_path / "mp3d" / "connectivity",
    )
    (tmp_path / "reverie").mkdir()
    bad = tmp_path / "reverie" / "BBox_val_unseen_scans.json"
    bad.write_text(json.dumps({f"{SCAN}_abc": {"abc": {"7": {"name": "chair", "visible_pos": "x"}}}}))
    import spatialnav._core as core

    try:
        core.ssg_build_scan(SCAN, "val_unseen", str(tmp_path / "o.json"), str(tmp_path))
    except Exception as e:  # noqa: BLE001
        message = str(e)
    else:
        raise AssertionError("a malformed box file was accepted")
    assert str(bad) in message and f"{SCAN}_abc" in message and "visible_pos" in message, message


def test_the_llm_room_classifier_types_the_real_viewpoints_from_their_objects(capsys, data_dir, tmp_path):
    from spatialnav.testing.openai_server import OpenAIServer

    prompts = []

    def reply(body):
        prompts.append(json.dumps(body["messages"]))
        return json.dumps({"room_type": "bedroom"})

    out = tmp_path / "ssg.json"
    argv = ["ssg", "build", f"mp3d:{SCAN}", "--split", "val_unseen", "--data-dir", str(data_dir)]
    with OpenAIServer(reply=reply) as server:
        llm = ["--room-classifier", "llm", "--llm-base-url", server.base_url, "--llm-model", "loopback-model"]
        cache = ["--cache", str(tmp_path / "cache")]
        assert main([*argv, "--out", str(out), "--json", *llm, *cache]) == 0
        first = json.loads(capsys.readouterr().out)
        assert main([*argv, "--out", str(out), "--json", *llm, *cache]) == 0
        again = json.loads(capsys.readouterr().out)
    typed = first["quality"]["viewpoints_compared"]
    # One question per viewpoint that sees an object (viewpoints that see the same objects ask
    # the same question, answered from the cache); its object names are in the prompt.
    asked = first["llm"]["requests"] + first["llm"]["cache_hits"]
    assert first["llm"]["requests"] == len(prompts) > 0 and asked >= typed > 0
    assert any("chair" in p or "table" in p or "picture" in p for p in prompts), prompts[0]
    rooms = json.loads(out.read_text())["rooms"]
    assert all(r["type"] == "bedroom" for r in rooms if r["type_confidence"] > 0)
    assert again["llm"]["requests"] == 0 and again["llm"]["cache_hits"] == asked
    assert main([*argv, "--out", str(out), "--llm-model", "m"]) == 2
    assert "the LLM options are for --room-classifier llm" in capsys.readouterr().err

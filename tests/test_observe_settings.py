"""Observation settings on every run (issue 23, §1 and §3): ``--observe KEY=VALUE`` and
``--observe-preset NAME`` on ``rollout``, ``prompt`` and ``render``, for the LLM policies,
``grounding`` and Python plugins; the resolved settings in ``metrics.json`` and in every episode
record; and the paper's agent on the real scans with the ``spatialnav-text`` preset. Every LLM
request goes to a loopback server started here."""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import pytest
from spatialnav import _core
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

ENV = "SpatialNav/Synthetic-R2R-v0"
#: A line of the text panorama (``front-left: sofa (2.1 m), …`` or ``rear: nothing``).
PANORAMA_LINE = re.compile(r"^(front|front-right|right|rear-right|rear|rear-left|left|front-left): ", re.M)


def llm_argv(server: OpenAIServer) -> list[str]:
    return ["--llm-base-url", server.base_url, "--llm-model", "loopback-model"]


def user_parts(request: dict) -> tuple[str, int]:
    """The text of a chat request's last user message and how many images it carries."""
    content = [m for m in request["body"]["messages"] if m["role"] == "user"][-1]["content"]
    parts = content if isinstance(content, list) else [{"type": "text", "text": content}]
    text = "\n".join(p.get("text", "") for p in parts if p.get("type") == "text")
    return text, sum(p.get("type") == "image_url" for p in parts)


def image_urls(request: dict) -> list[str]:
    content = [m for m in request["body"]["messages"] if m["role"] == "user"][-1]["content"]
    return [p["image_url"]["url"] for p in content if isinstance(p, dict) and p.get("type") == "image_url"]


def episode_records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines() if line]


def test_radius_changes_the_map_and_is_recorded(tmp_path, capsys):
    with OpenAIServer() as server:
        base = ["rollout", "--env", ENV, "--policy", "spatialnav", "--episodes", "1", *llm_argv(server)]
        assert main([*base, "--out", str(tmp_path / "default")]) == 0
        default = server.chat_requests[0]
        server.reset_log()
        assert main([*base, "--out", str(tmp_path / "near"), "--observe", "radius=3.84"]) == 0
        near = server.chat_requests[0]
    capsys.readouterr()
    # The same step, the same images but the map: drawn at another scale.
    assert len(image_urls(default)) == len(image_urls(near)) == 2
    assert image_urls(default)[0] != image_urls(near)[0]
    assert image_urls(default)[1] == image_urls(near)[1]
    metrics = json.loads((tmp_path / "near" / "metrics.json").read_text())
    assert metrics["observation"]["radius"] == 3.84
    assert metrics["observation"]["panorama"] == "compass"
    assert json.loads((tmp_path / "default" / "metrics.json").read_text())["observation"]["radius"] == 7.68
    for record in episode_records(tmp_path / "near"):
        assert record["observation"]["radius"] == 3.84, record["observation"]
    # A resume must see the same settings: another radius on the same folder is refused.
    with OpenAIServer() as server:
        argv = [*base[:-4], *llm_argv(server), "--out", str(tmp_path / "near"), "--observe", "radius=5"]
        assert main(argv) == 2
    assert "observation" in capsys.readouterr().err


def test_a_preset_and_a_panorama_change_the_request(tmp_path, capsys):
    requests = {}
    with OpenAIServer() as server:
        for name, extra in [
            ("smap", ["--observe-preset", "smap-only"]),
            ("text", ["--observe", "panorama=text"]),
            ("seq", ["--observe", "panorama=seq"]),
        ]:
            server.reset_log()
            argv = ["rollout", "--env", ENV, "--policy", "spatialnav", "--episodes", "1", *llm_argv(server)]
            assert main([*argv, "--out", str(tmp_path / name), *extra]) == 0
            requests[name] = server.chat_requests[0]
    capsys.readouterr()
    smap_text, smap_images = user_parts(requests["smap"])
    assert smap_images == 1 and not PANORAMA_LINE.search(smap_text)
    text_text, text_images = user_parts(requests["text"])
    # The map and the text panorama; no compass image.
    assert text_images == 1 and len(PANORAMA_LINE.findall(text_text)) == 8, text_text
    assert user_parts(requests["seq"])[1] == 1 + 8
    bodies = {json.dumps(r["body"]["messages"], sort_keys=True) for r in requests.values()}
    assert len(bodies) == 3
    saved = json.loads((tmp_path / "smap" / "metrics.json").read_text())["observation"]
    assert (saved["spatial_map"], saved["panorama"], saved["remote_objects"]) == ("gt", "off", "off")


PLUGIN = """
    import json, os

    class Keys:
        observation = "smap-only"

        def act(self, obs):
            with open(os.environ["KEYS_OUT"], "a") as f:
                f.write(json.dumps(sorted(k for k in ("spatial_map", "compass", "panorama_text",
                                                      "remote_objects") if k in obs)) + "\\n")
            return "STOP"
"""


@pytest.mark.parametrize("env", [ENV, "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"])
def test_a_plugin_sees_what_observe_asks(tmp_path, monkeypatch, capsys, env):
    (tmp_path / "keysplugin.py").write_text(textwrap.dedent(PLUGIN))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("KEYS_OUT", str(tmp_path / "keys.jsonl"))
    argv = ["rollout", "--env", env, "--policy", "keysplugin:Keys", "--episodes", "2", "--concurrency", "1"]
    assert main([*argv, "--out", "declared"]) == 0
    assert main([*argv, "--out", "told", "--observe-preset", "navgpt", "--observe", "remote_objects=gt"]) == 0
    capsys.readouterr()
    seen = [json.loads(line) for line in (tmp_path / "keys.jsonl").read_text().splitlines()]
    assert seen == [["spatial_map"]] * 2 + [["panorama_text", "remote_objects"]] * 2
    told = json.loads((tmp_path / "told" / "metrics.json").read_text())["observation"]
    assert (told["spatial_map"], told["panorama"], told["remote_objects"]) == ("off", "text", "gt")


def test_grounding_takes_settings_and_a_baseline_ignores_them(tmp_path, capsys):
    argv = ["rollout", "--env", ENV, "--episodes", "2"]
    named = ["--observe", "object_names=name"]
    assert main([*argv, "--policy", "grounding", "--out", str(tmp_path / "g"), *named]) == 0
    saved = json.loads((tmp_path / "g" / "metrics.json").read_text())["observation"]
    assert saved["object_names"] == "name" and saved["scene_graph"] == "gt"
    capsys.readouterr()
    assert main([*argv, "--policy", "random", "--out", str(tmp_path / "r"), "--observe", "radius=3"]) == 0
    err = capsys.readouterr().err
    assert "--policy random sees no observation: --observe-preset and --observe ignored" in err, err
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["observation"]["radius"] == 7.68


@pytest.mark.parametrize(
    ("observe", "message"),
    [
        (["radius"], 'observation setting "radius": expected KEY=VALUE'),
        (["colour=red"], 'unknown observation setting "colour"'),
        (["radius=far"], 'radius="far": expected a number'),
        (["panorama=fisheye"], "fisheye"),
    ],
)
def test_bad_settings_fail_before_anything_runs(tmp_path, capsys, observe, message):
    argv = ["rollout", "--env", ENV, "--policy", "grounding", "--out", str(tmp_path / "x")]
    argv += ["--observe", *observe]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--observe: " in err and message in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("command", ["rollout", "prompt", "render"])
def test_help_lists_every_setting_and_preset(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "--observe-preset" in out and "--observe KEY=VALUE" in out
    for line in _core.observation_help():
        assert line in out, line
    for name, _ in _core.observation_presets():
        assert f"  {name}: " in out, name


def test_prompt_and_render_take_settings(tmp_path, capsys):
    base = ["prompt", "--env", ENV, "--episode", "0", "--step", "1", "--policy", "spatialnav"]
    base += ["--llm-model", "m"]
    assert main([*base, "--out", str(tmp_path / "p0")]) == 0
    assert main([*base, "--out", str(tmp_path / "p1"), "--observe", "panorama=text"]) == 0
    out = capsys.readouterr().out
    shas = re.findall(r"prompt sha256 ([0-9a-f]{64})", out)
    assert len(shas) == 2 and shas[0] != shas[1]
    # The map alone is an image now; the compass image is gone.
    assert (tmp_path / "p0" / "image_2.png").exists() and not (tmp_path / "p1" / "image_2.png").exists()
    render = ["render", "--env", ENV, "--episode", "0"]
    assert main([*render, "--out", str(tmp_path / "r0")]) == 0
    assert main([*render, "--out", str(tmp_path / "r1"), "--observe", "radius=3.84"]) == 0
    capsys.readouterr()
    first = sorted((tmp_path / "r0").glob("*_map.png"))[0].name
    assert (tmp_path / "r0" / first).read_bytes() != (tmp_path / "r1" / first).read_bytes()


# The real scans: the data tests.


def test_the_paper_agent_runs_on_the_real_scans_with_the_text_preset(data_dir, tmp_path, capsys):
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--split", "val_unseen", "--policy", "spatialnav",
            "--episodes", "3", "--data-dir", str(data_dir)]  # fmt: skip
    # The default preset wants the compass image, which a real scan cannot give here: the
    # error names the way out.
    assert main([*argv, "--out", str(tmp_path / "default"), "--llm-model", "m"]) == 2
    err = capsys.readouterr().err
    assert "spatialnav-text" in err and "skybox" in err, err
    with OpenAIServer() as server:
        out = tmp_path / "text"
        assert main([*argv, "--out", str(out), "--observe-preset", "spatialnav-text", *llm_argv(server)]) == 0
        chats = server.chat_requests
    capsys.readouterr()
    assert chats
    for request in chats:
        text, images = user_parts(request)
        # The spatial map image, the text panorama and the remote objects; no compass image.
        assert images == 1, images
        assert len(PANORAMA_LINE.findall(text)) == 8, text
        assert re.search(r"^1: ", text, re.M), text
        assert not re.search(r"\bmisc\b", text), text
    saved = json.loads((out / "metrics.json").read_text())["observation"]
    assert (saved["spatial_map"], saved["panorama"], saved["remote_objects"]) == ("gt", "text", "gt")


def test_real_scan_objects_are_named_by_their_annotated_names(r2r_world, data_dir):
    world = r2r_world
    observer = _core.Observer("spatialnav-text", str(data_dir))
    env = _core.DiscreteEnv(world, world.max_degree, world.max_visible_objects)
    words: set[str] = set()
    for index in range(0, len(world), max(1, len(world) // 40)):
        env.reset(index)
        obs = observer.observe(env)
        for text in (obs["panorama_text"], obs["remote_objects"]):
            assert not re.search(r"\b(misc|unlabeled)\b", text), text
            words.update(re.findall(r"[a-z][a-z ]+(?= \()", text))
    named = {w.strip() for w in words}
    assert {"picture", "door"} & named, sorted(named)[:40]

"""``grounding``'s own settings (``--policy-config``), which ablate its parts: the defaults are the
policy as it ran before it had settings (the same trajectories on the real val_unseen splits);
the instruction off makes every instruction of a path walk the same route; each evidence term
off changes some episodes; bad keys and values fail naming the policy, the key and what was
expected; ``_core.policy_settings`` and ``spatialnav policies`` list them; a resume with other
settings is refused; and ``scene_graph=predicted`` is ``grounding-predicted``."""

from __future__ import annotations

import hashlib
import json

import pytest
import spatialnav
from spatialnav import _core
from spatialnav.cli import main

#: The digest (see ``trajectory_digest``) of ``grounding``'s predictions on the real val_unseen
#: splits, recorded with main at b22adb1, before the policy had settings. A deliberate change
#: of the policy's behaviour updates these.
BEFORE_SETTINGS = {
    "SpatialNav/R2R-v0": "4a65e29d44d3f5738e4b1b988159416046f7bb61642ce3c715ef1b743520b365",
    "SpatialNav/REVERIE-v0": "6be60304ed9b1b5a54fdf41a523c94d256e9d7186287b243fc6a805441fb0a04",
}

#: The evidence terms of each task.
TERMS = {
    "SpatialNav/R2R-v0": ["target", "goal_room", "landmarks", "counts", "level"],
    "SpatialNav/REVERIE-v0": ["object", "object_room", "anchors", "level"],
}


class StopAtOnce:
    """A Python policy, whose configuration is its keyword arguments, not settings."""

    def act(self, obs):
        return "STOP"


def trajectory_digest(predictions: list[dict]) -> str:
    """The SHA-256 of every episode's viewpoints (and named object), sorted by instruction id."""
    lines = sorted(
        f"{p['instr_id']} {' '.join(v[0] for v in p['trajectory'])} {p.get('predObjId')}" for p in predictions
    )
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def walked(predictions: list[dict]) -> dict[str, tuple]:
    """Each episode's viewpoints and named object, by instruction id."""
    return {p["instr_id"]: (tuple(v[0] for v in p["trajectory"]), p.get("predObjId")) for p in predictions}


@pytest.fixture(scope="module")
def real_runs(data_dir, tmp_path_factory):
    """``grounding`` on a real val_unseen split under ``--policy-config`` items, each run once."""
    root = tmp_path_factory.mktemp("grounding-settings")
    done: dict[tuple, list[dict]] = {}

    def run(env: str, *config: str) -> list[dict]:
        key = (env, *config)
        if key not in done:
            out = root / f"run{len(done)}"
            argv = ["rollout", "--env", env, "--split", "val_unseen", "--data-dir", str(data_dir)]
            argv += ["--policy", "grounding", "--out", str(out), "--concurrency", "2", "--json"]
            if config:
                argv += ["--policy-config", *config]
            assert main(argv) == 0
            done[key] = json.loads((out / "predictions.json").read_text())
        return done[key]

    return run


@pytest.mark.parametrize("env", list(BEFORE_SETTINGS))
def test_the_defaults_walk_as_grounding_walked_before_it_had_settings(real_runs, env):
    assert trajectory_digest(real_runs(env)) == BEFORE_SETTINGS[env]
    every_default = [f"{s['key']}={json.dumps(s['default'])}" for s in _core.policy_settings("grounding")]
    assert trajectory_digest(real_runs(env, *every_default)) == BEFORE_SETTINGS[env]


def test_without_the_instruction_every_instruction_of_a_path_walks_one_route(real_runs):
    env = "SpatialNav/R2R-v0"
    blind, reading = walked(real_runs(env, "instruction=off")), walked(real_runs(env))
    # R2R gives each path three instructions from the same start and heading: `<path>_<k>`.
    by_path: dict[str, set] = {}
    for instr_id, route in blind.items():
        by_path.setdefault(instr_id.rsplit("_", 1)[0], set()).add(route)
    assert len(by_path) > 700
    assert all(len(routes) == 1 for routes in by_path.values())
    read_by_path: dict[str, set] = {}
    for instr_id, route in reading.items():
        read_by_path.setdefault(instr_id.rsplit("_", 1)[0], set()).add(route)
    assert sum(len(routes) > 1 for routes in read_by_path.values()) > 200
    changed = sum(blind[k] != reading[k] for k in reading)
    assert changed > len(reading) / 2, changed


@pytest.mark.parametrize(("env", "term"), [(env, term) for env, terms in TERMS.items() for term in terms])
def test_each_evidence_term_off_changes_some_episodes(real_runs, env, term):
    default, off = walked(real_runs(env)), walked(real_runs(env, f"{term}=false"))
    changed = sum(default[k] != off[k] for k in default)
    # A term changes the episodes where it fires, which are never all of them.
    assert 0 < changed < len(default), (term, changed)


def test_route_model_variants_change_the_routes(real_runs):
    env = "SpatialNav/R2R-v0"
    default = walked(real_runs(env))
    for variant in ("length", "off"):
        other = walked(real_runs(env, f"route_model={variant}"))
        assert sum(default[k] != other[k] for k in default) > 100, variant


def test_the_settings_are_listed_by_core_and_by_spatialnav_policies(capsys):
    settings = _core.policy_settings("grounding")
    assert [s["key"] for s in settings] == [
        "scene_graph",
        "instruction",
        "route_model",
        "target",
        "goal_room",
        "landmarks",
        "counts",
        "level",
        "object",
        "object_room",
        "anchors",
    ]
    by_key = {s["key"]: s for s in settings}
    assert by_key["instruction"] == {**by_key["instruction"], "values": ["on", "off"], "default": "on"}
    assert by_key["route_model"]["values"] == ["fitted", "length", "off"]
    assert by_key["target"]["type"] == "bool" and by_key["target"]["default"] is True
    assert all(s["help"] for s in settings)
    predicted = {s["key"]: s for s in _core.policy_settings("grounding-predicted")}
    assert predicted["scene_graph"]["default"] == "predicted"
    assert _core.policy_settings("oracle") == [] and _core.policy_settings("spatialnav") == []
    assert _core.resolve_policy_settings("grounding", {"target": False})["target"] is False
    assert _core.resolve_policy_settings("grounding")["instruction"] == "on"
    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    line = {row.split()[0]: row for row in out.splitlines()}
    assert (
        "--policy-config scene_graph=gt|predicted instruction=on|off route_model=fitted|length|off"
        in line["grounding"]
    )
    assert "target=true|false" in line["grounding"] and "anchors=true|false" in line["grounding"]
    assert "scene_graph=predicted|gt" in line["grounding-predicted"]
    assert "--policy-config" not in line["oracle"]


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (["instruction=maybe"], 'grounding: setting instruction="maybe": expected "on" or "off"'),
        (["route_model=refit"], 'setting route_model="refit": expected "fitted", "length" or "off"'),
        (["target=no"], 'grounding: setting target="no": expected true or false'),
        (["speed=2"], "grounding: unknown setting speed: its settings are scene_graph, instruction,"),
        (["template_dir=/tmp"], "grounding: unknown setting template_dir"),
    ],
)
def test_bad_settings_fail_naming_the_policy_the_key_and_what_was_expected(tmp_path, capsys, config, message):
    argv = ["rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "grounding", "--episodes", "2"]
    assert main([*argv, "--out", str(tmp_path / "x"), "--policy-config", *config]) != 0
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bad_settings_fail_from_python_too(tmp_path):
    world = spatialnav.World.builtin("r2r")
    with pytest.raises(_core.SpatialNavError, match='setting instruction="maybe": expected "on" or "off"'):
        _core.rollout(world, "grounding", episodes=2, settings={"instruction": "maybe"})
    with pytest.raises(_core.SpatialNavError, match="oracle: unknown setting a: it takes no settings"):
        _core.rollout(world, "oracle", episodes=2, settings={"a": 1})
    with pytest.raises(_core.SpatialNavError, match="keyword arguments"):
        _core.rollout(world, StopAtOnce, episodes=2, settings={"a": 1})
    with pytest.raises(_core.SpatialNavError, match="grounding: unknown setting colour"):
        _core.resolve_policy_settings("grounding", {"colour": "red"})


def test_a_resume_with_other_settings_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["rollout", "--env", "SpatialNav/Synthetic-R2R-v0", "--policy", "grounding", "--episodes", "4"]
    assert main([*argv, "--out", str(out), "--policy-config", "landmarks=false"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["policy_settings"]["landmarks"] is False and run["policy_settings"]["instruction"] == "on"
    assert json.loads((out / "metrics.json").read_text())["policy_settings"] == run["policy_settings"]
    capsys.readouterr()
    assert main([*argv, "--out", str(out), "--policy-config", "landmarks=true"]) != 0
    assert "holds a run of another setup" in capsys.readouterr().err
    # From Python, without the command's identity, the resolved settings still tell the runs apart.
    world = spatialnav.World.builtin("r2r")
    _core.rollout(world, "grounding", str(tmp_path / "py"), episodes=4, settings={"counts": False})
    with pytest.raises(_core.SpatialNavError, match="policy_settings was"):
        _core.rollout(world, "grounding", str(tmp_path / "py"), episodes=4)


def test_scene_graph_predicted_is_grounding_predicted(tmp_path):
    world = spatialnav.World.builtin("r2r")
    runs = {}
    for name, policy, settings in [
        ("named", "grounding-predicted", None),
        ("set", "grounding", {"scene_graph": "predicted"}),
        ("gt", "grounding", None),
    ]:
        _core.rollout(world, policy, str(tmp_path / name), episodes=30, seed=1, settings=settings)
        runs[name] = json.loads((tmp_path / name / "predictions.json").read_text())
        assert json.loads((tmp_path / name / "run.json").read_text())["observation"]["scene_graph"] == (
            "gt" if name == "gt" else "predicted"
        )
    assert walked(runs["named"]) == walked(runs["set"])
    assert walked(runs["named"]) != walked(runs["gt"])
    seen = _core.policy_observation("grounding", None, {"scene_graph": "predicted"})
    assert seen["scene_graph"] == "predicted"


def test_scene_graph_predicted_fails_on_real_scans_as_grounding_predicted_does(data_dir, tmp_path, capsys):
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--split", "val_unseen", "--data-dir", str(data_dir)]
    argv += ["--episodes", "2"]
    errors = []
    asked = [["grounding-predicted"], ["grounding", "--policy-config", "scene_graph=predicted"]]
    for n, policy in enumerate(asked):
        assert main([*argv, "--out", str(tmp_path / str(n)), "--policy", *policy]) != 0
        errors.append(capsys.readouterr().err)
    assert "no point cloud" in errors[0]
    # The same refusal, in the name of the policy the run asked for.
    assert errors[1] == errors[0].replace("policy grounding-predicted:", "policy grounding:")
    assert "policy grounding:" in errors[1]

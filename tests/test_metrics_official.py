"""spatialnav's discrete metrics against Python ports of the official evaluators.

Prediction sets are generated deterministically (tests/reference/make_prediction_sets.py) on
R2R and REVERIE val_unseen, scored by tests/reference/official_eval.py (Matterport3DSimulator
``tasks/R2R/eval.py``, google-research ``r4r``, REVERIE ``eval_release.py``) and by
``spatialnav._core.evaluate``; every metric must agree to 1e-9.

Where the official code cannot score a set (r4r CLS raises on a viewpoint repeated by turning
in place), that metric is compared with the official CLS of the trajectories without the
repeats, which is how spatialnav defines it. Sets the official evaluators reject must be
rejected by spatialnav too.

Skips when the data directory (SPATIALNAV_DATA or ../shared/data) or the spatialnav module is
missing; a missing data directory fails instead when SPATIALNAV_REQUIRE_DATA=1.
"""

import json
import os
import sys

import pytest
from conftest import skip_without_data

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "reference"))

import make_prediction_sets as mps  # noqa: E402
import official_eval as oe  # noqa: E402

SPLIT = "val_unseen"
TOL = 1e-9
DATA = oe.default_data_dir()
HAVE_R2R = bool(DATA) and os.path.isfile(os.path.join(DATA, "r2r", "R2R_%s.json" % SPLIT))
HAVE_REVERIE = bool(DATA) and os.path.isfile(os.path.join(DATA, "reverie", "BBox_%s_scans.json" % SPLIT))


@pytest.fixture(autouse=True, scope="module")
def _needs_r2r():
    # A fixture rather than a skipif mark, so that SPATIALNAV_REQUIRE_DATA=1 can fail the module.
    if not HAVE_R2R:
        skip_without_data(
            "no R2R %s data in %s (set SPATIALNAV_DATA or provide ../shared/data)" % (SPLIT, DATA)
        )


KEYS = {
    "r2r": {"TL", "NE", "OE", "OSR", "SR", "SPL", "nDTW", "SDTW", "CLS"},
    "reverie": {"TL", "OSR", "SR", "SPL", "RGS", "RGSPL"},
}


def _needs(name):
    if mps.task_of(name) == "reverie" and not HAVE_REVERIE:
        skip_without_data("no REVERIE %s data in %s" % (SPLIT, DATA))


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    names = [n for n in mps.VALID + mps.INVALID if HAVE_REVERIE or mps.task_of(n) == "r2r"]
    return mps.make_sets(str(tmp_path_factory.mktemp("prediction_sets")), DATA, SPLIT, names=names)


@pytest.fixture(scope="module")
def core():
    try:
        from spatialnav import _core
    except ImportError as err:
        pytest.skip("skipping: spatialnav is not importable (%s); build it with maturin" % err)
    if not hasattr(_core, "evaluate"):
        pytest.skip("skipping: this spatialnav build has no _core.evaluate")
    return _core


def ours(core, name, path, subset=False):
    return core.evaluate(mps.task_of(name), SPLIT, str(path), DATA, subset)


def test_generation_is_deterministic(sets, tmp_path):
    again = mps.make_sets(str(tmp_path), DATA, SPLIT, names=["r2r_random_walk", "r2r_mixed"])
    for name, path in again.items():
        with open(path) as a, open(sets[name]) as b:
            assert a.read() == b.read(), name


def test_port_reproduces_known_values(sets):
    shortest = oe.evaluate("r2r", SPLIT, sets["r2r_shortest"], DATA)["summary"]
    assert abs(shortest["TL"] - 9.479686302659548) < TOL
    assert abs(shortest["nDTW"] - 0.9985834258375851) < TOL
    assert shortest["NE"] == 0 and shortest["SR"] == 1 and shortest["SPL"] == 1
    stop = oe.evaluate("r2r", SPLIT, sets["r2r_stop"], DATA)["summary"]
    assert abs(stop["NE"] - 9.479686302659548) < TOL and stop["TL"] == 0
    assert ("%.12f" % stop["nDTW"]).startswith("0.2254")
    reference = oe.evaluate("r2r", SPLIT, sets["r2r_reference"], DATA)["summary"]
    assert ("%.12f" % reference["SPL"]).startswith("0.9984")


@pytest.mark.parametrize("name", mps.VALID)
def test_metrics_match_official(name, sets, core):
    _needs(name)
    official = oe.evaluate(mps.task_of(name), SPLIT, sets[name], DATA)
    mine = ours(core, name, sets[name])
    assert mine["episodes"] == official["episodes"]
    assert set(mine["summary"]) == KEYS[mps.task_of(name)]
    assert list(mine["warnings"]) == []
    expected = dict(official["summary"])
    # Metrics the official code raised on: compare with its value on repeat-free trajectories.
    expected.update(official["extensions"])
    assert set(expected) == set(mine["summary"])
    wrong = {
        k: (mine["summary"][k], v) for k, v in expected.items() if not abs(mine["summary"][k] - v) <= TOL
    }
    assert not wrong, "%s: ours vs official: %s (official crashed on: %s)" % (
        name,
        wrong,
        official["crashed"],
    )


@pytest.mark.parametrize("name", mps.INVALID)
def test_sets_the_official_rejects_are_rejected(name, sets, core):
    _needs(name)
    with pytest.raises((AssertionError, KeyError)):
        oe.evaluate(mps.task_of(name), SPLIT, sets[name], DATA)
    with pytest.raises(Exception) as err:
        ours(core, name, sets[name])
    message = str(err.value)
    with open(sets[name]) as f:
        preds = json.load(f)
    if name.endswith("missing"):
        assert "no prediction" in message, message
    else:
        # Every prediction of these sets is invalid: the first episode's is reported.
        first = preds[0]
        assert first["instr_id"] in message, message
        if name.endswith("jump"):
            assert all(step[0] in message for step in first["trajectory"]), message
        else:
            assert first["trajectory"][0][0] in message, message


def test_subset_unknown_and_repeated_ids(sets, core, tmp_path):
    with open(sets["r2r_shortest"]) as f:
        preds = json.load(f)
    few = preds[:10] + [{"instr_id": "0_0", "trajectory": preds[0]["trajectory"]}, preds[3]]
    path = tmp_path / "few.json"
    path.write_text(json.dumps(few))
    with pytest.raises(Exception) as err:
        ours(core, "r2r_few", path, subset=False)
    assert "2339 of 2349" in str(err.value), str(err.value)
    report = ours(core, "r2r_few", path, subset=True)
    assert report["episodes"] == 10
    assert report["summary"]["SR"] == 1.0 and report["summary"]["SPL"] == 1.0
    warnings = " ".join(report["warnings"])
    assert "0_0" in warnings and preds[3]["instr_id"] in warnings, warnings

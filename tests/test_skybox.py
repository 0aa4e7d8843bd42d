"""Views from Matterport3D skyboxes (observation setting ``views=skybox``), without licensed
data: ``spatialnav generate --skyboxes`` renders each viewpoint's six faces from the house's
mesh in MatterSim's layout, and the views sampled from them must match the views rendered
from the mesh at the same pose, while a rotated or swapped face must not. The strip that
MatterSim's ``downsize_skybox.py`` writes reads to the same views, a missing or broken face is
an error naming the file, and a scan laid out as a real one (no scene folder) shows its
compass from the skyboxes alone."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import spatialnav
from spatialnav import _core
from spatialnav.cli import main

PIL = pytest.importorskip("PIL.Image", reason="Pillow (a matplotlib dependency) rewrites the faces")

# Headings of the probe episodes: two on the ring of cached views, two between them.
HEADINGS = [0.0, math.pi / 4, 1.234, 4.0]
PSNR_FLOOR = 30.0


def skybox_folder(data: Path, scan: str) -> Path:
    return data / "mp3d" / "v1" / "scans" / scan / "matterport_skybox_images"


def face(data: Path, scan: str, viewpoint: str, k: int) -> Path:
    return skybox_folder(data, scan) / f"{viewpoint}_skybox{k}_sami.jpg"


def write_probe_episodes(data: Path, scan: str, connectivity: Path) -> list[str]:
    """``R2R_probe.json``: one episode per (viewpoint, heading) from three viewpoints of
    ``scan``, each walking one edge; returns the viewpoints, episode order."""
    records = json.loads(connectivity.read_text())
    starts = []
    for i in (0, len(records) // 2, len(records) - 1):
        r = records[i]
        j = next(j for j, open_ in enumerate(r["unobstructed"]) if open_)
        starts.append((r["image_id"], records[j]["image_id"]))
    episodes, viewpoints = [], []
    for n, ((a, b), heading) in enumerate((s, h) for s in starts for h in HEADINGS):
        episodes.append(
            {
                "distance": 1.0,
                "scan": scan,
                "path_id": 90_000 + n,
                "path": [a, b],
                "heading": heading,
                "instructions": ["walk one step"],
            }
        )
        viewpoints.append(a)
    (data / "R2R_probe.json").write_text(json.dumps(episodes))
    return viewpoints


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, str, list[str]]:
    data = tmp_path_factory.mktemp("skyboxes") / "houses"
    argv = ["generate", "--houses", "2", "--points", "0", "--skyboxes", "--quiet", "--out", str(data)]
    assert main(argv) == 0
    scan = json.loads((data / "dataset.json").read_text())["val_unseen_scenes"][0]
    connectivity = data / "connectivity" / f"{scan}_connectivity.json"
    return data, scan, write_probe_episodes(data, scan, connectivity)


def views_of(data: Path, views: str, episodes: range) -> list[list[np.ndarray]]:
    """The 8 views ("seq") at the start of each probe episode, from ``views``."""
    world = spatialnav.World("r2r", "probe", str(data))
    env = _core.DiscreteEnv(world, world.max_degree, world.max_visible_objects)
    observer = _core.Observer({"panorama": "seq", "views": views}, str(data))
    out = []
    for i in episodes:
        env.reset(i)
        out.append(observer.observe(env)["views"])
    return out


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def psnrs(data: Path, episodes: range, reference: Path | None = None) -> list[list[float]]:
    """Per episode, the PSNR of each skybox view against the mesh's (of ``reference``'s mesh,
    default ``data``'s)."""
    sky = views_of(data, "skybox", episodes)
    mesh = views_of(reference or data, "mesh", episodes)
    return [[psnr(a, b) for a, b in zip(s, m, strict=True)] for s, m in zip(sky, mesh, strict=True)]


def test_skybox_views_match_the_mesh_views(dataset):
    data, scan, viewpoints = dataset
    assert face(data, scan, viewpoints[0], 5).read_bytes()[:2] == b"\xff\xd8"
    assert PIL.open(face(data, scan, viewpoints[0], 0)).size == (512, 512)
    table = psnrs(data, range(len(viewpoints)))
    for i, row in enumerate(table):
        heading = HEADINGS[i % len(HEADINGS)]
        print(f"{viewpoints[i][:8]} heading {heading:.3f}: " + " ".join(f"{p:.1f}" for p in row))
        assert len(row) == 8
        assert min(row) >= PSNR_FLOOR, (viewpoints[i], heading, row)


def rewritten(path: Path, change) -> bytes:
    """Rewrites the JPEG at ``path`` through ``change`` (a PIL image → image); returns the
    original bytes."""
    old = path.read_bytes()
    change(PIL.open(path).convert("RGB")).save(path, quality=95)
    return old


@pytest.mark.parametrize("how", ["rotated", "swapped"])
def test_a_rotated_or_swapped_face_does_not_match(dataset, how):
    data, scan, viewpoints = dataset
    vp = viewpoints[0]
    saved = {k: face(data, scan, vp, k).read_bytes() for k in range(6)}
    try:
        if how == "rotated":
            # Face 3 faces the camera's front: turned by 90° it shows the right things askew.
            rewritten(face(data, scan, vp, 3), lambda im: im.transpose(PIL.Transpose.ROTATE_90))
        else:
            # Faces 2 and 4 are the camera's left and right.
            face(data, scan, vp, 2).write_bytes(saved[4])
            face(data, scan, vp, 4).write_bytes(saved[2])
        table = psnrs(data, range(len(HEADINGS)))
        print(how, [f"{min(row):.1f}" for row in table])
        assert all(min(row) < PSNR_FLOOR for row in table), table
    finally:
        for k, b in saved.items():
            face(data, scan, vp, k).write_bytes(b)


@pytest.mark.parametrize("how", ["missing", "garbage", "truncated"])
def test_a_missing_or_broken_face_names_the_file(dataset, how):
    data, scan, viewpoints = dataset
    path = face(data, scan, viewpoints[0], 1)
    saved = path.read_bytes()
    try:
        if how == "missing":
            path.unlink()
        elif how == "garbage":
            path.write_bytes(b"this is not a JPEG at all")
        else:
            path.write_bytes(saved[: len(saved) // 3])
        with pytest.raises(spatialnav.SpatialNavError) as err:
            views_of(data, "skybox", range(1))
        assert path.name in str(err.value), err.value
        assert ("missing" if how == "missing" else "not a readable JPEG") in str(err.value)
    finally:
        path.write_bytes(saved)


def test_the_strip_reads_to_the_same_views(dataset):
    data, scan, viewpoints = dataset
    vp = viewpoints[0]
    episodes = range(len(HEADINGS))
    from_faces = views_of(data, "skybox", episodes)
    # As downsize_skybox.py writes it: each face resized to 512² (INTER_AREA: box filter),
    # faces 0-5 left to right, JPEG at OpenCV's default quality 95.
    faces = [PIL.open(face(data, scan, vp, k)).convert("RGB") for k in range(6)]
    faces = [f.resize((512, 512), PIL.Resampling.BOX) for f in faces]
    strip = np.concatenate([np.asarray(f) for f in faces], axis=1)
    strip_path = skybox_folder(data, scan) / f"{vp}_skybox_small.jpg"
    PIL.fromarray(strip).save(strip_path, quality=95)
    aside = data / "faces-aside"
    aside.mkdir()
    try:
        # The strip alone: the six faces are moved away.
        for k in range(6):
            shutil.move(face(data, scan, vp, k), aside / f"{k}.jpg")
        from_strip = views_of(data, "skybox", episodes)
        pairs = zip(from_strip, from_faces, strict=True)
        table = [[psnr(a, b) for a, b in zip(s, f, strict=True)] for s, f in pairs]
        print("strip vs faces", [f"{min(row):.1f}" for row in table])
        assert all(min(row) >= 38.0 for row in table), table
        assert all(min(row) >= PSNR_FLOOR for row in psnrs(data, episodes))
    finally:
        strip_path.unlink()
        for k in range(6):
            shutil.move(aside / f"{k}.jpg", face(data, scan, vp, k))
        aside.rmdir()


def real_layout(data: Path, scan: str, root: Path, skyboxes: bool) -> Path:
    """A data directory laid out as the real scans are: the scan's connectivity file, the
    probe episodes and (when ``skyboxes``) its skybox folder, but no scene folder."""
    (root / "connectivity").mkdir(parents=True)
    name = f"{scan}_connectivity.json"
    shutil.copy(data / "connectivity" / name, root / "connectivity" / name)
    shutil.copy(data / "R2R_probe.json", root / "R2R_probe.json")
    if skyboxes:
        (root / "mp3d" / "v1" / "scans").mkdir(parents=True)
        (root / "mp3d" / "v1" / "scans" / scan).symlink_to(skybox_folder(data, scan).parent)
    return root


def test_a_scan_without_a_mesh_shows_its_skyboxes(dataset, tmp_path):
    data, scan, viewpoints = dataset
    real = real_layout(data, scan, tmp_path / "real", skyboxes=True)
    world = spatialnav.World("r2r", "probe", str(real))
    # "auto" finds the skyboxes where there is no mesh; the check before a run accepts them.
    for config in ({"panorama": "compass"}, {"panorama": "seq", "views": "skybox"}):
        _core.Observer(config, str(real)).check(world)
    table = psnrs(real, range(len(HEADINGS)), reference=data)
    assert all(min(row) >= PSNR_FLOOR for row in table), table
    env = _core.DiscreteEnv(world, world.max_degree, world.max_visible_objects)
    compass = _core.Observer({"panorama": "compass"}, str(real)).observe(env)["compass"]
    side = spatialnav.spaces.observation_config({"panorama": "compass"})["compass_size"]
    assert compass.shape == (side, side, 3) and compass.std() > 10
    # Asking for the mesh there is refused, naming both ways out.
    with pytest.raises(spatialnav.SpatialNavError, match="has no mesh here"):
        _core.Observer({"panorama": "compass", "views": "mesh"}, str(real)).check(world)


def test_a_scan_with_neither_mesh_nor_skyboxes_names_both_ways_out(dataset, tmp_path):
    data, scan, _ = dataset
    bare = real_layout(data, scan, tmp_path / "bare", skyboxes=False)
    world = spatialnav.World("r2r", "probe", str(bare))
    with pytest.raises(spatialnav.SpatialNavError) as err:
        _core.Observer({"panorama": "compass"}, str(bare)).check(world)
    text = str(err.value)
    assert f"scenes/{scan}/mesh.glb" in text and f"mp3d/v1/scans/{scan}/matterport_skybox_images/" in text
    assert "views=skybox" in text and "spatialnav-text" in text, text
    # views=skybox names the folder it looked in, on a generated dataset too.
    with pytest.raises(spatialnav.SpatialNavError, match="views=skybox, but there are no skybox images"):
        _core.Observer({"panorama": "seq", "views": "skybox"}, str(bare)).check(world)


def test_views_is_a_setting_with_auto_by_default():
    assert spatialnav.spaces.observation_config({"panorama": "seq"})["views"] == "auto"
    assert spatialnav.spaces.observation_config({"panorama": "seq", "views": "skybox"})["views"] == "skybox"
    with pytest.raises(spatialnav.SpatialNavError, match="expected auto, mesh or skybox"):
        spatialnav.spaces.observation_config({"views": "photo"})


def test_a_pose_off_the_viewpoints_has_no_skybox(dataset):
    data, scan, _ = dataset
    world = _core.ContinuousWorld.from_dataset(str(data), "val_unseen", "r2r-ce")
    env = _core.ContinuousEnv(world)
    env.reset(0)
    # A continuous agent stands anywhere: the mesh renders its pose, a skybox cannot.
    assert _core.Observer({"panorama": "seq", "views": "mesh"}, str(data)).observe_continuous(env)["views"]
    with pytest.raises(spatialnav.SpatialNavError, match="not at a viewpoint"):
        _core.Observer({"panorama": "seq", "views": "skybox"}, str(data)).observe_continuous(env)

"""Shared fixtures: the real data directory (tests skip with a message when it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

spatialnav = pytest.importorskip(
    "spatialnav", reason="the spatialnav package is not installed (pip install .)"
)


def _data_dir() -> Path | None:
    found = os.environ.get("SPATIALNAV_DATA") or spatialnav.default_data_dir()
    if found is None:
        here = Path(__file__).resolve().parent.parent / ".." / "shared" / "data"
        found = str(here) if here.is_dir() else None
    return Path(found).resolve() if found else None


@pytest.fixture(scope="session")
def data_dir() -> Path:
    found = _data_dir()
    if found is None or not (found / "mp3d" / "connectivity").is_dir():
        pytest.skip("no data directory: set SPATIALNAV_DATA to the folder with mp3d/, r2r/, reverie/")
    return found


@pytest.fixture(scope="session")
def r2r_world(data_dir):
    return spatialnav.World("r2r", "val_unseen", str(data_dir))


@pytest.fixture(scope="session")
def reverie_world(data_dir):
    return spatialnav.World("reverie", "val_unseen", str(data_dir))

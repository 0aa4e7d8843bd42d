"""Shared fixtures: the real data directory (tests skip with a message when it is absent, and
fail instead when SPATIALNAV_REQUIRE_DATA=1, as tests/run.sh sets whenever it found the data)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import NoReturn

import pytest

REQUIRE_DATA_VAR = "SPATIALNAV_REQUIRE_DATA"


def skip_without_data(reason: str) -> NoReturn:
    """Skips the calling test for want of real data, or fails it when SPATIALNAV_REQUIRE_DATA=1:
    a run that found the data must not pass by skipping the tests that read it."""
    if os.environ.get(REQUIRE_DATA_VAR) == "1":
        pytest.fail(f"the data is required ({REQUIRE_DATA_VAR}=1) but missing: {reason}", pytrace=False)
    pytest.skip(reason)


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
        where = "" if found is None else f" ({found} has no mp3d/connectivity)"
        skip_without_data(
            f"no data directory{where}: set SPATIALNAV_DATA to the folder with mp3d/, r2r/, reverie/"
        )
    return found


@pytest.fixture(scope="session")
def r2r_world(data_dir):
    return spatialnav.World("r2r", "val_unseen", str(data_dir))


@pytest.fixture(scope="session")
def reverie_world(data_dir):
    return spatialnav.World("reverie", "val_unseen", str(data_dir))

"""Content-addressed files of a report: every image written once, under its hash.

Design: a plan is drawn once per floor and shared by every episode on it, and a compass image
or map repeats whenever an agent stands in the same place; naming a file by the first 16 hex
digits of its SHA-256 (``img/<hash>.png``) makes each one a single file however many pages show
it, and makes a rebuilt report write the same names.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


class AssetStore:
    """Writes images under ``<out>/img/`` by content; counts what it wrote and what it shared."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.folder = out / "img"
        self.folder.mkdir(parents=True, exist_ok=True)
        self._seen: set[str] = set()
        #: Files written, and requests answered by a file already written.
        self.written = 0
        self.shared = 0

    def put(self, data: bytes, suffix: str = ".png") -> str:
        """The path of ``data``'s file, relative to the report's root (``img/<hash>.png``)."""
        name = hashlib.sha256(data).hexdigest()[:16] + suffix
        if name in self._seen:
            self.shared += 1
        else:
            self._seen.add(name)
            path = self.folder / name
            # A file of that name from an earlier build holds the same bytes.
            if not path.is_file() or path.stat().st_size != len(data):
                path.write_bytes(data)
            self.written += 1
        return f"img/{name}"


__all__ = ["AssetStore"]

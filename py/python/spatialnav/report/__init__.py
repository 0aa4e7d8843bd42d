"""``spatialnav report RUN_OR_SWEEP_DIR --out HTML_DIR``: a static HTML report of a run or a sweep.

Design: one stage per module, each a plain function of the previous one's output.
:mod:`.sources` reads a run folder (``run.json``, ``episodes.jsonl``, ``metrics.json``) or a
sweep folder (``sweep.json``, each cell's shards, ``tables/``, ``plots/``) into plain data and
names the file and line of anything malformed; :mod:`.select` decides, with a seed, which
episodes get step images (failures first, then a sample of the rest); :mod:`.assets` writes every
image once under its content hash; :mod:`.build` renders the pages. Everything drawn comes from
Rust (``_core.EpisodeMaps`` for the plans and paths in pixels, ``_core.replay_episode`` for a
step's observations and prompt): this package only places them on pages.

Safety: every page goes through Jinja2 with autoescaping on, and nothing a record holds is
marked safe; data the script reads is embedded as ``<script type="application/json">`` with
``<``, ``>`` and ``&`` escaped, and read with ``JSON.parse``. The script only reorders and hides
rows, so the report reads as a plain table with scripts off. No page loads anything from the
network: the report opens from ``file://`` and can be copied as it is.
"""

from .command import add_report_command

__all__ = ["add_report_command"]

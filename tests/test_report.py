"""``spatialnav report``: the HTML report of runs and sweeps on every env family, opened in
headless Chromium (no console output, the script ran, the screenshot shows the page), text that
tries to inject markup shown as text, the bounded choice of step images shared by content, and
malformed folders refused with the file and line named."""

from __future__ import annotations

import hashlib
import html
import json
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import pytest
from conftest import skip_without_data
from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer, default_reply

ENV = "SpatialNav/Synthetic-R2R-v0"
LOW_LEVEL = "SpatialNav/Synthetic-R2R-CE-v0"
WAYPOINTS = "SpatialNav/Synthetic-R2R-CE-Waypoint-v0"
SCRIPT = "<script>alert(1)</script>"
THOUGHT = "</script><img src=x onerror=alert(2)>"


def rollout(out: Path, policy: str = "grounding", episodes: int = 5, env: str = ENV, *extra: str) -> Path:
    argv = ["rollout", "--env", env, "--policy", policy, "--episodes", str(episodes), "--out", str(out)]
    assert main([*argv, *extra]) == 0
    return out


def report(source: Path, out: Path, *extra: str) -> int:
    return main(["report", str(source), "--out", str(out), *extra])


@pytest.fixture(scope="module")
def grounding_run(tmp_path_factory) -> Path:
    return rollout(tmp_path_factory.mktemp("run") / "g")


def records_of(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()]


def episode_pages(out: Path) -> list[Path]:
    return sorted((out / "episodes").glob("*.html"))


def local_links(page: Path) -> list[str]:
    """The href and src values of a page that name a file (not an anchor)."""
    text = page.read_text(encoding="utf-8")
    found = re.findall(r'(?:href|src)="([^"#]+)"', text)
    return [html.unescape(v) for v in found if not v.startswith(("http:", "https:", "data:"))]


def assert_links_resolve(out: Path) -> None:
    for page in out.rglob("*.html"):
        for link in local_links(page):
            assert (page.parent / link).resolve().is_file(), f"{page}: broken link {link}"
            assert (page.parent / link).resolve().is_relative_to(out.resolve()), f"{page}: {link} leaves"


# -- Chromium --------------------------------------------------------------------------------


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        # Not a data matter: SPATIALNAV_REQUIRE_DATA leaves this a skip.
        pytest.skip("chromium is not installed (tests/run.sh installs it with apt where it can)")
    return found


def open_in_chromium(page: Path, tmp_path: Path, fragment: str = "") -> tuple[list[str], str, Path]:
    """Loads ``page`` (with ``#fragment``) from file:// twice: a screenshot (returning the
    console lines of its log) and a DOM dump (returning the DOM after the script ran)."""
    browser = chromium()
    flags = ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1280,900"]
    shot = tmp_path / f"{page.stem}-shot.png"
    url = page.resolve().as_uri() + (f"#{fragment}" if fragment else "")
    logged = subprocess.run(
        [browser, *flags, "--enable-logging=stderr", "--v=0", f"--screenshot={shot}", url],
        capture_output=True,
        text=True,
        timeout=120,
    )
    console = [line for line in logged.stderr.splitlines() if "CONSOLE" in line]
    dumped = subprocess.run([browser, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert dumped.returncode == 0, dumped.stderr[-2000:]
    return console, dumped.stdout, shot


def png_colours(path: Path) -> tuple[set, tuple]:
    """The distinct colours of a screenshot and the colour of its top band."""
    image = pytest.importorskip("PIL.Image").open(path).convert("RGB")
    colours = {c for _, c in image.getcolors(maxcolors=1 << 20)}
    return colours, image.getpixel((image.width // 2, 4))


# -- a run -----------------------------------------------------------------------------------


def test_a_run_report_lists_every_episode_and_opens_in_chromium_without_console_output(
    grounding_run, tmp_path, capsys
):
    out = tmp_path / "report"
    assert report(grounding_run, out) == 0
    err = capsys.readouterr().err
    assert re.search(r"report: 6 pages, [\d.]+ MB .*, [\d.]+ s -> ", err), err
    index = (out / "index.html").read_text(encoding="utf-8")
    ids = [r["instr_id"] for r in records_of(grounding_run)]
    assert index.count('<tr data-row="') == 5
    for instr_id in ids:
        assert f">{html.escape(instr_id)}</a>" in index
    pages = episode_pages(out)
    assert len(pages) == 5
    for page in pages:
        text = page.read_text(encoding="utf-8")
        # The path over the plan: a plan image, the reference and the agent's path.
        assert '<image href="../img/' in text and 'class="ref"' in text and 'class="agent"' in text
    assert_links_resolve(out)

    console, dom, shot = open_in_chromium(out / "index.html", tmp_path)
    # The report's script logs nothing, so every console line (Chromium logs all levels alike,
    # errors and uncaught exceptions included) is a fault.
    assert console == [], console
    # The script ran: it wrote the count and showed the filters.
    assert "5 of 5 episodes" in dom
    assert '<form id="controls" class="controls">' in dom
    colours, band = png_colours(shot)
    assert len(colours) > 8, "the screenshot is blank"
    assert band == (0x1F, 0x3A, 0x5F), f"no header band at the top of the screenshot: {band}"

    console, dom, _ = open_in_chromium(pages[0], tmp_path)
    assert console == [], console
    assert "<svg" in dom and "<polyline" in dom


def test_the_index_sorts_and_filters_as_its_address_says(tmp_path):
    run = rollout(tmp_path / "g12", "grounding", 12)
    out = tmp_path / "report"
    assert report(run, out, "--failures", "0", "--sample", "0") == 0
    # The index lists the episodes by instr_id; a row's data-row is its place there.
    records = sorted(records_of(run), key=lambda r: r["instr_id"])
    index = out / "index.html"
    # The rows in the dumped DOM, in their order: (record index, hidden).
    row = re.compile(r'<tr data-row="(\d+)" class="(?:ok|fail)"( hidden="")?>')

    console, dom, _ = open_in_chromium(index, tmp_path, "sort=NE&order=desc")
    assert console == [], console
    shown = [int(i) for i, hidden in row.findall(dom) if not hidden]
    errors = [records[i]["score"]["NE"] for i in shown]
    assert len(shown) == len(records) and errors == sorted(errors, reverse=True), errors
    assert 'data-name="NE" class="num" tabindex="0" title="sort by this column" aria-sort="descending"' in dom

    failed = sum(r["score"]["SR"] == 0 for r in records)
    assert 0 < failed < len(records), "the check needs both outcomes"
    _, dom, _ = open_in_chromium(index, tmp_path, "success=no&sort=TL")
    shown = [int(i) for i, hidden in row.findall(dom) if not hidden]
    assert len(shown) == failed and all(records[i]["score"]["SR"] == 0 for i in shown)
    lengths = [records[i]["score"]["TL"] for i in shown]
    assert lengths == sorted(lengths)
    assert f"{failed} of {len(records)} episodes" in dom


def test_the_index_works_as_a_plain_table_without_the_script(grounding_run, tmp_path):
    out = tmp_path / "report"
    assert report(grounding_run, out) == 0
    index = (out / "index.html").read_text(encoding="utf-8")
    # Filters need the script: hidden until it runs; the count says what the table holds.
    assert '<form id="controls" class="controls" hidden>' in index
    assert '<p id="count" class="count">5 episodes</p>' in index
    data = re.search(r'<script type="application/json" id="episodes-data">(.*?)</script>', index, re.S)
    rows = json.loads(data.group(1))
    assert len(rows) == 5 and all(len(r["keys"]) == len(rows[0]["keys"]) for r in rows)


# -- text is data ----------------------------------------------------------------------------


def hostile_copy(run: Path, folder: Path) -> Path:
    """A copy of ``run`` whose first record's instruction and first thought try to inject markup."""
    shutil.copytree(run, folder)
    records = records_of(run)
    records[0]["instruction"] = f"{SCRIPT} walk to the kitchen & stop"
    records[0]["steps"][0]["thought"] = THOUGHT
    (folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return folder


def test_instructions_and_thoughts_that_hold_markup_show_as_text(grounding_run, tmp_path):
    run = hostile_copy(grounding_run, tmp_path / "hostile")
    out = tmp_path / "report"
    assert report(run, out, "--steps", "all") == 0
    for path in out.rglob("*"):
        if path.suffix in (".html", ".js", ".css"):
            text = path.read_text(encoding="utf-8")
            assert "<script>alert" not in text and "<img src=x" not in text, path
            assert "onerror=alert(2)>" not in text.replace("onerror=alert(2)&gt;", ""), path
    first = records_of(run)[0]
    page = out / "episodes" / f"{first['instr_id']}.html"
    text = page.read_text(encoding="utf-8")
    assert html.escape(THOUGHT) in text and html.escape(SCRIPT) in text
    # The data the script reads gives back the exact text.
    index = (out / "index.html").read_text(encoding="utf-8")
    data = re.search(r'<script type="application/json" id="episodes-data">(.*?)</script>', index, re.S)
    assert any(SCRIPT.lower() in row["text"] for row in json.loads(data.group(1)))

    for opened in (out / "index.html", page):
        console, dom, _ = open_in_chromium(opened, tmp_path)
        assert console == [], console  # alert() would have logged nothing, an error would
        assert '<img src="x"' not in dom and "onerror" not in dom.replace("onerror=alert(2)&gt;", "")
        # Only the page's own scripts: the data block (on the index) and report.js.
        assert len(re.findall(r"<script\b", dom)) == (2 if opened.name == "index.html" else 1)
        assert html.escape(SCRIPT) in dom


def hostile_reply(body: dict) -> str:
    reply = json.loads(default_reply(body))
    reply["thought"] = THOUGHT
    return json.dumps(reply)


def test_an_llm_run_shows_its_prompts_and_its_cached_replies_as_text(tmp_path):
    run, cache = tmp_path / "llm", tmp_path / "cache"
    with OpenAIServer(reply=hostile_reply) as server:
        argv = ["--llm-base-url", server.base_url, "--llm-model", "loopback-model", "--cache", str(cache)]
        rollout(run, "spatialnav", 2, ENV, *argv)
    out = tmp_path / "report"
    assert report(run, out, "--steps", "all", "--cache", str(cache)) == 0
    page = episode_pages(out)[0]
    text = page.read_text(encoding="utf-8")
    # The prompt as the run sent it, its images shown, and the model's reply from the cache.
    assert "the prompt the run sent (its SHA-256 matches)" in text and "<h5>user</h5>" in text
    assert "Reply <small>(from the run's response cache)</small>" in text
    assert html.escape(json.dumps(THOUGHT)[1:-1]) in text and THOUGHT not in text
    console, dom, _ = open_in_chromium(page, tmp_path)
    assert console == [], console
    assert '<img src="x"' not in dom and len(re.findall(r"<script\b", dom)) == 1

    bare = tmp_path / "bare"
    assert report(run, bare, "--steps", "all") == 0  # without the cache: no reply, and why
    text = episode_pages(bare)[0].read_text(encoding="utf-8")
    assert "from the run's response cache" not in text and "build with <code>--cache</code>" in text


# -- bounded size ----------------------------------------------------------------------------


def detailed_pages(out: Path) -> set[str]:
    return {p.stem for p in episode_pages(out) if 'class="view"' in p.read_text(encoding="utf-8")}


def test_step_images_go_to_a_bounded_seeded_choice_and_are_written_once(tmp_path):
    run = rollout(tmp_path / "r", "random", 8, ENV, "--seed", "3")
    records = records_of(run)
    failed = {r["instr_id"] for r in records if not r["score"]["SR"]}
    assert len(failed) >= 2, "the random walk should fail most episodes"

    small = tmp_path / "small"
    assert report(run, small, "--failures", "1", "--sample", "1", "--seed", "5") == 0
    chosen = detailed_pages(small)
    assert len(chosen) == 2 and len(chosen & failed) >= 1
    assert len(episode_pages(small)) == 8  # every episode keeps its page
    again = tmp_path / "again"
    assert report(run, again, "--failures", "1", "--sample", "1", "--seed", "5") == 0
    assert detailed_pages(again) == chosen  # the same seed, the same choice

    every = tmp_path / "every"
    assert report(run, every, "--steps", "all") == 0
    assert detailed_pages(every) == {r["instr_id"] for r in records if r["steps"]}
    files = sorted((every / "img").iterdir())
    assert all(p.name == hashlib.sha256(p.read_bytes()).hexdigest()[:16] + ".png" for p in files)
    shown = [link for page in episode_pages(every) for link in local_links(page) if "/img/" in link]
    # Far more images shown than files: plans and repeated views are shared.
    assert len(shown) > len(files) and {Path(s).name for s in shown} == {p.name for p in files}
    # Named by content: the smaller build's files are the same files.
    assert {p.name for p in (small / "img").iterdir()} <= {p.name for p in files}


# -- a sweep ---------------------------------------------------------------------------------


SWEEP = """
    title = "two policies"
    layout = "cells"
    reference = "policy=grounding"

    [base]
    env = "SpatialNav/Synthetic-R2R-v0"
    sample = { n = 4, seed = 1 }

    [grid]
    policy = ["grounding", "random"]
"""


def test_a_sweep_report_links_every_cell_with_its_tables_and_plots(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(textwrap.dedent(SWEEP), encoding="utf-8")
    sweep_dir = tmp_path / "sweep"
    assert main(["sweep", str(spec), "--out", str(sweep_dir), "--offline"]) == 0
    out = tmp_path / "report"
    assert report(sweep_dir, out) == 0
    index = (out / "index.html").read_text(encoding="utf-8")
    cells = json.loads((sweep_dir / "sweep.json").read_text())["cells"]
    assert len(cells) == 2
    for cell in cells:
        name = Path(cell["dir"]).name
        assert f'href="cells/{html.escape(name)}/index.html"' in index
        cell_index = out / "cells" / name / "index.html"
        assert cell_index.read_text(encoding="utf-8").count('<tr data-row="') == 4
        assert len(episode_pages(out / "cells" / name)) == 4
    # The Markdown table with its intervals, and its CSV beside the page.
    assert 'class="sweep-table"' in index and "<td>policy=random</td>" in index and "<td>ref</td>" in index
    assert (out / "tables" / "cells.csv").read_bytes() == (sweep_dir / "tables" / "cells.csv").read_bytes()
    plots = sorted((sweep_dir / "plots").glob("*.png"))
    assert plots, "the sweep wrote no plot"
    for plot in plots:
        name = hashlib.sha256(plot.read_bytes()).hexdigest()[:16] + ".png"
        assert f'src="img/{name}"' in index and (out / "img" / name).is_file()
    assert_links_resolve(out)


# -- every env family ------------------------------------------------------------------------


def test_continuous_runs_low_level_and_waypoints_build(tmp_path):
    low = rollout(tmp_path / "low", "oracle", 2, LOW_LEVEL)
    out = tmp_path / "low-report"
    assert report(low, out, "--steps", "all") == 0
    pages = episode_pages(out)
    assert len(pages) == 2
    text = pages[0].read_text(encoding="utf-8")
    assert 'class="agent"' in text and "The policy observed nothing" in text

    way = rollout(tmp_path / "way", "grounding", 2, WAYPOINTS)
    out = tmp_path / "way-report"
    assert report(way, out, "--steps", "all") == 0
    pages = episode_pages(out)
    assert len(pages) == 2 and all('class="view"' in p.read_text(encoding="utf-8") for p in pages)
    assert_links_resolve(out)


def test_a_generated_dataset_run_builds_from_the_folder_its_run_read(tmp_path):
    houses = tmp_path / "houses"
    assert main(["generate", "--houses", "3", "--seed", "4", "--out", str(houses)]) == 0
    run = tmp_path / "run"
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--data-dir", str(houses), "--split", "val_unseen"]
    assert main([*argv, "--policy", "grounding", "--episodes", "3", "--out", str(run)]) == 0
    out = tmp_path / "report"
    assert report(run, out) == 0  # no --data-dir: run.json's data_source
    assert len(episode_pages(out)) == 3
    assert_links_resolve(out)


def test_a_real_scan_run_builds(tmp_path, data_dir):
    if not (data_dir / "r2r" / "R2R_val_unseen.json").is_file():
        skip_without_data(f"{data_dir} has no r2r/R2R_val_unseen.json")
    run = tmp_path / "r2r"
    argv = ["rollout", "--env", "SpatialNav/R2R-v0", "--split", "val_unseen", "--data-dir", str(data_dir)]
    assert main([*argv, "--policy", "grounding", "--episodes", "3", "--out", str(run)]) == 0
    out = tmp_path / "report"
    assert report(run, out, "--data-dir", str(data_dir)) == 0
    pages = episode_pages(out)
    assert len(pages) == 3 and all('<image href="../img/' in p.read_text(encoding="utf-8") for p in pages)
    assert_links_resolve(out)


# -- malformed input -------------------------------------------------------------------------


def test_a_folder_that_is_neither_a_run_nor_a_sweep_is_refused(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert report(empty, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert f"{empty}: has neither run.json" in err and "sweep.json" in err
    assert "Traceback" not in err


def test_a_torn_record_line_is_refused_naming_the_file_and_line(grounding_run, tmp_path, capsys):
    torn = tmp_path / "torn"
    shutil.copytree(grounding_run, torn)
    lines = (torn / "episodes.jsonl").read_text().splitlines()
    lines[2] = lines[2][: len(lines[2]) // 2]
    (torn / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    assert report(torn, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert f"{torn / 'episodes.jsonl'} line 3: not JSON" in err
    assert "Traceback" not in err


def test_a_record_of_another_world_is_refused_naming_its_line(grounding_run, tmp_path, capsys):
    foreign = tmp_path / "foreign"
    shutil.copytree(grounding_run, foreign)
    records = records_of(foreign)
    records[1]["instr_id"] = "no-such-episode_0"
    (foreign / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    assert report(foreign, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert f"{foreign / 'episodes.jsonl'} line 2: " in err and "no-such-episode_0" in err
    assert "Traceback" not in err

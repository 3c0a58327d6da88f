"""batch_report.html and ``crackbake bake --report`` opened in real headless Chromium
(DevTools protocol over a pipe, :mod:`chromium_cdp`): every image loads, no console
error or failed load, failed jobs first with their error, sorting works; a screenshot is
kept for a person to look at."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
from chromium_cdp import visit
from conftest import require

from baker.app.batch import HTML_NAME, run_batch
from baker.app.cli import main

pytestmark = pytest.mark.usefixtures("gl")

TINY = '["bake.resolution=64", "bake.sim_triangles=1500", "bake.supersample=1"]'
CHECK = """(() => {
  const imgs = Array.from(document.images);
  const first = Array.from(document.querySelectorAll('#jobs .job')).map(c => c.dataset.status);
  sortJobs('asset');
  const byAsset = Array.from(document.querySelectorAll('#jobs .job')).map(c => c.dataset.asset);
  return {images: imgs.length, broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0))
          .map(i => i.getAttribute('src')), order: first, byAsset: byAsset,
          failedList: document.querySelectorAll('ul.failed li').length,
          text: document.body.innerText};
})()"""


@pytest.fixture(scope="module")
def chromium() -> str:
    return require(shutil.which("chromium") or shutil.which("chromium-browser"),
                   "Chromium is not installed (apt-get install chromium; .ci/run installs it)")


def no_network(html: str) -> None:
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:|//)""", html, re.IGNORECASE)
    assert "<link" not in html and "@import" not in html


def test_batch_report_opens_in_chromium_with_every_image(tmp_path, chromium):
    (tmp_path / "corrupt.obj").write_bytes(b"\x00\xff garbage \x01" * 64)
    (tmp_path / "b.toml").write_text(
        f'out = "out"\n[[asset]]\npresets = ["mud", "wood-grain"]\nset = {TINY}\n'
        f'[[asset]]\ninput = "corrupt.obj"\npresets = ["mud"]\nset = {TINY}\n')
    rep = run_batch(tmp_path / "b.toml")
    assert (rep.baked, rep.failed) == (2, 1)
    page = tmp_path / "out" / HTML_NAME
    html = page.read_text()
    no_network(html)
    shot = Path(os.environ.get("CRACKBAKE_SCREENSHOTS") or tmp_path)   # CI may keep them
    shot.mkdir(parents=True, exist_ok=True)
    seen = visit(chromium, page, CHECK, shot / "batch_report.png")
    assert seen.errors == [], seen.errors
    v = seen.value
    assert v["images"] == 2 * 5 and v["broken"] == []     # preview + 4 thumbnails per job
    assert v["order"] == ["failed", "baked", "baked"] and v["failedList"] == 1
    assert v["byAsset"] == ["corrupt", "mud", "wood-grain"]
    assert "corrupt.obj" in v["text"] and "T-junction share" in v["text"]
    for e in rep.entries:
        assert (e["images"] != {}) == (e["status"] == "baked")
        for rel in e["images"].values():
            assert (tmp_path / "out" / rel).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert seen.screenshot.stat().st_size > 10_000

    # a re-run skips both bakes and the page still shows their images and statistics
    rep2 = run_batch(tmp_path / "b.toml")
    assert rep2.skipped == 2
    seen = visit(chromium, page, CHECK, shot / "batch_report_rerun.png")
    assert seen.errors == [] and seen.value["images"] == 10 and seen.value["broken"] == []
    assert seen.value["text"].count("T-junction share") == 2

    # the check sees a missing image: it is reported broken, with a failed load
    victim = tmp_path / "out" / rep.entries[0]["images"]["normal"]
    victim.unlink()
    seen = visit(chromium, page, CHECK, tmp_path / "broken.png")
    assert seen.value["broken"] == [rep.entries[0]["images"]["normal"]]
    assert seen.errors, "a missing image must show as an error"


def test_bake_report_for_one_asset(tmp_path, chromium):
    out = tmp_path / "o"
    assert main(["bake", "--preset", "mud", "--out", str(out), "--quiet", "--report",
                 "--set", "bake.resolution=64", "--set", "bake.sim_triangles=1500"]) == 0
    page = out / "mud_report.html"
    no_network(page.read_text())
    seen = visit(chromium, page, CHECK, tmp_path / "bake.png")
    assert seen.errors == [] and seen.value["images"] == 5 and seen.value["broken"] == []
    assert seen.value["order"] == ["baked"] and "crack events" in seen.value["text"]

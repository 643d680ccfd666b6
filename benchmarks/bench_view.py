"""The interactive map (issue 14): ``pocketnav view`` on an ``ipin-eval`` output of the 38 shared
IPIN 2023 logfiles (a venue built from three of them), its page size and its render time in
headless Chromium.

Targets (2 cores): the page written in <= 10 s and <= 15 MB (plotly.js itself is 4.8 MB), and
ready in Chromium (every trace drawn, the markers placed) in <= 10 s. The baseline is reading the
same track CSVs alone, in the same run. Skipped without the shared data; the render time is
None (and not judged) without Chromium.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from run import best_of

ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipin2023"
SURVEY = ["IPIN2023_T3_TrainingTrial23_repetition01.txt",
          "IPIN2023_T3_TrainingTrial23_repetition02.txt",
          "IPIN2023_T3_TrainingTrial27_repetition01.txt"]


def _render_s(page: Path) -> float | None:
    """Seconds from opening the page to ``window.pocketnav.ready`` in headless Chromium."""
    chrome, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chrome is None or driver is None:
        return None
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = chrome
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1280,1000"):
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service(driver), options=opts)
    try:
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            d.get(page.as_uri())
            while not d.execute_script("return !!(window.pocketnav && window.pocketnav.ready)"):
                time.sleep(0.02)
            best = min(best, time.perf_counter() - t0)
        return best
    finally:
        d.quit()


def bench_view_ipin_eval_38() -> dict:
    name = "view.ipin_eval_38_trials"
    if not (ROOT / "logfiles").is_dir():
        return {"name": name, "skipped": f"no shared data at {ROOT}", "ours_s": None,
                "baseline": "-", "baseline_s": None, "target": "-", "met": None}
    from pocketnav.ipin_eval import ipin_eval
    from pocketnav.venue.commands import venue_build
    from pocketnav.view import write_view
    from pocketnav.view.runs import read_track_csv

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "survey").mkdir()
        for n in SURVEY:
            shutil.copy(ROOT / "logfiles" / n, d / "survey" / n)
        venue_build([d / "survey"], d / "venue.json")
        ipin_eval(d / "venue.json", ROOT, d / "ev", report=False)
        csvs = sorted((d / "ev" / "tracks").glob("*.csv"))
        base = best_of(lambda: [read_track_csv(p) for p in csvs], repeat=3)
        out = d / "view.html"
        ours = best_of(lambda: write_view(d / "ev", out, force=True), repeat=3)
        size_mb = out.stat().st_size / 1e6
        render = _render_s(out)
    met = ours <= 10.0 and size_mb <= 15.0 and (render is None or render <= 10.0)
    return {"name": name, "ours_s": ours, "baseline": f"reading the {len(csvs)} track CSVs "
            "alone", "baseline_s": base, "target": "<= 10 s, <= 15 MB, ready in Chromium "
            "<= 10 s", "met": met, "html_mb": round(size_mb, 2),
            "render_s": None if render is None else round(render, 2), "n_tracks": len(csvs)}


BENCHMARKS = [bench_view_ipin_eval_38]

"""Fixtures of the map tests: a real ``pocketnav demo`` output (the small-office scenario, untuned:
the demo's own layout in seconds), a real ``ipin-eval`` output on a simulated two-floor venue
(tests/venue_synth.py), and one headless Chromium for the browser tests.

The browser is Debian's ``chromium`` with its ``chromedriver``, driven by selenium. Without them
the browser tests FAIL with the install hint (they are never skipped: CI must not go green without
having opened the pages); ``.ci/run`` installs them when missing.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SMALL = REPO / "src" / "pocketnav" / "scenarios" / "small-office.toml"
ARTEFACTS = REPO / "test-artefacts" / "view"
"""Where the browser tests keep their screenshots (gitignored)."""

INSTALL_HINT = ("headless Chromium is needed for the browser tests of the map: install it with "
                "`apt-get install -y chromium chromium-driver` (Debian; .ci/run does this) and "
                "`pip install -e .[dev]` (selenium)")

CHROMIUM = ("/usr/bin/chromium", "chromium", "chromium-browser")
CHROMEDRIVER = ("/usr/bin/chromedriver", "chromedriver")


def _which(names: tuple[str, ...]) -> str | None:
    for n in names:
        p = n if Path(n).is_file() else shutil.which(n)
        if p:
            return p
    return None


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``pocketnav demo`` on the small-office scenario without tuning: results.json, the path
    folder ``walk/`` with its track_<method>.csv, sessions/, model.json."""
    from pocketnav.demo import run_demo

    out = tmp_path_factory.mktemp("view-demo") / "demo"
    run_demo(out, scenario_path=SMALL, tune=False, progress=False, echo=None)
    return out


@pytest.fixture(scope="session")
def ipin_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``ipin-eval`` (the real command's function) on a simulated two-floor venue: a loop and a
    stair walk survey it; an L-shaped walk on floor 0 and a stair walk (0 -> -1) are evaluated as
    session folders. Returns the output folder (ipin.json, tracks/); the venue is ../venue.json."""
    from pocketnav.ipin_eval import ipin_eval
    from pocketnav.session import write_session
    from pocketnav.venue import build_venue, prepare
    from pocketnav.venue.build import BuildGrid
    from venue_synth import stair_walk, walk

    d = tmp_path_factory.mktemp("view-ipin")
    grid = BuildGrid(windows=((("wifi", 4.0),),), k=(4,), fix_sigma_m=(10.0,),
                     hde_gate_deg=(15.0,), corridor_gate_m=(2.5,))
    build_venue([prepare(walk("loop", 1)), prepare(stair_walk(7))], grid=grid).save(
        d / "venue.json")
    for s in (walk("ell", 99), stair_walk(8)):
        write_session(s, d / "data" / s.meta["name"])
    ipin_eval(d / "venue.json", d / "data", d / "eval", report=False)
    return d / "eval"


@pytest.fixture(scope="session")
def browser(tmp_path_factory):
    """One headless Chromium (selenium) for the session; FAILS with the install hint without.
    Chromium and its driver get this run's temporary folder as ``TMPDIR``: Chromium leaves its
    process-singleton folder (``org.chromium.Chromium.*``) in ``TMPDIR`` when it quits, and each
    run left one in ``/tmp``; pytest's own clean-up of old runs now takes them."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail(f"selenium is not installed: {INSTALL_HINT}", pytrace=False)
    chrome, driver = _which(CHROMIUM), _which(CHROMEDRIVER)
    if chrome is None or driver is None:
        pytest.fail(f"no {'chromium' if chrome is None else 'chromedriver'} found: "
                    f"{INSTALL_HINT}", pytrace=False)
    opts = webdriver.ChromeOptions()
    opts.binary_location = chrome
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1280,1000", "--hide-scrollbars"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    tmp = tmp_path_factory.mktemp("chromium-tmp")
    d = webdriver.Chrome(service=Service(driver, env={**os.environ, "TMPDIR": str(tmp)}),
                         options=opts)
    d.set_page_load_timeout(60)
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    yield d
    d.quit()


SHOTS: list[Path] = []
"""The screenshots this run kept (tests/view/test_browser.py appends)."""


def pytest_terminal_summary(terminalreporter) -> None:  # noqa: ANN001 - pytest's reporter
    if SHOTS:
        terminalreporter.write_line(f"map screenshots kept ({len(SHOTS)}): {ARTEFACTS}/ "
                                    f"({', '.join(p.name for p in SHOTS)})")

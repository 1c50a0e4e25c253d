"""report.html of run, paper, compare and sweep-report, opened in headless Chromium (issue 9 point 5).

The pages are loaded from file:// by Playwright driving Debian's ``chromium``
(``scripts/install_browser.sh``, run by ``make test``). Each test asserts that the page
loads with no console error and no request other than the file itself, that every figure
renders with a non-zero size and an SVG, and (paper) that the claims table has a row per claim.
Under CI (``CI=true``) a missing browser fails the tests; elsewhere they skip with the reason.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from quasivel.studies.compare import write_comparison
from quasivel.io.html import MAX_POINTS
from quasivel.io.report import paper, write_run
from quasivel.sim.scenarios import load_scenario

UNDER_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium() -> str | None:
    """The browser: ``$QUASIVEL_CHROMIUM`` if set, else Debian's ``chromium`` on PATH; None if it is not there."""
    exe = os.environ.get("QUASIVEL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    return exe if exe and os.path.isfile(exe) else None


def _unavailable(reason: str):
    if UNDER_CI:
        pytest.fail(f"{reason} (CI=true: the browser tests must run; scripts/install_browser.sh installs it)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    exe = _chromium()
    if exe is None:
        _unavailable("Debian's chromium is not installed: run scripts/install_browser.sh")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the Python package playwright is not installed (pip install -e '.[test]')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)  # a fresh profile
        yield b
        b.close()


def _open(browser, path: Path, width: int = 1300):
    """Load ``path`` in a ``width`` px wide window; return ``(page, requests, console errors)`` once every
    figure has drawn."""
    page = browser.new_page(viewport={"width": width, "height": 900})
    requests, errors = [], []
    page.on("request", lambda r: requests.append(r.url))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri(), wait_until="load")
    page.wait_for_function("() => [...document.querySelectorAll('.plotly-graph-div')]"
                           ".every(d => d.querySelector('svg.main-svg'))", timeout=30_000)
    return page, requests, errors


def _check_page(browser, path: Path, n_figures: int):
    page, requests, errors = _open(browser, path)
    assert errors == [], f"console errors in {path.name}: {errors}"
    assert requests == [path.resolve().as_uri()], f"{path.name} made requests besides itself: {requests}"
    ids = page.eval_on_selector_all("[id]", "es => es.map(e => e.id)")
    assert len(ids) == len(set(ids)), "an id is used twice (a figure would be drawn into the wrong element)"
    divs = page.query_selector_all(".plotly-graph-div")
    assert len(divs) == n_figures
    for d in divs:
        box = d.bounding_box()
        assert box is not None and box["width"] > 100 and box["height"] > 100, (d.get_attribute("id"), box)
        assert d.query_selector("svg.main-svg") is not None
        assert d.query_selector_all("g.trace"), f"figure {d.get_attribute('id')} draws no trace"
    return page


def _static_checks(path: Path):
    text = path.read_text(encoding="utf-8")
    assert "<script src" not in text and '<link rel="stylesheet"' not in text  # nothing loaded from elsewhere
    assert text.count("plotly.js v") == 1  # the library itself is inlined, once


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    run, summary = write_run(load_scenario("case3"), out / "run", dt=0.02, t_final=45.0)
    rep = paper(out / "paper", dt=0.02, t_final=32.0)
    results, rows = write_comparison(load_scenario("case3"), out / "compare", ["gvc", "pid"], dt=0.05, t_final=5.0)
    return {"out": out, "run": run, "paper": rep, "compare": results}


def test_run_page_in_browser(browser, outputs):
    path = outputs["out"] / "run" / "report.html"
    _static_checks(path)
    page = _check_page(browser, path, n_figures=4)
    # the log-scale |error| panel exists and the parameters table names the vehicle, gains and dt
    assert page.evaluate("() => document.getElementById('fig-run-velocity_errors').layout.yaxis3.type") == "log"
    params = page.inner_text("table.params")
    for word in ("underwater_250", "gain k_D", "dt", "reference"):
        assert word in params
    # each trace is thinned to at most MAX_POINTS samples and ends on the run's last sample
    xs = page.evaluate("() => document.getElementById('fig-run-desired_velocities')._fullData.map(t => t.x.length)")
    assert 0 < max(xs) <= MAX_POINTS
    assert len(outputs["run"].t) > MAX_POINTS  # the thinning was exercised
    last = page.evaluate("() => { const x = document.getElementById('fig-run-control')._fullData[0].x; "
                         "return x[x.length - 1]; }")
    assert last == pytest.approx(float(outputs["run"].t[-1]))
    page.close()


def test_paper_page_in_browser(browser, outputs):
    path = outputs["out"] / "paper" / "report.html"
    _static_checks(path)
    rep = outputs["paper"]
    page = _check_page(browser, path, n_figures=12)
    assert len(page.query_selector_all("#claims tbody tr")) == len(rep.claims)
    # every claim also stands beside exactly one figure, in its case's section
    assert len(page.query_selector_all(".figure-claims tbody tr")) == len(rep.claims)
    for c in rep.claims:
        fig = "control" if ("force" in c.claim or "torque" in c.claim) else "velocity_errors"
        side = page.inner_text(f"#case{c.case}-{fig} + .row .side")
        assert c.claim in side
    verdicts = page.eval_on_selector_all("#claims tbody tr td:nth-child(4)", "tds => tds.map(t => t.innerText)")
    assert verdicts == [{True: "yes", False: "no", None: "not checked"}[c.holds] for c in rep.claims]
    # one file for the paper: no per-case pages
    assert not list((outputs["out"] / "paper").glob("case*/report.html"))
    page.close()


def test_compare_page_in_browser(browser, outputs):
    path = outputs["out"] / "compare" / "report.html"
    page = _check_page(browser, path, n_figures=2)
    names = page.evaluate("() => [...new Set(document.getElementById('fig-compare-errors').data.map(t => t.name))]")
    assert names == list(outputs["compare"])
    assert len(page.query_selector_all("table.metrics tbody tr")) == 2
    page.close()


def test_sweep_report_page_in_browser(browser, tmp_path):
    from quasivel.studies.sweep import run_sweep
    from quasivel.studies.sweep_cli import write_sweep_report

    db = tmp_path / "s.sqlite"
    run_sweep("case3", 4, 1, "mass=0.1", db, dt=0.05, t_final=11.0)
    write_sweep_report(db, tmp_path / "rep", max_runs=4, worst=3)
    path = tmp_path / "rep" / "report.html"
    page, _, _ = _open(browser, path)
    n = len(page.query_selector_all(".plotly-graph-div"))
    page.close()
    assert n >= 2  # the envelopes and at least one histogram
    page = _check_page(browser, path, n_figures=n)
    assert page.query_selector("#fig-sweep-envelopes") is not None
    headings = page.eval_on_selector_all("h2", "hs => hs.map(h => h.innerText)")
    assert any(h.startswith("Certificate of (37)") for h in headings)
    # the count axes of the histograms step by whole numbers of runs
    dticks = page.evaluate("() => [...document.querySelectorAll('[id^=fig-sweep-hist-]')].flatMap(d => "
                           "Object.keys(d._fullLayout).filter(k => k.startsWith('yaxis'))"
                           ".map(k => d._fullLayout[k].dtick))")
    assert dticks and all(float(x) >= 1 and float(x).is_integer() for x in dticks), dticks
    from quasivel.studies.sweep_results import read_sweep

    n_ok = int((read_sweep(db).status == "ok").sum())
    assert f"ok\t{n_ok}" in page.inner_text("h2:has-text('Outcomes') + .scroll table")
    page.close()


@pytest.fixture(scope="module")
def bluerov2_page(tmp_path_factory):
    """report.html of a real run of the shipped bluerov2_current (eight thrusters, current, sensors)."""
    out = tmp_path_factory.mktemp("bluerov2")
    write_run(load_scenario("bluerov2_current"), out, plots=False, html=True, t_final=3.0)
    return out / "report.html"


#: The smallest height (px) of a thrust panel's plot area at 1400 px: as a single-run panel, not squashed.
MIN_PANEL_HEIGHT = 150


def test_pages_fit_a_1400_px_window(browser, outputs, bluerov2_page):
    """At 1400 px no page scrolls sideways (a wide table scrolls inside its own box); the BlueROV2's eight
    thrust panels stand in a grid, each as tall as a single-run panel; every trace takes the shared palette."""
    from quasivel.io.style import PALETTE

    pages = {"bluerov2_current run": bluerov2_page, "case3 run": outputs["out"] / "run" / "report.html",
             "compare": outputs["out"] / "compare" / "report.html"}
    for what, path in pages.items():
        page, _, errors = _open(browser, path, width=1400)
        assert errors == [], (what, errors)
        scroll, inner = page.evaluate("() => [document.documentElement.scrollWidth, window.innerWidth]")
        assert scroll <= inner, f"{what}: the page is {scroll} px wide in a {inner} px window"
        wide = page.evaluate("() => [...document.querySelectorAll('body *')].filter(e => "
                             "e.getBoundingClientRect().right > window.innerWidth + 0.5 && !e.closest('.scroll'))"
                             ".map(e => e.tagName + '.' + e.className)")
        assert wide == [], (what, wide)
        if what == "bluerov2_current run":
            panels = page.evaluate("() => { const l = document.getElementById('fig-run-thrust')._fullLayout; "
                                   "return Object.keys(l).filter(k => /^yaxis[0-9]*$/.test(k))"
                                   ".map(k => [l[k]._length, l[k].domain[0], l[k].anchor]); }")
            assert len(panels) == 8
            assert min(h for h, _, _ in panels) >= MIN_PANEL_HEIGHT, panels
            xs = page.evaluate("() => { const l = document.getElementById('fig-run-thrust')._fullLayout; "
                               "return [...new Set(Object.keys(l).filter(k => /^xaxis[0-9]*$/.test(k))"
                               ".map(k => l[k].domain[0]))]; }")
            assert len(xs) == 2  # two columns: T1-T4 (horizontal) and T5-T8 (vertical)
            colors = page.evaluate("() => document.getElementById('fig-run-thrust').data.map(t => t.line.color)")
            assert colors == list(PALETTE[:8])
            errs = page.evaluate("() => document.getElementById('fig-run-velocity_errors').data.slice(0, 6)"
                                 ".map(t => t.line.color)")
            assert errs == list(PALETTE[:6])
        if what == "compare":
            colors = page.evaluate("() => [...new Set(document.getElementById('fig-compare-errors').data"
                                   ".map(t => t.line.color))]")
            assert colors == list(PALETTE[: len(outputs["compare"])])
        page.close()


def test_no_plots_writes_no_html(tmp_path):
    write_run(load_scenario("case3"), tmp_path, plots=False, dt=0.05, t_final=1.0)
    assert not (tmp_path / "report.html").exists()
    write_run(load_scenario("case3"), tmp_path / "h", plots=False, html=True, dt=0.05, t_final=1.0)
    assert (tmp_path / "h" / "report.html").stat().st_size > 1_000_000  # plotly.js inlined


def test_png_figures_paper_quality(tmp_path):
    """Item 5's PNG bullet: linear/angular panels with units, the case and the paper's figure in the title,
    the log-scale |error| panel, 300 dpi PNG and a vector PDF of each figure."""
    from matplotlib.image import imread

    from quasivel.io.plots import DPI, PAPER_FIGURES, plot_errors, save_figures

    sc = load_scenario("case2")
    r = sc.simulate(dt=0.05, t_final=2.0)
    fig = plot_errors(r, sc.description)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles[0].startswith("a) linear") and titles[1].startswith("b) angular") and "log" in titles[2]
    assert fig.axes[2].get_yscale() == "log"
    assert "[m/s]" in fig.axes[0].get_ylabel() and "[rad/s]" in fig.axes[1].get_ylabel()
    assert sc.description in fig._suptitle.get_text()
    assert f"Fig. {PAPER_FIGURES[('case2', 'velocity_errors')]}" in fig._suptitle.get_text()
    for ax in fig.axes:  # the legend stands beside the axes, not over the data
        assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    paths = save_figures(r, tmp_path, sc.description)
    for p in paths:
        assert p.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
    h, w = imread(paths[1]).shape[:2]
    assert w == round(fig.get_figwidth() * DPI) and DPI == 300

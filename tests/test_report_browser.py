"""HTML report pages in a real browser: headless Chromium driven by playwright.

Checks that a page loads offline with no console error, that its plots are drawn
(a screenshot that is not blank, the SOC band present), that zooming with the mouse
(a drag, the wheel) moves every linked axis and a double-click restores them, and
that hovering shows a label (a flag's with its meaning), on a short estimate and on a
7-day record at 1 Hz; and the 7-day page's size and opening time (under 2 s from
navigation to drawn, the better of two opens). The page's uPlot charts are reached
through ``window.socboundsReport.charts``.

Skipped, with the reason, where playwright or a Chromium is missing (``.ci/run``
installs Debian's ``chromium`` when it can; playwright is in the test extra). The
browser is the system's: nothing is downloaded.
"""

from __future__ import annotations

import io
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from _report_data import week_frame
from socbounds.studies import report as rp

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed (it is in the test extra: "
                                  "pip install -e '.[test]')")
CHROMIUM = os.environ.get("SOCBOUNDS_CHROMIUM") or shutil.which("chromium") or \
    shutil.which("chromium-browser")
if CHROMIUM is None:
    pytest.skip("no Chromium to drive (Debian: apt-get install chromium): skipped",
                allow_module_level=True)

pytestmark = pytest.mark.slow

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
#: the issue's budgets: size of the page, time to open it
SIZE_BUDGET = 5_000_000
OPEN_BUDGET_S = 2.0
#: the band's fill, rgba(31, 119, 180, 0.25) on white
BAND_RGB = np.array([199, 221, 236])


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        try:
            b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        except Exception as exc:  # a browser that cannot start here
            pytest.skip(f"{CHROMIUM} does not start: {str(exc).splitlines()[0]}")
        yield b
        b.close()


class Opened:
    """A page opened in a fresh browser context, and what happened on the way.

    ``open_s`` is the page's own clock from navigation to ``socboundsReport.ready``
    (``performance.now()``), ``cpu_s`` the main thread's CPU time over the same open.
    """

    def __init__(self, browser: Any, path: Path) -> None:
        self.context = browser.new_context(viewport={"width": 1300, "height": 900})
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error"
                     else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        cdp = self.context.new_cdp_session(self.page)
        cdp.send("Performance.enable")
        before = _thread_time(cdp)
        self.page.goto(path.resolve().as_uri())
        self.page.wait_for_function("window.socboundsReport !== undefined", timeout=120_000)
        self.cpu_s = _thread_time(cdp) - before
        self.state = self.page.evaluate("""() => { const r = window.socboundsReport;
            return {ready: r.ready, figures: r.figures, ms: r.ms, error: r.error}; }""")
        self.open_s = (self.state.get("ms") or float("nan")) / 1000

    def close(self) -> None:
        self.context.close()

    def external_requests(self) -> list[str]:
        return [u for u in self.requests if not u.startswith(("file:", "data:", "blob:"))]

    def axis_ranges(self) -> list[list[float]]:
        """The x range of every panel (one uPlot chart each) of the first figure."""
        return self.page.evaluate("""() => window.socboundsReport.charts[0].charts
            .map(u => [u.scales.x.min, u.scales.x.max])""")

    def plot_box(self, chart: int = 0) -> list[float]:
        """Left, width, top, height of a panel's plotting area, in page pixels."""
        return self.page.evaluate("""(k) => {
            const r = window.socboundsReport.charts[0].charts[k].over.getBoundingClientRect();
            return [r.left, r.width, r.top, r.height]; }""", chart)

    def point(self, name: str, index: int | None = None) -> tuple[float, float]:
        """Page pixel of a point of an item of the first figure (the middle one by default)."""
        return tuple(self.page.evaluate("""([name, index]) => {
            const f = window.socboundsReport.charts[0];
            const it = f.items.find(d => d.name === name);
            const u = f.charts[it.chart];
            let x, y;
            if (it.type === 'markers') {  // drawn at the flag's row, at each marked bucket
                const i = index === null ? Math.floor(it.x.length / 2) : index;
                x = it.x[i]; y = it.markerY;
            } else {  // a line: its value at one of the chart's x
                const i = index === null ? Math.floor(u.data[0].length / 2) : index;
                x = u.data[0][i]; y = u.data[it.series[0]][i];
            }
            const r = u.over.getBoundingClientRect();
            return [r.left + u.valToPos(x, 'x'), r.top + u.valToPos(y, 'y')]; }""",
                                            [name, index]))


def _thread_time(cdp: Any) -> float:
    metrics = cdp.send("Performance.getMetrics")["metrics"]
    return float(next(m["value"] for m in metrics if m["name"] == "ThreadTime"))


def _image(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _check_drawn(opened: Opened) -> None:
    """Loaded offline, no error, the plots drawn with the SOC band in them."""
    assert opened.state.get("ready") is True, opened.state
    assert opened.errors == [], opened.errors
    assert opened.external_requests() == [], opened.external_requests()
    # the SOC band itself: a band of the first panel, between two drawn series
    bands = opened.page.evaluate("""() => { const u = window.socboundsReport.charts[0].charts[0];
        return u.bands.map(b => [b.series.map(s => u.data[s].length), b.fill(u, 0)]); }""")
    assert bands and min(bands[0][0]) > 100, f"no SOC band in the first panel: {bands}"
    pixels = _image(opened.page.locator("#fig0").screenshot())
    assert pixels.shape[0] > 500 and pixels.shape[1] > 800
    not_white = np.any(pixels < 245, axis=2).mean()
    assert not_white > 0.05, f"the plot is blank ({100 * not_white:.1f} % drawn)"
    band = np.all(np.abs(pixels - BAND_RGB) <= 6, axis=2).mean()
    assert band > 0.01, f"the SOC band is not visible ({100 * band:.2f} % of the pixels)"
    first = _image(opened.page.locator("#fig0 .panel").first.screenshot())
    in_first = np.all(np.abs(first - BAND_RGB) <= 6, axis=2).mean()
    assert in_first > 0.03, f"no SOC band in the SOC panel ({100 * in_first:.2f} %)"


def _check_same(ranges: list[list[float]]) -> None:
    for k, rng in enumerate(ranges):  # every panel follows: the time axes are linked
        assert rng == pytest.approx(ranges[0], rel=1e-12, abs=1e-12), (k, ranges)


def _check_restored(ranges: list[list[float]], before: list[list[float]]) -> None:
    assert len(ranges) == len(before)
    for now, then in zip(ranges, before, strict=True):
        assert now == pytest.approx(then, rel=1e-12, abs=1e-12), (ranges, before)


def _check_zoom_and_hover(opened: Opened, flag: str | None) -> None:
    page = opened.page
    before = opened.axis_ranges()
    assert len(before) >= 5
    _check_same(before)
    # drag a zoom box across the middle third of the SOC panel
    left, width, top, height = opened.plot_box(0)
    page.mouse.move(left + width / 3, top + height / 2)
    page.mouse.down()
    page.mouse.move(left + width / 2, top + height / 2 + 2, steps=5)
    page.mouse.move(left + 2 * width / 3, top + height / 2 + 2, steps=5)
    page.mouse.up()
    page.wait_for_timeout(300)
    after = opened.axis_ranges()
    span = before[0][1] - before[0][0]
    zoomed = after[0][1] - after[0][0]
    assert 0.2 * span < zoomed < 0.5 * span, (before[0], after[0])
    _check_same(after)
    page.mouse.dblclick(left + width / 2, top + height / 2)
    page.wait_for_timeout(300)
    _check_restored(opened.axis_ranges(), before)
    # the wheel over another panel (the current) zooms every panel around the mouse
    left, width, top, height = opened.plot_box(len(before) - 3)
    page.evaluate(f"window.scrollBy(0, {top + height / 2} - innerHeight / 2)")
    left, width, top, height = opened.plot_box(len(before) - 3)
    page.mouse.move(left + width / 2, top + height / 2)
    page.mouse.wheel(0, -200)
    page.wait_for_timeout(300)
    wheeled = opened.axis_ranges()
    assert wheeled[0][1] - wheeled[0][0] < 0.9 * span, (before[0], wheeled[0])
    _check_same(wheeled)
    page.mouse.dblclick(left + width / 2, top + height / 2)
    page.wait_for_timeout(300)
    _check_restored(opened.axis_ranges(), before)
    # hover over the estimate: a label with the estimate and its bounds appears
    label = _hover(opened, "estimate")
    assert "estimate:" in label and "lower:" in label and "upper:" in label, label
    if flag is not None:  # hover over a flag marker: its meaning is in the label
        label = _hover(opened, flag, 0)
        meaning = {f.name: m for f, m in rp.flag_meanings().items()}[flag]
        assert flag in label and " ".join(meaning.split()[:4]) in label, label
        assert " ".join(meaning.split()[-3:]) in label, label


def _hover(opened: Opened, name: str, index: int | None = None) -> str:
    """Move the mouse onto a point of an item; the hover label's text (words joined)."""
    page = opened.page
    page.mouse.move(5, 5)
    page.wait_for_function("!document.querySelector('#fig0 .tip').textContent")
    x, y = opened.point(name, index)
    page.evaluate(f"window.scrollBy(0, {y} - innerHeight / 2)")  # bring it into view
    x, y = opened.point(name, index)
    page.mouse.move(x - 6, y - 3)
    page.mouse.move(x, y, steps=4)
    page.wait_for_function("document.querySelector('#fig0 .tip').textContent",
                           timeout=5000)
    return " ".join(page.evaluate(
        "document.querySelector('#fig0 .tip').textContent").split())


def _open_twice(browser: Any, path: Path) -> tuple[Opened, Opened]:
    """Two opens of a page: the first closed again, the second left open to interact with.

    The budgets are judged on the better of the two (a shared machine adds noise)."""
    first = Opened(browser, path)
    first.close()
    return first, Opened(browser, path)


def test_short_estimate_page_in_the_browser(browser, tmp_path: Path, estimates, truth) -> None:
    est = estimates["paper"]
    path = rp.estimate_report(est.to_frame(), truth.to_frame(),
                              reference_name="truth").write(tmp_path / "pulse.html")
    first, opened = _open_twice(browser, path)
    try:
        _check_drawn(opened)
        flagged = [f.name for f in rp.flag_meanings() if np.any(est.flags & int(f))]
        assert flagged, "the pulse run raises at least one flag"
        _check_zoom_and_hover(opened, flagged[0])
    finally:
        opened.close()
    wall, cpu = min(first.open_s, opened.open_s), min(first.cpu_s, opened.cpu_s)
    numbers = (f"short page: {path.stat().st_size / 1e6:.2f} MB, open {wall:.2f} s from "
               f"navigation to ready, {cpu:.2f} s main-thread CPU (best of two opens)")
    print(numbers)
    assert wall < OPEN_BUDGET_S, numbers


def test_week_page_in_the_browser(browser, tmp_path: Path) -> None:
    """7 days at 1 Hz: under 5 MB, and it opens in under 2 s (the best of two opens)."""
    path = rp.estimate_report(week_frame(), reference_name="truth").write(tmp_path / "week.html")
    size = path.stat().st_size
    assert size < SIZE_BUDGET, f"{size / 1e6:.2f} MB"
    first, opened = _open_twice(browser, path)
    try:
        _check_drawn(opened)
        _check_zoom_and_hover(opened, "BOUNDS_CLIPPED")
    finally:
        opened.close()
    wall, cpu = min(first.open_s, opened.open_s), min(first.cpu_s, opened.cpu_s)
    numbers = (f"7-day page: {size / 1e6:.2f} MB, open {wall:.2f} s from navigation "
               f"to ready, {cpu:.2f} s main-thread CPU (best of two opens)")
    print(numbers)
    assert first.state.get("ready") is True, first.state
    # the budget, on the wall clock, however loaded the machine
    assert wall < OPEN_BUDGET_S, numbers
    # and the page's own work on the main thread (decoding, drawing 4000 points a signal)
    assert cpu < OPEN_BUDGET_S, numbers


def test_fit_page_menu_and_legend_in_the_browser(browser, tmp_path: Path) -> None:
    """The pulse menu shows one pulse at a time; a legend entry hides its line."""
    cap = np.linspace(0.0, 2.3, 50)
    measured = 3.4 - 0.1 * cap
    pulses = {f"pulse {k}": {"Time [s]": np.arange(20.0 + 10 * k) + 100 * k,
                             "Measured voltage [V]": np.full(20 + 10 * k, 3.3),
                             "Model voltage [V]": np.full(20 + 10 * k, 3.3 + 1e-3 * (k + 1))}
              for k in range(2)}
    rep = rp.fit_report({"Capacity [Ah]": cap, "Measured voltage [V]": measured,
                         "Model voltage [V]": measured + 2e-3}, pulses)
    path = rep.write(tmp_path / "fit.html")
    opened = Opened(browser, path)
    try:
        assert opened.state.get("ready") is True and opened.state["figures"] == 2, opened.state
        page = opened.page
        residual = """() => { const f = window.socboundsReport.charts[1];
            const it = f.items.find(d => d.name === 'residual'), u = f.charts[it.chart];
            return [u.data[0].length, u.data[it.series[0]][0], u.scales.x.max]; }"""
        assert page.evaluate(residual) == pytest.approx([20, 1.0, 19.0])
        page.select_option("#fig1 select", "pulse 1")
        page.wait_for_timeout(200)
        assert page.evaluate(residual) == pytest.approx([30, 2.0, 29.0])
        # the legend of the OCV panel: a click hides the model, another shows it again
        shown = """() => { const f = window.socboundsReport.charts[0];
            const it = f.items.find(d => d.name === 'model');
            return f.charts[it.chart].series[it.series[0]].show; }"""
        entry = page.locator("#fig0 .legend .entry", has_text="model")
        entry.click()
        assert page.evaluate(shown) is False
        entry.click()
        assert page.evaluate(shown) is True
        assert opened.errors == [], opened.errors
    finally:
        opened.close()

"""A PNG screenshot of a report page, as in the README (headless Chromium via playwright).

    socbounds simulate --profile udds --repeats 2 --noise 0.002 --out truth.csv
    socbounds estimate truth.csv --voltage-column "Measured voltage [V]" --out estimate.parquet
    socbounds report estimate.parquet --truth truth.csv --out report.html
    python examples/report_screenshot.py report.html docs/figures/report.png

Needs playwright (``pip install playwright``) and a Chromium (Debian:
``apt-get install chromium``); nothing is downloaded. The page is opened offline,
its SOC panel is hovered in the middle of the record (the cursor is drawn on every
linked panel), and the whole page (header, SOC and error, voltage, current,
sensitivities, flags) is saved as a 256-colour PNG.
"""

from __future__ import annotations

import io
import shutil
import sys
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def screenshot(page_path: Path, png_path: Path, width: int = 1320) -> Path:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no Chromium found (Debian: apt-get install chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        page = browser.new_page(viewport={"width": width, "height": 1000})
        page.goto(page_path.resolve().as_uri())
        page.wait_for_function("window.socboundsReport && window.socboundsReport.ready",
                               timeout=120_000)
        # the whole page in one viewport (a full-page screenshot would resize it and
        # lose the hover)
        height = page.evaluate("document.documentElement.scrollHeight")
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(300)
        # hover the estimate in the middle of the record: the label shows the values
        x, y = page.evaluate("""() => {
            const f = window.socboundsReport.charts[0];  // the uPlot charts of the page
            const it = f.items.find(d => d.name === 'estimate'), u = f.charts[it.chart];
            const i = Math.floor(0.62 * u.data[0].length);
            const r = u.over.getBoundingClientRect();
            return [r.left + u.valToPos(u.data[0][i], 'x'),
                    r.top + u.valToPos(u.data[it.series[0]][i], 'y')];
        }""")
        page.mouse.move(x - 5, y - 5)
        page.mouse.move(x, y, steps=4)
        page.wait_for_timeout(500)
        png = page.screenshot()
        browser.close()
    image = Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=256)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    image.save(png_path, optimize=True)
    return png_path


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit("usage: python examples/report_screenshot.py PAGE.html OUT.png")
    out = screenshot(Path(sys.argv[1]), Path(sys.argv[2]))
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")

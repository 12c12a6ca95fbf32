"""A PNG screenshot of a report page, as in the README (headless Chromium via playwright).

    socbounds simulate --profile udds --repeats 2 --noise 0.002 --out truth.csv
    socbounds estimate truth.csv --voltage-column "Measured voltage [V]" --out estimate.parquet
    socbounds report estimate.parquet --truth truth.csv --out report.html
    python examples/report_screenshot.py report.html docs/figures/report.png

Needs playwright (``pip install playwright``) and a Chromium (Debian:
``apt-get install chromium``); nothing is downloaded. The page is opened offline,
its SOC panel is hovered in the middle of the record, and the top of the page
(header, SOC and error, voltage) is saved as a 256-colour PNG.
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


def screenshot(page_path: Path, png_path: Path, width: int = 1320, height: int = 1000) -> Path:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no Chromium found (Debian: apt-get install chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        page = browser.new_page(viewport={"width": width, "height": height})
        page.goto(page_path.resolve().as_uri())
        page.wait_for_function("window.socboundsReport && window.socboundsReport.ready",
                               timeout=120_000)
        # hover the estimate in the middle of the record: the label shows the values
        x, y = page.evaluate("""() => {
            const gd = document.getElementById('fig0');
            const t = gd._fullData.find(d => d.name === 'estimate');
            const i = Math.floor(0.62 * t.x.length);
            const b = gd.getBoundingClientRect(), xa = gd._fullLayout.xaxis;
            const ya = gd._fullLayout.yaxis;
            return [b.left + xa._offset + xa.d2p(t.x[i]), b.top + ya._offset + ya.d2p(t.y[i])];
        }""")
        page.mouse.move(x - 5, y - 5)
        page.mouse.move(x, y, steps=4)
        page.wait_for_timeout(500)
        png = page.screenshot(clip={"x": 0, "y": 0, "width": width, "height": height})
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

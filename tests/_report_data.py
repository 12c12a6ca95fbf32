"""Data for the report tests: a 7-day record at 1 Hz, and reading back a page's plots."""

from __future__ import annotations

import base64
import gzip
import json
import re

import numpy as np
import pandas as pd

from socbounds.estimation.flags import Flag
from socbounds.estimation.observer import THETA_NAMES

WEEK_SAMPLES = 7 * 86400 + 1


def week_frame(seed: int = 0) -> pd.DataFrame:
    """A 7-day, 1 Hz record with the columns of ``Estimate.to_frame()``, and its truth.

    Synthetic (a daily SOC cycle, a random walk, white noise on every signal and
    sparse flags): the worst case for the page's size, since noise does not compress.
    The truth is in the ``True paper SOC`` column.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(WEEK_SAMPLES, dtype=float)
    day = 2 * np.pi * t / 86400
    walk = np.cumsum(rng.normal(0, 2e-5, t.size))
    truth = np.clip(0.5 + 0.2 * np.sin(day) + walk - walk.mean(), 0.05, 0.95)
    soc = truth + rng.normal(0, 3e-3, t.size)
    half = 0.02 + 0.01 * np.abs(np.sin(3 * day)) + rng.uniform(0, 2e-3, t.size)
    current = np.where(np.sin(day) > 0, 1.0, -0.5) + rng.normal(0, 0.3, t.size)
    voltage = 3.2 + 0.2 * soc - 0.02 * current
    flags = np.zeros(t.size, dtype=np.int64)
    for flag in Flag:
        flags[rng.random(t.size) < 2e-4] |= int(flag)
    frame = pd.DataFrame({
        "Time [s]": t,
        "Current [A]": current,
        "Measured voltage [V]": voltage + rng.normal(0, 2e-3, t.size),
        "Paper SOC": soc,
        "Paper SOC lower": soc - half,
        "Paper SOC upper": soc + half,
        "Cell SOC": (soc - 0.02) / 0.9,
        "Cell SOC lower": (soc - half - 0.02) / 0.9,
        "Cell SOC upper": (soc + half - 0.02) / 0.9,
        "Voltage [V]": voltage,
        "Voltage lower [V]": voltage - 10 * half * 0.02,
        "Voltage upper [V]": voltage + 10 * half * 0.02,
    })
    for k, name in enumerate(THETA_NAMES):
        frame[f"dSOC/d{name}"] = 0.1 * (k + 1) * soc + rng.normal(0, 1e-3, t.size)
    frame["Flags"] = flags
    frame["True paper SOC"] = truth
    return frame


def page_figures(html: str) -> list[dict]:
    """The figures a page draws, with every array reference resolved to a NumPy array."""
    match = re.search(r'<script id="payload" type="application/json">(.*?)</script>', html,
                      flags=re.S)
    assert match, "the page has no plot payload"
    payload = json.loads(match.group(1).replace("<\\/", "</"))
    blob = gzip.decompress(base64.b64decode(payload["blob"]))
    arrays = {
        name: np.frombuffer(blob, dtype="<" + dtype, count=length, offset=offset)
        for name, (dtype, offset, length) in payload["arrays"].items()
    }

    def resolve(value):
        if isinstance(value, list):
            return [resolve(v) for v in value]
        if isinstance(value, dict):
            if isinstance(value.get("$ref"), str):
                return arrays[value["$ref"]]
            return {k: resolve(v) for k, v in value.items()}
        return value

    return [resolve(fig) for fig in payload["figures"]]


def trace(figure: dict, name: str) -> dict:
    """The trace of ``figure`` called ``name``."""
    found = [t for t in figure["data"] if t.get("name") == name]
    assert len(found) == 1, (name, [t.get("name") for t in figure["data"]])
    return found[0]


def page_metrics(html: str) -> dict[str, object]:
    """The header metrics of a page that name a JSON key: key -> value (as JSON)."""
    cells = re.findall(r'<td class="metric" data-label="[^"]*" data-key="([^"]*)" '
                       r'data-value="([^"]*)">([^<]*)</td>', html)
    import html as _html

    return {_html.unescape(k): json.loads(_html.unescape(v)) for k, v, _ in cells}


def page_metric_texts(html: str) -> dict[str, str]:
    """The header metrics as shown: key -> text."""
    import html as _html

    cells = re.findall(r'<td class="metric" data-label="[^"]*" data-key="([^"]*)" '
                       r'data-value="[^"]*">([^<]*)</td>', html)
    return {_html.unescape(k): _html.unescape(t) for k, t in cells}

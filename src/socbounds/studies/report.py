"""HTML report pages: one self-contained, interactive page per estimate and per study.

A page is a header (the settings and the summary metrics) and sections: linked,
zoomable plots, tables and text. It is one file that works offline: the plots are
drawn by uPlot (its JavaScript and CSS as the uplot-python package ships them, and the
small renderer ``report.js`` beside this module, embedded as text), and the data are
embedded too (gzip-compressed, unpacked by the browser).

Long records stay fast by a min/max decimation per display bucket
(:class:`Buckets`) that keeps the extremes of every band and signal, stated on the
page: what is drawn contains every sample.

:class:`Report` is the generic builder; :func:`estimate_report`,
:func:`study_report`, :func:`validation_report` and :func:`fit_report` are the
ready pages.
"""

from __future__ import annotations

import base64
import dataclasses
import gzip
import html
import inspect
import itertools
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from socbounds.errors import InputError
from socbounds.estimation.estimate import Estimate
from socbounds.estimation.flags import Flag
from socbounds.estimation.observer import THETA_NAMES
from socbounds.signals.io import PARQUET_SUFFIXES, numeric_column, read_csv
from socbounds.studies.scoring import convergence_metrics

#: display buckets per x axis: a 7-day record at 1 Hz is drawn from two points per
#: bucket of about 5 minutes
BUCKETS = 2000

#: how a series is reduced over a bucket: ``value`` keeps its minimum and maximum,
#: ``lower`` the minimum (a band's lower edge), ``upper`` the maximum
KINDS = ("value", "lower", "upper")

#: the page's colours
COLORS = {
    "soc": "#1f77b4", "reference": "#111111", "voltage": "#d62728", "measured": "#7f7f7f",
    "current": "#2ca02c", "temperature": "#9467bd", "error": "#1f77b4", "model": "#d62728",
    "eps": "#1f77b4", "q": "#ff7f0e", "gamma": "#2ca02c", "delta": "#d62728",
    "paper": "#1f77b4", "hull": "#ff7f0e", "certified": "#2ca02c", "sampled_hull": "#7f7f7f",
}
FLAG_COLORS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


# -- decimation --------------------------------------------------------------------------


@dataclass(frozen=True)
class Buckets:
    """Equal-width spans of a sorted x axis, the empty ones dropped.

    ``starts[b]:stops[b]`` are the samples of bucket ``b``. A series of no more
    than ``2 count`` samples is not decimated: every sample is its own bucket.
    """

    starts: np.ndarray
    stops: np.ndarray
    decimated: bool
    width: float

    @classmethod
    def over(cls, x: np.ndarray, count: int | None = BUCKETS) -> Buckets:
        """Buckets of width ``span / count`` over ``x``; ``count=None``: no decimation."""
        x = np.asarray(x, dtype=float)
        n = x.size
        if count is None or n <= 2 * count:
            index = np.arange(n)
            return cls(index, index + 1, False, 0.0)
        if not np.all(np.diff(x) >= 0):
            raise ValueError("decimation needs a non-decreasing x")
        edges = np.linspace(x[0], x[-1], count + 1)
        starts = np.unique(np.searchsorted(x, edges[:-1], side="left"))
        stops = np.append(starts[1:], n)
        return cls(starts, stops, True, float(edges[1] - edges[0]))

    def __len__(self) -> int:
        return int(self.starts.size)

    def x(self, x: np.ndarray) -> np.ndarray:
        """The drawn x: each bucket's first and last sample (every sample if not decimated)."""
        x = np.asarray(x, dtype=float)
        if not self.decimated:
            return x
        return np.stack([x[self.starts], x[self.stops - 1]], axis=1).ravel()

    def reduce(self, y: np.ndarray, kind: str = "value") -> np.ndarray:
        """The drawn values of ``y``: two per bucket, at the x of :meth:`x`.

        ``lower``: the bucket's minimum at both ends; ``upper``: its maximum;
        ``value``: its minimum and its maximum, in the order they occur. NaN is
        skipped (a bucket of NaN only stays NaN).
        """
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        y = np.asarray(y, dtype=float)
        if not self.decimated:
            return y
        with np.errstate(invalid="ignore"):
            lo = np.fmin.reduceat(y, self.starts)
            hi = np.fmax.reduceat(y, self.starts)
        if kind == "lower":
            return np.repeat(lo, 2)
        if kind == "upper":
            return np.repeat(hi, 2)
        index = np.arange(y.size)
        ids = np.repeat(np.arange(len(self)), self.stops - self.starts)
        at_lo = np.minimum.reduceat(np.where(y == lo[ids], index, y.size), self.starts)
        at_hi = np.minimum.reduceat(np.where(y == hi[ids], index, y.size), self.starts)
        low_first = at_lo <= at_hi
        return np.stack([np.where(low_first, lo, hi), np.where(low_first, hi, lo)], 1).ravel()

    def count(self, mask: np.ndarray) -> np.ndarray:
        """Per bucket, how many samples ``mask`` marks."""
        return np.add.reduceat(np.asarray(mask, dtype=np.int64), self.starts)


# -- header numbers ------------------------------------------------------------------------


@dataclass(frozen=True)
class Metric:
    """A number in a page's header: its value, its text, and its key in a study's JSON."""

    value: Any
    text: str
    key: str | None = None


def number(value: float | None, key: str | None = None, fmt: str = "{:.4g}") -> Metric:
    """A plain number (``None``: not available)."""
    return Metric(value, "–" if value is None else fmt.format(value), key)


def percent(value: float | None, key: str | None = None, digits: int = 2) -> Metric:
    """A fraction, shown in per cent."""
    return Metric(value, "–" if value is None else f"{100 * value:.{digits}f} %", key)


def duration(value: float | None, key: str | None = None, never: str = "never") -> Metric:
    """A time in seconds, shown in s, min or h."""
    if value is None:
        return Metric(None, never, key)
    unit, scale = time_unit(abs(float(value)))
    return Metric(value, f"{value / scale:.4g} {unit}", key)


#: the time units of :func:`time_unit`, in seconds
_TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0}


def time_unit(span: float) -> tuple[str, float]:
    """The display unit of a time axis spanning ``span`` seconds, and its length [s]."""
    if span <= 600:
        return "s", 1.0
    if span <= 6 * 3600:
        return "min", 60.0
    return "h", 3600.0


def _as_metric(value: Any) -> Metric:
    if isinstance(value, Metric):
        return value
    if value is None or isinstance(value, str):
        return Metric(value, "–" if value is None else value)
    if isinstance(value, (list, tuple)):
        return Metric(list(value), " > ".join(map(str, value)))
    if isinstance(value, (int, float, np.number)):
        return number(float(value))
    return Metric(value, str(value))


def _setting_text(value: Any) -> str:
    if isinstance(value, Mapping):
        return ", ".join(f"{k} {_setting_text(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_setting_text(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return "–" if value is None else str(value)


# -- figures -------------------------------------------------------------------------------


class _Arrays:
    """Numeric arrays packed once into one gzip blob; traces refer to them by name.

    Float64 throughout, so that what is drawn is exactly what was decimated (float32
    would round a band's edges inward by up to 1e-7 relative).
    """

    def __init__(self) -> None:
        self.items: dict[str, np.ndarray] = {}
        self._by_id: dict[tuple[int, str], dict[str, str]] = {}

    def ref(self, values: np.ndarray, dtype: str = "f8") -> dict[str, str]:
        key = (id(values), dtype)
        if key not in self._by_id:
            name = f"a{len(self.items)}"
            self.items[name] = np.ascontiguousarray(values, dtype="<" + dtype)
            self._by_id[key] = {"$ref": name}
        return self._by_id[key]

    def pack(self) -> tuple[dict[str, list[Any]], str]:
        index: dict[str, list[Any]] = {}
        chunks, offset = [], 0
        for name, a in self.items.items():
            raw = a.tobytes()
            pad = (-len(raw)) % 8
            index[name] = [a.dtype.str[1:], offset, int(a.size)]
            chunks.append(raw + b"\0" * pad)
            offset += len(raw) + pad
        return index, _gzip64(b"".join(chunks))


def _gzip64(data: bytes, level: int = 9) -> str:
    return base64.b64encode(gzip.compress(data, compresslevel=level, mtime=0)).decode("ascii")


@dataclass
class _Trace:
    panel: str
    spec: dict[str, Any]
    x: np.ndarray | None
    series: dict[str, tuple[np.ndarray, str]]
    group: str | None = None
    counts: np.ndarray | None = None  # flag markers: a mask, reduced to counts per bucket


class Panels:
    """Stacked plots sharing one zoomable x axis (one uPlot chart per panel, x linked).

    Add panels with :meth:`panel`, then lines, bands and markers to them. Long
    series are decimated at :meth:`Report.write` by min/max per display bucket
    (:class:`Buckets`), so that what is drawn contains every sample: a band's lower
    edge is the lowest lower bound in the bucket and its upper edge the highest
    upper bound, a line passes through each bucket's minimum and maximum, and a
    marker is drawn in every bucket where any sample is marked.

    Parameters
    ----------
    title : str
    x : array_like, optional
        The x shared by the traces that do not give their own (sorted when decimated).
    x_label : str
    buckets : int or None
        Display buckets over the x span; ``None`` draws every sample.
    note : str
        A sentence under the title.
    """

    def __init__(
        self,
        title: str,
        x: Any = None,
        *,
        x_label: str = "",
        buckets: int | None = BUCKETS,
        note: str = "",
        height: int | None = None,
        sample_name: str = "samples",
        x_dtick: float | None = None,
    ) -> None:
        self.title = title
        self.x = None if x is None else np.asarray(x, dtype=float)
        self.x_label = x_label
        self.buckets = buckets
        self.note = note
        self.height = height
        self.sample_name = sample_name
        self.x_dtick = x_dtick
        self.panels: dict[str, dict[str, Any]] = {}
        self.traces: list[_Trace] = []
        self.bars: list[dict[str, Any]] = []

    def panel(self, key: str, y_label: str, *, weight: float = 1.0, title: str = "",
              y_range: Sequence[float] | None = None, categories: Sequence[str] | None = None
              ) -> Panels:
        """A new plot row (top to bottom in the order added); ``weight`` sets its height."""
        self.panels[key] = {"y_label": y_label, "weight": weight, "title": title,
                            "y_range": y_range, "categories": categories}
        return self

    def _x(self, x: Any) -> np.ndarray:
        if x is not None:
            return np.asarray(x, dtype=float)
        if self.x is None:
            raise ValueError(f"{self.title!r}: a trace without x in panels without a shared x")
        return self.x

    def _check(self, panel: str) -> None:
        if panel not in self.panels:
            raise ValueError(f"no panel {panel!r} (add it with .panel first)")

    def line(self, panel: str, y: Any, *, name: str, x: Any = None, color: str | None = None,
             width: float = 1.2, dash: str | None = None, kind: str = "value",
             markers: bool = False, group: str | None = None, legend: bool = True,
             hover: str | None = None) -> Panels:
        """A line (``markers=True``: points) of ``y`` over x; ``hover``: its label on hover
        (default its name)."""
        self._check(panel)
        spec: dict[str, Any] = {"type": "line", "name": name, "legend": legend,
                                "points": markers, "color": color or "#333333",
                                "width": width, "dash": dash, "label": hover or name}
        self.traces.append(_Trace(panel, spec, self._x(x), {"y": (np.asarray(y, float), kind)},
                                  group))
        return self

    def band(self, panel: str, lower: Any, upper: Any, *, name: str, x: Any = None,
             color: str = COLORS["soc"], opacity: float = 0.25, group: str | None = None
             ) -> Panels:
        """A filled interval from ``lower`` to ``upper``."""
        self._check(panel)
        spec = {"type": "band", "name": name, "legend": True, "color": color,
                "fill": _rgba(color, opacity), "edge": _rgba(color, min(1.0, 2.5 * opacity)),
                "label": name}
        self.traces.append(_Trace(panel, spec, self._x(x),
                                  {"lower": (np.asarray(lower, float), "lower"),
                                   "upper": (np.asarray(upper, float), "upper")}, group))
        return self

    def markers(self, panel: str, mask: Any, *, name: str, meaning: str, y: float | str,
                x: Any = None, color: str = FLAG_COLORS[0], symbol: str = "line-ns-open"
                ) -> Panels:
        """Markers where ``mask`` holds, with ``meaning`` on hover (one per bucket)."""
        self._check(panel)
        spec = {"type": "markers", "name": name, "legend": True, "meaning": meaning,
                "color": color, "symbol": symbol, "y_value": y}
        self.traces.append(_Trace(panel, spec, self._x(x), {}, None,
                                  np.asarray(mask, dtype=bool)))
        return self

    def bar(self, panel: str, categories: Sequence[str], values: Sequence[float | None], *,
            name: str, color: str | None = None, text: Sequence[str] | None = None) -> Panels:
        """Bars over categories (a panel of categories, not decimated)."""
        self._check(panel)
        self.bars.append({"panel": panel, "type": "bar", "name": name, "legend": True,
                          "x": [str(c) for c in categories],
                          "y": [None if v is None or v != v else float(v) for v in values],
                          "color": color or "#333333",
                          "text": None if text is None else [str(t) for t in text]})
        return self

    def hline(self, panel: str, y: float, *, color: str = "#444", dash: str = "dot") -> Panels:
        """A horizontal reference line across a panel."""
        self._check(panel)
        self.panels[panel].setdefault("hlines", []).append((y, color, dash))
        return self

    # -- build ------------------------------------------------------------------------------

    def _longest(self) -> tuple[np.ndarray, Buckets] | None:
        """The longest x of the traces and its buckets (None: no trace has an x)."""
        xs = [t.x for t in self.traces if t.x is not None]
        if not xs:
            return None
        x = max(xs, key=lambda a: a.size)
        return x, Buckets.over(x, self.buckets)

    def decimation_note(self) -> str:
        longest = self._longest()
        if longest is None:
            return ""
        x, b = longest
        if not b.decimated:
            if x.size == 1:
                return f"The one {self.sample_name.removesuffix('s')} is drawn."
            return f"Every one of the {x.size} {self.sample_name} is drawn."
        return (
            f"{x.size} {self.sample_name} drawn in {len(b)} display buckets of at most "
            f"{self.width_text(b.width)} each (min/max decimation): a band's lower "
            f"edge is the lowest lower bound in its bucket and its upper edge the highest "
            f"upper bound, a line passes through each bucket's minimum and maximum, and a "
            f"flag is marked in every bucket where any sample has it. Every sample is inside "
            f"what is drawn; zooming in shows no detail finer than one bucket (the data file "
            f"has every sample)."
        )

    def width_text(self, width: float) -> str:
        """A bucket's width in words: a time in s, min or h, else in the x axis's unit."""
        scale = _TIME_UNITS.get(self.x_label_unit())
        if scale is not None:
            return duration(width * scale).text
        return f"{width:.3g} {self.x_label_unit()}".rstrip()

    def x_label_unit(self) -> str:
        label = self.x_label
        if "[" in label and label.endswith("]"):
            return label[label.rindex("[") + 1 : -1]
        return ""

    def figure(self, arrays: _Arrays, fig_id: str) -> dict[str, Any]:
        """The figure the page's renderer draws: panels and their items, arrays as references.

        A neutral spec (no plotting library's schema): ``panels`` top to bottom (y label,
        range, categories, horizontal lines, height in px), and ``data``, the items drawn
        in them: ``line`` (``x``, ``y``), ``band`` (``x``, ``lower``, ``upper``),
        ``markers`` (``x`` of each marked bucket, its ``counts``, the flag's ``meaning`` and
        the ``span`` text of its hover label) and ``bar`` (categories ``x``, values ``y``).
        Items of a ``group`` are drawn one group at a time (``groups``: a menu picks it).
        """
        keys = list(self.panels)
        weights = [float(self.panels[k]["weight"]) for k in keys]
        height = self.height or int(120 + sum(170 * w for w in weights))
        plot_height = max(height - 60, 100 * len(keys))
        buckets: dict[int, Buckets] = {}
        drawn_x: dict[int, dict[str, str]] = {}
        data: list[dict[str, Any]] = []
        unit = self.x_label_unit()
        for trace in self.traces:
            spec = {k: v for k, v in trace.spec.items() if k != "y_value"}
            spec.update(panel=trace.panel, group=trace.group)
            assert trace.x is not None
            b = buckets.setdefault(id(trace.x), Buckets.over(trace.x, self.buckets))
            if trace.counts is not None:
                counts = b.count(trace.counts)
                keep = np.flatnonzero(counts)
                if keep.size == 0:
                    continue
                spec["x"] = arrays.ref(trace.x[b.starts[keep]], "f8")
                spec["y"] = trace.spec["y_value"]
                spec["counts"] = arrays.ref(counts[keep].astype(np.float64), "f8")
                spec["span"] = (f"{{count}} of the {self.sample_name} in the "
                                f"{self.width_text(b.width)} from {{x}} {unit}"
                                if b.decimated else f"at {{x}} {unit}").rstrip()
            else:
                if id(trace.x) not in drawn_x:  # one drawn x per x, shared by its traces
                    drawn_x[id(trace.x)] = arrays.ref(b.x(trace.x), "f8")
                spec["x"] = drawn_x[id(trace.x)]
                for key, (values, kind) in trace.series.items():
                    if values.shape != trace.x.shape:
                        raise ValueError(f"{spec['name']!r}: {values.size} values for "
                                         f"{trace.x.size} x")
                    spec[key] = arrays.ref(b.reduce(values, kind))
            data.append(spec)
        for bar in self.bars:
            data.append({**bar, "group": None})
        panels = []
        for k, w in zip(keys, weights, strict=True):
            p = self.panels[k]
            cats = None if p["categories"] is None else [str(c) for c in p["categories"]]
            panels.append({
                "key": k, "title": p["title"], "y_label": p["y_label"],
                "height": max(round(plot_height * w / sum(weights)), 20 * len(cats or [])),
                "y_range": None if p["y_range"] is None else [float(v) for v in p["y_range"]],
                "categories": cats,
                "ticks": None if cats is None else [_tick_text(c) for c in cats],
                "hlines": [{"y": float(y), "color": c, "dash": d}
                           for y, c, d in p.get("hlines", [])]})
        x_title = self.x_label
        longest = self._longest()
        if longest is not None and longest[1].decimated:  # said where a zoomed view shows it
            x_title += f" · min/max per {self.width_text(longest[1].width)} bucket"
        labels = [len(line) for k in keys for c in (self.panels[k]["categories"] or [])
                  for line in _tick_text(c).split("\n")]
        groups = list(dict.fromkeys(t["group"] for t in data if t.get("group") is not None))
        return {"id": fig_id, "panels": panels, "data": data, "x_label": x_title,
                "x_unit": unit, "x_dtick": self.x_dtick,
                "left": max(70, 7 * max(labels, default=0) + 30),
                "groups": groups if len(groups) > 1 else None,
                "group": groups[0] if groups else None}


def _tick_text(category: str) -> str:
    """A category's tick label: ``INVERSION_AMBIGUOUS`` -> ``inversion ambiguous``."""
    return " ".join(category.replace("_", " ").lower().split())


def _rgba(color: str, alpha: float) -> str:
    c = color.lstrip("#")
    r, g, b = (int(c[i : i + 2], 16) for i in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha:g})"


# -- the page ------------------------------------------------------------------------------


class Report:
    """One self-contained HTML page: a header of settings and metrics, then sections.

    Parameters
    ----------
    title : str
    settings : mapping, optional
        What produced the result (label -> value), shown in the header.
    metrics : mapping, optional
        Summary numbers (label -> number, text or :class:`Metric`), shown in the header.
    subtitle : str
        A line under the title.

    Examples
    --------
    >>> rep = Report("OCV fit", settings={"cell": "A123"}, metrics={"RMS [mV]": 4.1})
    >>> p = rep.panels("OCV", x=[0.0, 1.0, 2.0], x_label="Capacity [Ah]", buckets=None)
    >>> p = p.panel("v", "Voltage [V]").line("v", [3.4, 3.3, 3.2], name="measured")
    >>> "OCV" in rep.html()
    True
    """

    def __init__(self, title: str, settings: Mapping[str, Any] | None = None,
                 metrics: Mapping[str, Any] | None = None, *, subtitle: str = "") -> None:
        self.title = title
        self.settings = dict(settings or {})
        self.metrics = {k: _as_metric(v) for k, v in (metrics or {}).items()}
        self.subtitle = subtitle
        self.sections: list[tuple[str, Any]] = []

    def panels(self, title: str, x: Any = None, **options: Any) -> Panels:
        """Add a figure of stacked, linked panels (see :class:`Panels`) and return it."""
        panels = Panels(title, x, **options)
        self.sections.append(("panels", panels))
        return panels

    def table(self, title: str, frame: pd.DataFrame | Sequence[Mapping[str, Any]], *,
              note: str = "", formats: Mapping[str, str] | None = None) -> Report:
        """Add a table (a DataFrame, or rows as mappings); ``formats``: column -> format."""
        frame = frame if isinstance(frame, pd.DataFrame) else pd.DataFrame(list(frame))
        self.sections.append(("table", (title, frame, note, dict(formats or {}))))
        return self

    def text(self, title: str, paragraphs: str | Sequence[str]) -> Report:
        """Add a section of text (plain, escaped)."""
        items = [paragraphs] if isinstance(paragraphs, str) else list(paragraphs)
        self.sections.append(("text", (title, items)))
        return self

    def html(self) -> str:
        """The page."""
        arrays = _Arrays()
        figures: list[dict[str, Any]] = []
        body: list[str] = []
        for kind, item in self.sections:
            if kind == "panels":
                fig_id = f"fig{len(figures)}"
                figures.append(item.figure(arrays, fig_id))
                note = " ".join(s for s in (item.note, item.decimation_note()) if s)
                body.append(f'<section><h2>{_e(item.title)}</h2><p class="note">{_e(note)}'
                            f'</p><div class="plot" id="{fig_id}"></div></section>')
            elif kind == "table":
                body.append(_table_html(*item))
            elif kind == "links":
                title, pages, note = item
                items = "".join(f'<li><a href="{_e(href)}">{_e(label)}</a></li>'
                                for label, href in pages.items())
                note_html = f'<p class="note">{_e(note)}</p>' if note else ""
                body.append(f"<section><h2>{_e(title)}</h2>{note_html}<ul>{items}</ul></section>")
            else:
                title, items = item
                body.append(f"<section><h2>{_e(title)}</h2>"
                            + "".join(f"<p>{_e(p)}</p>" for p in items) + "</section>")
        if figures:
            index, blob = arrays.pack()
            payload = json.dumps({"figures": figures, "arrays": index, "blob": blob},
                                 separators=(",", ":"), allow_nan=False, default=_json_default)
            scripts = _SCRIPTS.format(css=_uplot_asset("uPlot.min.css"),
                                      uplot=_script_text(_uplot_asset("uPlot.iife.js")),
                                      payload=payload.replace("</", "<\\/"),
                                      renderer=_script_text(_renderer_js()))
            status = _STATUS
            credit = f"; plots by uPlot {_uplot_version()}, embedded (works offline)"
        else:
            scripts = status = credit = ""
        return _PAGE.format(
            title=_e(self.title), subtitle=_e(self.subtitle), header=self._header(),
            body="\n".join(body), scripts=scripts, status=status, credit=_e(credit),
            made=_e(_made()),
        )

    def links(self, title: str, pages: Mapping[str, str | Path], *, note: str = "") -> Report:
        """Add a list of links (label -> address, relative to the page)."""
        self.sections.append(("links", (title, {k: str(v) for k, v in pages.items()}, note)))
        return self

    def write(self, path: str | Path) -> Path:
        """Write the page to ``path`` (folders are created)."""
        path = Path(path)
        text = self.html()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        return path

    def _header(self) -> str:
        parts = []
        if self.metrics:
            rows = "".join(
                f'<tr><th>{_e(label)}</th><td class="metric" data-label="{_e(label)}"'
                f'{_key_attr(m)} data-value="{_e(json.dumps(m.value, default=_json_default))}">'
                f"{_e(m.text)}</td></tr>" for label, m in self.metrics.items())
            parts.append(f'<table class="metrics"><caption>Summary</caption>{rows}</table>')
        if self.settings:
            rows = "".join(f'<tr><th>{_e(k)}</th><td data-key="{_e(k)}">{_e(_setting_text(v))}'
                           f"</td></tr>" for k, v in self.settings.items())
            parts.append(f'<table class="settings"><caption>Settings</caption>{rows}</table>')
        return "".join(parts)


def _key_attr(m: Metric) -> str:
    return "" if m.key is None else f' data-key="{_e(m.key)}"'


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


def _table_html(title: str, frame: pd.DataFrame, note: str, formats: dict[str, str]) -> str:
    head = "".join(f"<th>{_e(str(c))}</th>" for c in frame.columns)
    rows = []
    for _, row in frame.iterrows():
        cells = []
        for c in frame.columns:
            v = row[c]
            if isinstance(v, float) and np.isnan(v):
                text = "–"
            elif c in formats and v is not None:
                text = formats[c].format(v)
            elif isinstance(v, float):
                text = f"{v:.4g}"
            else:
                text = _setting_text(v)
            cells.append(f"<td>{_e(text)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    note_html = f'<p class="note">{_e(note)}</p>' if note else ""
    return (f"<section><h2>{_e(title)}</h2>{note_html}<table class=\"data\"><thead><tr>{head}"
            f"</tr></thead><tbody>{''.join(rows)}</tbody></table></section>")


def _e(text: str) -> str:
    return html.escape(str(text), quote=True)


def _uplot_asset(name: str) -> str:
    """A file of uPlot as the uplot-python package ships it (``uplot/static/``), cached."""
    if name not in _ASSETS:
        from importlib.resources import files

        try:
            _ASSETS[name] = (files("uplot") / "static" / name).read_text(encoding="utf-8")
        except (ModuleNotFoundError, FileNotFoundError) as exc:  # pragma: no cover
            raise InputError(f"cannot read uPlot's {name} (pip install uplot-python): "
                             f"{exc}") from None
    return _ASSETS[name]


_ASSETS: dict[str, str] = {}


def _uplot_version() -> str:
    """uPlot's version, from the header of its JavaScript (``(v1.6.16)``)."""
    match = re.search(r"\(v(\d+\.\d+\.\d+)\)", _uplot_asset("uPlot.iife.js")[:1000])
    return match.group(1) if match else "(version unknown)"


def _script_text(code: str) -> str:
    """JavaScript to inline in a ``<script>``: it may not close the element itself."""
    if "</script" in code.lower():  # pragma: no cover - neither uPlot nor report.js does
        raise ValueError("inline JavaScript contains '</script'")
    return code


def _renderer_js() -> str:
    """The page's renderer: draws a :meth:`Panels.figure` spec with uPlot (``report.js``)."""
    if "report.js" not in _ASSETS:
        from importlib.resources import files

        _ASSETS["report.js"] = (files("socbounds.studies") / "report.js").read_text(
            encoding="utf-8")
    return _ASSETS["report.js"]


def _made() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("socbounds")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree
        v = "dev"
    return f"socbounds {v}"


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto;
       max-width: 1400px; padding: 12px 24px; color: #222; }}
h1 {{ font-size: 1.4em; margin: 0.3em 0 0.1em; }}
h2 {{ font-size: 1.1em; margin: 1.2em 0 0.2em; }}
.sub {{ color: #555; margin: 0 0 0.6em; }}
header .cards {{ display: flex; flex-wrap: wrap; gap: 24px; align-items: flex-start; }}
table {{ border-collapse: collapse; font-size: 0.9em; }}
caption {{ text-align: left; font-weight: 600; padding-bottom: 4px; }}
th, td {{ padding: 2px 10px 2px 0; text-align: left; vertical-align: top; }}
th {{ color: #555; font-weight: normal; }}
table.settings td {{ max-width: 44ch; }}
td.metric {{ font-weight: 600; font-variant-numeric: tabular-nums; }}
table.data th {{ border-bottom: 1px solid #bbb; font-weight: 600; color: #222; }}
table.data td {{ border-bottom: 1px solid #eee; font-variant-numeric: tabular-nums; }}
.note {{ color: #555; font-size: 0.85em; margin: 0.2em 0 0.4em; max-width: 110ch; }}
#status {{ color: #555; }} #status.error {{ color: #b00; font-weight: 600; }}
footer {{ color: #777; font-size: 0.8em; margin-top: 2em; }}
.fig {{ position: relative; }}
.fig .controls {{ text-align: right; font-size: 0.9em; margin: 0 16px 2px 0; }}
.fig .panel {{ margin-top: 4px; }}
.fig .phead {{ display: flex; justify-content: space-between; align-items: baseline; gap: 12px;
              font-size: 13px; padding: 0 16px 0 0; }}
.fig .ptitle {{ font-weight: 600; color: #333; flex: none; }}
.fig .legend {{ display: flex; flex-wrap: wrap; justify-content: flex-end; gap: 2px 12px;
               font-size: 12px; color: #333; }}
.fig .legend .entry {{ cursor: pointer; white-space: nowrap; user-select: none; }}
.fig .legend .entry.off {{ opacity: 0.35; }}
.fig .legend i {{ display: inline-block; width: 18px; height: 10px; margin-right: 4px;
                 vertical-align: baseline; }}
.fig .legend i.sw-line {{ height: 0; border-top: 2px solid var(--c); vertical-align: middle; }}
.fig .legend i.sw-band {{ background: var(--c); border: 1px solid; }}
.fig .legend i.sw-markers {{ width: 0; height: 12px; border-left: 2px solid var(--c);
                            margin: 0 8px; }}
.fig .legend i.sw-bar {{ width: 10px; background: var(--c); }}
.fig .tip {{ position: absolute; display: none; pointer-events: none; z-index: 20;
            background: rgba(255,255,255,0.96); border: 1px solid #999; border-radius: 3px;
            padding: 4px 7px; font-size: 12px; line-height: 1.35; max-width: 380px;
            box-shadow: 0 1px 4px rgba(0,0,0,0.15); font-variant-numeric: tabular-nums; }}
.fig .tip b {{ display: block; }} .fig .tip .tx {{ color: #666; }}
</style>
</head>
<body>
<header><h1>{title}</h1><p class="sub">{subtitle}</p><div class="cards">{header}</div></header>
{status}
<main>
{body}
</main>
<footer>Made by {made}{credit}.</footer>
{scripts}
</body>
</html>
"""

_STATUS = """<p id="status">Drawing the plots&hellip;</p>
<noscript><p class="error">The plots need JavaScript.</p></noscript>"""

_SCRIPTS = """<style id="uplot-css">{css}</style>
<script id="uplot-js">{uplot}</script>
<script id="payload" type="application/json">{payload}</script>
<script id="renderer">{renderer}</script>"""


# -- reading an estimate back --------------------------------------------------------------

#: columns :meth:`Estimate.to_frame` writes that a report needs
REQUIRED_COLUMNS = (
    "Time [s]", "Current [A]", "Measured voltage [V]", "Paper SOC", "Paper SOC lower",
    "Paper SOC upper", "Cell SOC", "Cell SOC lower", "Cell SOC upper", "Voltage [V]",
    "Voltage lower [V]", "Voltage upper [V]", "Flags",
)
#: a reference or true SOC in an estimate file, per SOC kind (``soc="paper"`` or ``"cell"``)
REFERENCE_COLUMNS = {
    "paper": ("True paper SOC", "Reference paper SOC"),
    "cell": ("True cell SOC", "Reference cell SOC"),
}
#: the SOC columns of a truth file (``socbounds simulate``), per SOC kind
TRUTH_COLUMNS = {"paper": "Paper SOC", "cell": "Cell SOC"}
#: the mode of an estimate read from a file that does not record it (CSV)
MODE_UNKNOWN = "mode not recorded"
#: key of the settings an estimate file carries (``DataFrame.attrs``, kept by Parquet)
SETTINGS_ATTR = "socbounds"


def read_table(path: str | Path) -> pd.DataFrame:
    """A CSV or Parquet table (by its suffix); any failure is an :class:`InputError`."""
    path = Path(path)
    if path.suffix.lower() not in PARQUET_SUFFIXES:
        return read_csv(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises many types for a bad file
        raise InputError(f"cannot read {path} as Parquet: {str(exc).splitlines()[0]}") from None
    if frame.empty:
        raise InputError(f"{path} has no data rows")
    return frame


def reference_kind(frame: pd.DataFrame) -> str:
    """``"cell"`` when the frame's only reference column is a cell SOC, else ``"paper"``."""
    has = {k: any(c in frame.columns for c in cols) for k, cols in REFERENCE_COLUMNS.items()}
    return "cell" if has["cell"] and not has["paper"] else "paper"


def read_estimate(path: str | Path) -> pd.DataFrame:
    """An estimate written by ``socbounds estimate`` (CSV or Parquet), checked."""
    frame = read_table(path)
    check_estimate_frame(frame, path)
    return frame


def check_estimate_frame(frame: pd.DataFrame, source: str | Path = "estimate") -> None:
    """Raise :class:`InputError` unless ``frame`` has the columns of an estimate, numeric."""
    missing = [c for c in REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(
            f"{source}: not an estimate written by `socbounds estimate` (no column "
            f"{missing[0]!r})"
        )
    absent = [f"dSOC/d{n}" for n in THETA_NAMES if f"dSOC/d{n}" not in frame.columns]
    if absent:
        raise InputError(f"{source}: no sensitivity column {absent[0]!r} (an estimate file "
                         "has all four: dSOC/deps, dSOC/dq, dSOC/dgamma, dSOC/ddelta)")
    for column in (*REQUIRED_COLUMNS, *_sensitivity_columns(frame)):
        values = numeric_column(frame, column, source)
        if not np.all(np.isfinite(values)):
            k = int(np.flatnonzero(~np.isfinite(values))[0])
            raise InputError(f"{source}: {column!r} is not finite at row {k} "
                             f"({float(values[k])})")
    flags = frame["Flags"].to_numpy(dtype=float)
    known = float(int(sum(Flag)))  # every bit a flag uses
    bad = (flags < 0) | (flags != np.round(flags)) | (flags > known)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise InputError(f"{source}: 'Flags' must be a bit mask of socbounds' flags (integers "
                         f"from 0 to {int(known)}), got {float(flags[k]):g} at row {k}")
    if np.any(flags.astype(np.int64) & ~int(known)):
        k = int(np.flatnonzero(flags.astype(np.int64) & ~int(known))[0])
        raise InputError(f"{source}: 'Flags' at row {k} ({int(flags[k])}) sets bits no "
                         "socbounds flag uses")
    time = frame["Time [s]"].to_numpy(dtype=float)
    if time.size > 1 and not np.all(np.diff(time) > 0):
        raise InputError(f"{source}: 'Time [s]' is not strictly increasing")


def _sensitivity_columns(frame: pd.DataFrame) -> list[str]:
    return [f"dSOC/d{n}" for n in THETA_NAMES if f"dSOC/d{n}" in frame.columns]


def estimate_from_frame(frame: pd.DataFrame) -> Estimate:
    """The :class:`Estimate` a frame of :meth:`Estimate.to_frame` holds (no concentrations).

    Settings the frame carries in ``attrs["socbounds"]`` (``mode``, ``lambda``) are
    restored; the concentration profiles are not in the file and stay empty.
    """
    check_estimate_frame(frame)
    col = {c: frame[c].to_numpy(dtype=float) for c in frame.columns
           if c in REQUIRED_COLUMNS or c.startswith(("dSOC/d", "Negative particle surface"))}
    n = col["Time [s]"].size
    surface = "Negative particle surface stoichiometry"
    nan = np.full(n, np.nan)
    meta = frame.attrs.get(SETTINGS_ATTR, {})
    return Estimate(
        time=col["Time [s]"], current=col["Current [A]"],
        measured_voltage=col["Measured voltage [V]"],
        soc=col["Paper SOC"], soc_lower=col["Paper SOC lower"], soc_upper=col["Paper SOC upper"],
        cell_soc=col["Cell SOC"], cell_soc_lower=col["Cell SOC lower"],
        cell_soc_upper=col["Cell SOC upper"], voltage=col["Voltage [V]"],
        voltage_lower=col["Voltage lower [V]"], voltage_upper=col["Voltage upper [V]"],
        x_surf=col.get(surface, nan), x_surf_lower=col.get(surface + " lower", nan),
        x_surf_upper=col.get(surface + " upper", nan),
        sensitivity={n_: col[f"dSOC/d{n_}"] for n_ in THETA_NAMES},
        flags=col["Flags"].astype(np.int64), concentration=np.empty((n, 0)),
        radius=np.empty(0), mode=str(meta.get("mode", MODE_UNKNOWN)),
        lam=float(meta.get("lambda", np.nan)),
    )


def estimate_settings(est: Estimate, cell: str | None = None, **extra: Any) -> dict[str, Any]:
    """The settings of an estimate, for a page's header and an estimate file's ``attrs``."""
    settings: dict[str, Any] = {}
    if cell is not None:
        settings["cell"] = cell
    settings.update({"mode": est.mode, "uncertainty (parameter box)": est.bounds.to_dict(),
                     "lambda": est.lam, "N (radial intervals)": int(est.radius.size)})
    if est.uncertainty is not None:  # the certified mode's whole uncertainty model
        settings["uncertainty model (certified)"] = {
            k: v for k, v in est.uncertainty.to_dict().items() if k != "bounds"}
    settings.update(extra)
    return settings


def _reference(
    reference: Any, time: np.ndarray, soc: str, frame: pd.DataFrame | None
) -> np.ndarray | None:
    """The reference SOC per sample of the estimate, or None."""
    if reference is None:
        if frame is None:
            return None
        for column in REFERENCE_COLUMNS[soc]:
            if column in frame.columns:
                return numeric_column(frame, column, "estimate")
        return None
    if isinstance(reference, (str, Path)):
        reference = read_table(reference)
    if isinstance(reference, pd.DataFrame):
        column = TRUTH_COLUMNS[soc]
        if column not in reference.columns:
            column = next((c for c in REFERENCE_COLUMNS[soc] if c in reference.columns), column)
        if column not in reference.columns or "Time [s]" not in reference.columns:
            raise InputError(f"the reference has no 'Time [s]' and {TRUTH_COLUMNS[soc]!r} "
                             f"columns (columns: {list(reference.columns)})")
        t_ref = numeric_column(reference, "Time [s]", "reference")
        values = numeric_column(reference, column, "reference")
        if t_ref.size == time.size and np.allclose(t_ref, time, rtol=0, atol=1e-6):
            return values
        if time[0] < t_ref[0] - 1e-6 or time[-1] > t_ref[-1] + 1e-6:
            raise InputError(
                f"the reference covers {t_ref[0]:g}..{t_ref[-1]:g} s, the estimate "
                f"{time[0]:g}..{time[-1]:g} s"
            )
        return np.interp(time, t_ref, values)
    values = np.asarray(reference, dtype=float)
    if values.shape != time.shape:
        raise InputError(f"the reference has {values.size} samples, the estimate {time.size}")
    if not np.all(np.isfinite(values)):
        raise InputError("the reference SOC is not finite everywhere")
    return values


def _soc_view(est: Estimate, soc: str) -> Estimate:
    """``est`` with the chosen SOC (paper or cell) in its ``soc`` fields."""
    if soc == "paper":
        return est
    return dataclasses.replace(est, soc=est.cell_soc, soc_lower=est.cell_soc_lower,
                               soc_upper=est.cell_soc_upper)


def score(est: Estimate, reference: np.ndarray, soc: str = "paper") -> dict[str, Any]:
    """The study metrics of an estimate against a reference: :func:`convergence_metrics`."""
    return convergence_metrics(est.time, reference, _soc_view(est, soc))


# -- flags -----------------------------------------------------------------------------


def flag_meanings() -> dict[Flag, str]:
    """Each :class:`Flag`'s meaning: the ``#:`` comment above it in its source.

    (Read from the source, the one place the meanings are written; a flag without
    one falls back to its name.)
    """
    text: dict[str, str] = {}
    try:
        source = inspect.getsource(Flag)
    except (OSError, TypeError):  # pragma: no cover - no source (frozen install)
        source = ""
    pending: list[str] = []
    for raw in source.splitlines():
        line = raw.strip()
        if line.startswith("#:"):
            pending.append(line[2:].strip())
            continue
        name = line.split("=", 1)[0].strip() if "=" in line else ""
        if name in Flag.__members__ and pending:
            # plain text for the page: ``code`` and :attr:`roles` of the docstrings dropped
            plain = re.sub(r":\w+:`~?([^`]+)`", r"\1", " ".join(pending))
            text[name] = plain.replace("``", "")
        pending = []
    return {flag: text.get(flag.name or "", (flag.name or "").replace("_", " ").lower())
            for flag in Flag}


def _add_flags(panels: Panels, panel: str, flags: np.ndarray) -> list[str]:
    names = []
    for k, (flag, meaning) in enumerate(flag_meanings().items()):
        name = flag.name or str(int(flag))
        names.append(name)
        panels.markers(panel, (flags & int(flag)) != 0, name=name, meaning=meaning, y=name,
                       color=FLAG_COLORS[k % len(FLAG_COLORS)])
    return names


# -- pages -----------------------------------------------------------------------------


def _time_axis(time: np.ndarray) -> tuple[np.ndarray, str]:
    unit, scale = time_unit(float(time[-1] - time[0]) if time.size else 0.0)
    return (time - time[0]) / scale, f"Time [{unit}]"


def estimate_metrics(scored: Mapping[str, Any] | None, est: Estimate, soc: str = "paper"
                     ) -> dict[str, Metric]:
    """The header numbers: scored metrics (study JSON keys) or, without, the estimate's own."""
    label = "paper" if soc == "paper" else "cell"
    out: dict[str, Metric] = {}
    if scored is not None:
        out["reference inside the interval (after first within 1 %)"] = percent(
            scored.get("coverage"), "coverage")
        if "coverage_after_10min" in scored:
            out["reference inside the interval after 10 min"] = percent(
                scored["coverage_after_10min"], "coverage_after_10min")
        out["mean interval width (after first within 1 %)"] = percent(
            scored.get("mean_width_after"), "mean_width_after")
        out["RMS SOC error (after first within 1 %)"] = percent(
            scored.get("soc_rmse_after"), "soc_rmse_after")
        if "rmse_after_10min" in scored:
            out["RMS SOC error after 10 min"] = percent(scored["rmse_after_10min"],
                                                         "rmse_after_10min")
        out["time to converge (SOC first within 1 %)"] = duration(
            scored.get("soc_within_1pct_s"), "soc_within_1pct_s")
        out["SOC stays within 1 % from"] = duration(
            scored.get("soc_settled_1pct_s"), "soc_settled_1pct_s")
        out["voltage first within 3 mV"] = duration(
            scored.get("voltage_within_3mV_s"), "voltage_within_3mV_s")
        if "rank" in scored:
            out["sensitivity order"] = Metric(list(scored["rank"]),
                                              " > ".join(scored["rank"]), "rank")
        return out
    view = _soc_view(est, soc)
    out[f"mean interval width ({label} SOC)"] = percent(
        float(np.mean(view.soc_upper - view.soc_lower)))
    out[f"final {label} SOC"] = Metric(float(view.soc[-1]),
                                       f"{view.soc[-1]:.4f} in [{view.soc_lower[-1]:.4f}, "
                                       f"{view.soc_upper[-1]:.4f}]")
    flagged = int(np.count_nonzero(est.flags))
    out["flagged samples"] = Metric(flagged, f"{flagged} of {len(est)}")
    ranking = est.ranking()
    out["sensitivity order"] = Metric(list(ranking.index), " > ".join(ranking.index))
    return out


def add_estimate_panels(
    rep: Report,
    est: Estimate,
    reference: np.ndarray | None = None,
    *,
    soc: str = "paper",
    reference_name: str = "reference",
    temperature: tuple[str, np.ndarray] | None = None,
    buckets: int | None = BUCKETS,
    title: str = "Time series",
) -> Panels:
    """The linked time panels of an estimate: SOC and its error, voltage, current,
    temperature, sensitivities and flags."""
    x, x_label = _time_axis(est.time)
    view = _soc_view(est, soc)
    which = "Paper SOC (bulk anode stoichiometry)" if soc == "paper" else "Cell SOC"
    p = rep.panels(title, x, x_label=x_label, buckets=buckets)
    p.panel("soc", f"{which.split(' (')[0]} [-]", weight=2.0, title=which)
    if reference is not None:
        p.panel("error", "SOC error [-]", title=f"Error: estimate − {reference_name}")
    p.panel("voltage", "Voltage [V]", weight=1.5,
            title="Voltage: measured, estimated, bounds (axis fitted to the voltage; "
                  "double-click to autoscale)", y_range=_voltage_range(est))
    p.panel("current", "Current [A]", title="Current (positive on discharge)")
    if temperature is not None:
        p.panel("temperature", temperature[0], title="Temperature")
    p.panel("sens", "dSOC/dθ [-]", title="Sensitivities dSOC/dθ")
    p.panel("flags", "", weight=0.8, title="Flags (hover for their meaning)",
            categories=[f.name or "" for f in Flag])
    p.band("soc", view.soc_lower, view.soc_upper, name=f"interval ({est.mode})")
    p.line("soc", view.soc, name="estimate", color=COLORS["soc"])
    if reference is not None:
        p.line("soc", reference, name=reference_name, color=COLORS["reference"], width=1.4)
        p.band("error", view.soc_lower - reference, view.soc_upper - reference,
               name="interval − " + reference_name, color=COLORS["error"])
        p.line("error", view.soc - reference, name="error", color=COLORS["error"],
               legend=False)
        p.hline("error", 0.0)
    p.line("voltage", est.measured_voltage, name="measured voltage", color=COLORS["measured"],
           width=0.8)
    p.band("voltage", est.voltage_lower, est.voltage_upper, name="voltage bounds",
           color=COLORS["voltage"], opacity=0.2)
    p.line("voltage", est.voltage, name="estimated voltage", color=COLORS["voltage"])
    p.line("current", est.current, name="current", color=COLORS["current"], legend=False)
    if temperature is not None:
        p.line("temperature", temperature[1], name="temperature", color=COLORS["temperature"],
               legend=False)
    for name in THETA_NAMES:
        p.line("sens", est.sensitivity[name], name=f"dSOC/d{_SYMBOLS[name]}", color=COLORS[name])
    _add_flags(p, "flags", np.asarray(est.flags, dtype=np.int64))
    return p


_SYMBOLS = {"eps": "ε", "q": "q", "gamma": "γ", "delta": "δ"}


def _voltage_range(est: Estimate) -> list[float]:
    """The initial voltage axis: every measured sample, and the estimated voltage but for
    its start-up transient (the bounds are wide while the observer starts up;
    double-click autoscales to everything)."""
    measured = est.measured_voltage[np.isfinite(est.measured_voltage)]
    estimated = est.voltage[np.isfinite(est.voltage)]
    lo, hi = np.percentile(np.concatenate([measured, estimated]), [0.1, 99.9])
    if measured.size:  # a measured spike (a sensor fault) is not cut off
        lo, hi = min(lo, float(measured.min())), max(hi, float(measured.max()))
    pad = 0.1 * (hi - lo) + 0.01
    return [float(lo - pad), float(hi + pad)]


def _temperature(frame: pd.DataFrame | None) -> tuple[str, np.ndarray] | None:
    if frame is None:
        return None
    for column in frame.columns:
        if "temperature" in str(column).lower():
            raw = frame[column]
            values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
            text = np.flatnonzero(np.isnan(values) & raw.notna().to_numpy()
                                  & (raw.astype(str).str.lower() != "nan").to_numpy())
            if text.size:
                raise InputError(f"estimate: column {column!r} is not a number at sample "
                                 f"{int(text[0])} ({raw.iloc[int(text[0])]!r})")
            # missing readings are gaps in the panel; none at all, no panel
            return None if np.isnan(values).all() else (str(column), values)
    return None


def estimate_report(
    result: Estimate | pd.DataFrame,
    reference: Any = None,
    *,
    title: str | None = None,
    settings: Mapping[str, Any] | None = None,
    metrics: Mapping[str, Any] | None = None,
    soc: str = "paper",
    reference_name: str = "reference",
    buckets: int | None = BUCKETS,
    source: str = "",
    temperature: tuple[str, np.ndarray] | None = None,
) -> Report:
    """The page of one estimate: settings, summary metrics and linked time panels.

    Parameters
    ----------
    result : Estimate or DataFrame
        An estimate, or the table :meth:`Estimate.to_frame` wrote (``socbounds estimate``).
    reference : array, DataFrame, path or None
        The true or reference SOC (of the kind ``soc``): per sample, or a table with
        ``Time [s]`` and ``Paper SOC`` / ``Cell SOC`` (a ``socbounds simulate`` file),
        interpolated to the estimate's times. Without one, a column of
        :data:`REFERENCE_COLUMNS` in the frame is used when present.
    settings : mapping, optional
        Header settings; default those of the estimate (and of the frame's ``attrs``).
    metrics : mapping, optional
        The scored metrics (the keys of :func:`convergence_metrics`, as in a study's JSON)
        when already computed; else computed here by :func:`score` when there is a reference.
    soc : {"paper", "cell"}
        Which SOC to show and score.
    buckets : int or None
        Display buckets of the min/max decimation (None: draw every sample).
    temperature : (label, array), optional
        The cell's temperature per sample, drawn in its own panel; default a
        temperature column of the frame when there is one.
    """
    if soc not in TRUTH_COLUMNS:
        raise InputError(f"soc must be 'paper' or 'cell', got {soc!r}")
    frame = result if isinstance(result, pd.DataFrame) else None
    est = estimate_from_frame(frame) if frame is not None else result
    if not isinstance(est, Estimate):
        raise InputError(f"an estimate report needs an Estimate or its frame, got "
                         f"{type(result).__name__}")
    ref = _reference(reference, est.time, soc, frame)
    if settings is None:
        base = dict(frame.attrs.get(SETTINGS_ATTR, {})) if frame is not None else {}
        settings = base or (estimate_settings(est) if frame is None else
                            {"settings": "not recorded in the file (CSV carries none; write "
                                         "Parquet, or use `socbounds estimate --report`)"})
    settings = {**dict(settings), "samples": len(est),
                "duration": duration(float(est.time[-1] - est.time[0])).text}
    if source:
        settings["source"] = source
    if metrics is None and ref is not None:
        metrics = score(est, ref, soc)
    rep = Report(title or f"Interval SOC estimate: {est.name}", settings,
                 estimate_metrics(metrics, est, soc),
                 subtitle=("Scored against the " + reference_name) if metrics else
                 "No reference SOC: the header shows the estimate's own numbers")
    add_estimate_panels(rep, est, ref, soc=soc, reference_name=reference_name,
                        temperature=temperature or _temperature(frame), buckets=buckets)
    return rep


def study_report(study: Any, name: str | None = None, *, buckets: int | None = BUCKETS
                 ) -> Report:
    """The page of one ``reproduce`` output.

    Parameters
    ----------
    study : Experiment, dict or RankingResult
        A paper experiment (:func:`socbounds.studies.paper.run_experiment`), a mode
        comparison against a reference (``run_measured``, ``run_dfn_mismatch``: a dict
        with ``results`` per mode), or the sensitivity ranking (``run_ranking``).
    name : str, optional
        The study's name (``measured``, ``mismatch``); used in the title.
    """
    from socbounds.studies.paper import Experiment
    from socbounds.studies.ranking import RankingResult

    if isinstance(study, Experiment):
        est = study.estimate
        settings = {**dict(study.metrics.get("settings", {})),
                    "N (radial intervals)": int(est.radius.size)}
        return estimate_report(
            study.estimate, study.truth.soc, title=f"Reproduction: {study.name}",
            settings=settings, metrics=study.metrics, reference_name="true SOC (plant)",
            buckets=buckets, source=study.source)
    if isinstance(study, RankingResult):
        return ranking_report(study.to_json())
    if isinstance(study, Mapping) and "results" in study:
        return modes_report(study, name or "study", buckets=buckets)
    raise InputError(f"no report page for a {type(study).__name__}")


def _observer_settings(estimates: Iterable[Estimate]) -> dict[str, Any]:
    """lambda, N and each mode's uncertainty model, for a page of several estimates."""
    out: dict[str, Any] = {}
    for est in estimates:
        out.setdefault("lambda", est.lam)
        out.setdefault("N (radial intervals)", int(est.radius.size))
        model = est.uncertainty.to_dict() if est.uncertainty is not None \
            else {"parameter box": est.bounds.to_dict()}
        out[f"uncertainty ({est.mode})"] = model
    return out


def modes_report(study: Mapping[str, Any], name: str, *, buckets: int | None = BUCKETS
                 ) -> Report:
    """One estimate per interval mode against a reference (the measured and DFN studies)."""
    from socbounds.studies.reporting import STUDY_TITLES, summarise_study

    summary = summarise_study(dict(study))
    metrics: dict[str, Metric] = {}
    for mode, m in summary["modes"].items():
        metrics[f"{mode}: reference inside after 10 min"] = percent(
            m["coverage_after_10min"], f"modes.{mode}.coverage_after_10min")
        metrics[f"{mode}: RMS SOC error after 10 min"] = percent(
            m["rmse_after_10min"], f"modes.{mode}.rmse_after_10min")
        metrics[f"{mode}: mean width"] = percent(m["mean_width_after"],
                                                 f"modes.{mode}.mean_width_after")
        metrics[f"{mode}: SOC first within 1 %"] = duration(
            m["soc_within_1pct_s"], f"modes.{mode}.soc_within_1pct_s")
    settings = {k: v for k, v in summary.items() if k != "modes"}
    settings.update(_observer_settings(r["estimate"] for r in study["results"].values()))
    rep = Report(STUDY_TITLES.get(name, name), settings, metrics,
                 subtitle="Each interval mode against the reference SOC")
    time = np.asarray(study["time"], dtype=float)
    truth = np.asarray(study["truth"], dtype=float)
    x, x_label = _time_axis(time)
    p = rep.panels("SOC per mode", x, x_label=x_label, buckets=buckets)
    results = study["results"]
    for mode in results:
        p.panel(mode, "Paper SOC [-]", weight=1.5, title=f"{mode} mode")
    p.panel("error", "SOC error [-]", title="Error: estimate − reference, per mode")
    first = next(iter(results.values()))["estimate"]
    p.panel("voltage", "Voltage [V]", weight=1.2, title="Voltage")
    p.panel("current", "Current [A]", title="Current (positive on discharge)")
    p.panel("sens", "dSOC/dθ [-]", title=f"Sensitivities dSOC/dθ ({first.mode} mode)")
    p.panel("flags", "", weight=0.8, title=f"Flags of the {next(iter(results))} mode",
            categories=[f.name or "" for f in Flag])
    for theta, values in first.sensitivity.items():
        p.line("sens", values, name=f"dSOC/d{_SYMBOLS.get(theta, theta)}",
               color=COLORS.get(theta, COLORS["soc"]))
    for mode, r in results.items():
        est = r["estimate"]
        p.band(mode, est.soc_lower, est.soc_upper, name=f"interval ({mode})",
               color=COLORS.get(mode, COLORS["soc"]))
        p.line(mode, est.soc, name=f"estimate ({mode})", color=COLORS.get(mode, COLORS["soc"]))
        p.line(mode, truth, name="reference", color=COLORS["reference"], legend=mode == first.mode)
        p.line("error", est.soc - truth, name=f"error ({mode})",
               color=COLORS.get(mode, COLORS["soc"]))
    p.hline("error", 0.0)
    p.band("voltage", first.voltage_lower, first.voltage_upper,
           name=f"voltage bounds ({first.mode})", color=COLORS["voltage"])
    p.line("voltage", first.measured_voltage, name="measured voltage", color=COLORS["measured"],
           width=0.8)
    p.line("voltage", first.voltage, name="estimated voltage", color=COLORS["voltage"])
    p.line("current", first.current, name="current", color=COLORS["current"], legend=False)
    _add_flags(p, "flags", np.asarray(first.flags, dtype=np.int64))
    rep.table("Per mode", pd.DataFrame([
        {"mode": mode, **{k: m.get(k) for k in (
            "coverage_after_10min", "rmse_after_10min", "mean_width_after", "coverage",
            "soc_within_1pct_s")}} for mode, m in summary["modes"].items()]),
        formats={"coverage_after_10min": "{:.2%}", "rmse_after_10min": "{:.2%}",
                 "mean_width_after": "{:.2%}", "coverage": "{:.2%}",
                 "soc_within_1pct_s": "{:.0f} s"})
    return rep


def ranking_report(ranking: Mapping[str, Any]) -> Report:
    """The sensitivity ranking over the cycles (the JSON of ``write_ranking``)."""
    cycles = ranking["cycles"]
    metrics = {"mean order": Metric(list(ranking["order"]), " > ".join(ranking["order"]),
                                    "order"),
               "paper's order": " > ".join(ranking.get("paper_order", [])),
               "gamma first on every cycle": str(ranking.get("gamma_first_on_every_cycle"))}
    rep = Report("Sensitivity ranking over drive cycles",
                 {"source": ranking.get("source", ""), "mode": ranking.get("mode", ""),
                  "variable": ranking.get("sensitivity_variable", ""),
                  "normalisation": ranking.get("normalisation", "")}, metrics)
    p = rep.panels("Normalised S_rank per parameter", buckets=None, height=420)
    p.panel("rank", "normalised S_rank [-]")
    labels = [_SYMBOLS[n] for n in THETA_NAMES]
    for k, (cycle, c) in enumerate(cycles.items()):
        p.bar("rank", labels, [c["normalised"][n] for n in THETA_NAMES], name=cycle,
              color=FLAG_COLORS[k % len(FLAG_COLORS)])
    p.bar("rank", labels, [ranking["mean_normalised"][n] for n in THETA_NAMES],
          name="mean", color="#333333")
    rep.table("Per cycle", pd.DataFrame([
        {"cycle": cycle, "order": " > ".join(c["order"]), "duration [s]": c["duration_s"],
         **{f"S_rank {n}": c["S_rank"][n] for n in THETA_NAMES}}
        for cycle, c in cycles.items()]))
    return rep


def validation_report(result: Mapping[str, Any]) -> Report:
    """The coverage study's page from its JSON (``validation.json``: settings, conditions).

    Per condition of the matrix and per mode: coverage (pooled and worst trial), mean
    width and the width against the sampled hull; then every trial.
    """
    try:
        settings, conditions = result["settings"], result["conditions"]
        summaries = {name: {m: v for m, v in c["summary"].items() if isinstance(v, Mapping)}
                     for name, c in conditions.items()}
    except (KeyError, TypeError, AttributeError):
        raise InputError("not a validation result: needs 'settings' and 'conditions', each "
                         "with a 'summary'") from None
    names = list(summaries)
    modes = list(dict.fromkeys(m for s in summaries.values() for m in s))
    metrics: dict[str, Metric] = {}
    for name, summary in summaries.items():
        for mode in ("certified", "paper"):
            if mode in summary:
                metrics[f"{name}: {mode} coverage"] = percent(
                    summary[mode]["coverage"], f"conditions.{name}.summary.{mode}.coverage")
    trials = sum(len(c.get("trials", [])) for c in conditions.values())
    rep = Report("Coverage study: do the intervals contain the true SOC?", settings, metrics,
                 subtitle=f"{len(names)} conditions, {trials} random true cells; coverage "
                          "scored after the burn-in")
    p = rep.panels("Per condition", buckets=None, height=720)
    p.panel("coverage", "true SOC inside [%]", title="Coverage, pooled over the trials")
    p.panel("worst", "worst trial [%]", title="Coverage of the worst trial")
    p.panel("ratio", "width / sampled hull", title="Mean width against the sampled hull")
    for mode in modes:
        color = COLORS.get(mode, "#333333")
        rows = [summaries[n].get(mode, {}) for n in names]
        p.bar("coverage", names, [100 * r.get("coverage", np.nan) for r in rows], name=mode,
              color=color)
        p.bar("worst", names, [100 * r.get("worst_trial_coverage", np.nan) for r in rows],
              name=mode, color=color)
        p.bar("ratio", names, [r.get("width_ratio_to_sampled_hull", np.nan) for r in rows],
              name=mode, color=color)
    table = [{"condition": n, "mode": m, **summaries[n][m]} for n in names for m in summaries[n]]
    rep.table("Summary per condition and mode", pd.DataFrame(table),
              formats={"coverage": "{:.2%}", "worst_trial_coverage": "{:.2%}",
                       "mean_width": "{:.2%}"})
    rows = []
    for name, c in conditions.items():
        for k, t in enumerate(c.get("trials", []), 1):
            row: dict[str, Any] = {"condition": name, "trial": k}
            row.update({f"{m} coverage": t[m]["coverage"] for m in modes if m in t})
            rows.append(row)
    rep.table("Trials", pd.DataFrame(rows), formats={f"{m} coverage": "{:.2%}" for m in modes})
    return rep


def fit_report(
    ocv: pd.DataFrame | Mapping[str, Any] | None = None,
    pulses: Mapping[str, pd.DataFrame | Mapping[str, Any]] | None = None,
    *,
    title: str = "Parameter fit",
    settings: Mapping[str, Any] | None = None,
    metrics: Mapping[str, Any] | None = None,
    parameters: pd.DataFrame | Mapping[str, Any] | None = None,
    ocv_note: str = "",
) -> Report:
    """The page of a parameter fit: OCV and pulse fits with their residuals.

    Parameters
    ----------
    ocv : DataFrame or mapping of arrays, optional
        Columns ``"Capacity [Ah]"`` (the x axis: any first column is used if that one
        is absent), ``"Measured voltage [V]"`` and ``"Model voltage [V]"``.
    pulses : mapping, optional
        Per pulse name, columns ``"Time [s]"``, ``"Measured voltage [V]"``, ``"Model
        voltage [V]"`` and optionally ``"Current [A]"`` and ``"Residual about the rests
        [V]"`` (what a fit of the voltage changes minimises, drawn beside the plain
        residual); one pulse is shown at a time (a menu picks it), with a table of the
        RMS residual of each.
    settings, metrics : mapping, optional
        The header (see :class:`Report`).
    parameters : DataFrame or mapping, optional
        The fitted values, shown as a table (a mapping: name -> value).
    """
    rep = Report(title, settings, metrics, subtitle="Residual = model − measured")
    if parameters is not None:
        frame = parameters if isinstance(parameters, pd.DataFrame) else pd.DataFrame(
            {"parameter": list(parameters), "value": list(parameters.values())})
        rep.table("Fitted parameters", frame)
    if ocv is not None:
        ocv = pd.DataFrame(dict(ocv)) if not isinstance(ocv, pd.DataFrame) else ocv
        x_col = "Capacity [Ah]" if "Capacity [Ah]" in ocv.columns else str(ocv.columns[0])
        x = numeric_column(ocv, x_col, "ocv")
        measured = numeric_column(ocv, "Measured voltage [V]", "ocv")
        model = numeric_column(ocv, "Model voltage [V]", "ocv")
        order = np.argsort(x, kind="stable")
        x, measured, model = x[order], measured[order], model[order]
        p = rep.panels("OCV fit", x, x_label=x_col, sample_name="points", note=ocv_note)
        p.panel("ocv", "Voltage [V]", weight=2.0, title="Open-circuit voltage")
        p.panel("residual", "Residual [mV]", title="Residual (model − measured)")
        p.line("ocv", measured, name="measured", color=COLORS["measured"], width=2.0)
        p.line("ocv", model, name="model", color=COLORS["model"])
        p.line("residual", 1e3 * (model - measured), name="residual", color=COLORS["model"],
               legend=False)
        p.hline("residual", 0.0)
    if pulses:
        p = rep.panels("Pulse fits", x_label="Time since pulse start [s]", buckets=None,
                       sample_name="samples")
        p.panel("voltage", "Voltage [V]", weight=2.0, title="Terminal voltage")
        p.panel("residual", "Residual [mV]", title="Residual (model − measured)")
        has_current = any("Current [A]" in (q.columns if isinstance(q, pd.DataFrame) else q)
                          for q in pulses.values())
        if has_current:
            p.panel("current", "Current [A]", title="Current (positive on discharge)")
        p.hline("residual", 0.0)
        rows = []
        for name, pulse in pulses.items():
            frame = pulse if isinstance(pulse, pd.DataFrame) else pd.DataFrame(dict(pulse))
            t = numeric_column(frame, "Time [s]", name)
            t = t - t[0]
            measured = numeric_column(frame, "Measured voltage [V]", name)
            model = numeric_column(frame, "Model voltage [V]", name)
            p.line("voltage", measured, x=t, name="measured", color=COLORS["measured"],
                   width=2.0, group=name)
            p.line("voltage", model, x=t, name="model", color=COLORS["model"], group=name)
            p.line("residual", 1e3 * (model - measured), x=t, name="residual",
                   color=COLORS["model"], group=name)
            row = {"pulse": name, "samples": int(t.size),
                   "RMS residual [mV]": float(1e3 * np.sqrt(np.mean((model - measured) ** 2))),
                   "max |residual| [mV]": float(1e3 * np.max(np.abs(model - measured)))}
            if ABOUT_RESTS in frame.columns:
                about = numeric_column(frame, ABOUT_RESTS, name)
                p.line("residual", 1e3 * about, x=t, name="about the rests (fitted)",
                       color=COLORS["reference"], group=name)
                row["RMS about the rests [mV]"] = float(1e3 * np.sqrt(np.mean(about**2)))
            if "Current [A]" in frame.columns:
                p.line("current", numeric_column(frame, "Current [A]", name), x=t,
                       name="current", color=COLORS["current"], group=name, legend=False)
            rows.append(row)
        rep.table("Pulses", pd.DataFrame(rows), formats={
            "RMS residual [mV]": "{:.3g}", "max |residual| [mV]": "{:.3g}",
            "RMS about the rests [mV]": "{:.3g}"})
    return rep


#: a pulse's residual of the voltage changes about its rests (what the pulse fit minimises)
ABOUT_RESTS = "Residual about the rests [V]"
#: a rest longer than this [s], after this fraction of the capacity has moved since the
#: set began, starts a new set of pulses on the fit page (one set per SOC level)
PULSE_SET_REST = 600.0
PULSE_SET_CHARGE = 0.03


def _pulse_sets(time: np.ndarray, on: np.ndarray, charge: np.ndarray,
                capacity: float) -> list[slice]:
    """The pulse test cut into its sets: one per SOC level (see :data:`PULSE_SET_REST`)."""
    starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    cuts = [0]
    for s in starts[starts > 0]:
        before = np.flatnonzero(on[:s])
        rest = time[s] - time[before[-1]] if before.size else time[s] - time[0]
        moved = abs(charge[s] - charge[cuts[-1]]) >= PULSE_SET_CHARGE * capacity
        if rest >= PULSE_SET_REST and moved:
            cuts.append(int(s))
    cuts.append(time.size)
    return [slice(a, b) for a, b in itertools.pairwise(cuts) if b - a > 1]


def cell_fit_report(fit: Any, *, title: str | None = None,
                    sources: Mapping[str, Any] | None = None) -> Report:
    """The page of :func:`socbounds.studies.fitting.fit_cell`'s result (``socbounds fit``).

    The OCV fit against charge, the pulse test cut into its sets (one at a time,
    a menu picks it) and the 1C check when there is one, each with its residual; the
    parameters with their 95 % intervals and whether the data identify them; the
    header's numbers are those of the fit report (``cell.json``'s ``fit`` section).

    Parameters
    ----------
    fit : CellFit
    sources : mapping, optional
        The files the fit read (label -> path), shown in the header.
    """
    from socbounds.cell.reduced import ReducedModel
    from socbounds.studies.fitting.report import DESCRIPTIONS

    report, cell = fit.report, fit.cell
    lo, hi = report["ocv"]["fit_range"]
    branch = fit.ocv_test.discharge
    reduced = ReducedModel(cell)
    capacity = fit.ocv_test.capacity
    ocv = {"Capacity [Ah]": branch.charge,
           "Measured voltage [V]": fit.pseudo_ocv,
           "Model voltage [V]": reduced.ocv(reduced.paper_soc(1.0 - branch.charge / capacity))}
    from socbounds.studies.fitting.pulses import event_path

    record = fit.pulse_record
    about = (fit.pulse_model - event_path(fit.pulse_model, record.on, record.charge,
                                          record.segments)) - (record.voltage - record.reference)
    pulses: dict[str, dict[str, np.ndarray]] = {}
    for k, sl in enumerate(_pulse_sets(record.time, record.on, record.charge,
                                                 record.capacity)):
        name = f"set {k + 1} (from cell SOC {100 * record.soc[sl.start]:.0f} %)"
        pulses[name] = {"Time [s]": record.time[sl], "Measured voltage [V]": record.voltage[sl],
                        "Model voltage [V]": fit.pulse_model[sl],
                        "Current [A]": record.current[sl], ABOUT_RESTS: about[sl]}
    if fit.check is not None and fit.check_model is not None:
        n = fit.check_model.size
        pulses["1C check (not fitted)"] = {
            "Time [s]": fit.check.time[:n], "Measured voltage [V]": fit.check.voltage[:n],
            "Model voltage [V]": fit.check_model, "Current [A]": fit.check.current[:n]}
    rows = []
    for name, p in report["parameters"].items():
        rows.append({"parameter": name, "meaning": DESCRIPTIONS.get(name, ""),
                     "value": p["value"], "unit": p["unit"], "95 % lower": p["ci95"][0],
                     "95 % upper": p["ci95"][1],
                     "identified": "yes" if p["identified"] else f"no: {p['note']}"})
    metrics: dict[str, Metric] = {
        f"OCV fit RMS residual ({lo:.0%}-{hi:.0%} of the charge, the fitted range)":
        _mv_metric(report["ocv"]["rms_V"], "ocv.rms_V"),
        "pulse fit RMS residual (of the voltage changes about the rests, what the fit "
        "minimises)": _mv_metric(report["pulses"]["rms_V"], "pulses.rms_V"),
        "rest check RMS (relaxed voltage vs OCV)": _mv_metric(report["rest_check"]["rms_V"],
                                                               "rest_check.rms_V"),
    }
    if report.get("check"):
        metrics["1C check RMS (not fitted)"] = _mv_metric(report["check"]["rms_V"],
                                                          "check.rms_V")
    metrics["capacity (C/20 discharge)"] = Metric(report["ocv"]["capacity_Ah"],
                                                  f"{report['ocv']['capacity_Ah']:.4f} Ah",
                                                  "ocv.capacity_Ah")
    metrics["parameters the data cannot identify"] = Metric(
        list(report["unidentified"]), ", ".join(report["unidentified"]) or "none",
        "unidentified")
    settings: dict[str, Any] = {"cell": cell.name, **{k: str(v) for k, v in
                                                     (sources or {}).items()},
                                "OCV branch": report["ocv"]["branch"],
                                "observer lambda (chosen on the pulse test)":
                                report["observer"]["lambda"]}
    note = (f"The header's OCV residual is over the fitted range, {lo:.0%} to {hi:.0%} of "
            f"the C/20 charge ({lo * capacity:.3g} to {hi * capacity:.3g} Ah); the ends, "
            "where the test's own polarisation dominates, are drawn but not fitted.")
    rep = fit_report(ocv, pulses, title=title or f"Parameter fit: {cell.name}",
                     settings=settings, metrics=metrics, parameters=pd.DataFrame(rows),
                     ocv_note=note)
    rep.text("Uncertainty model (certified mode)", [
        ", ".join(f"{k} = {v}" for k, v in fit.uncertainty.to_dict().items())])
    return rep


def _mv_metric(value: float | None, key: str) -> Metric:
    text = "-" if value is None or value != value else f"{1e3 * value:.2f} mV"
    return Metric(value, text, key)


def panasonic_report(study: Mapping[str, Any], *, buckets: int | None = BUCKETS) -> Report:
    """The page of ``reproduce panasonic``: every drive cycle and the fit behind them.

    Per cycle the cell SOC with its certified interval against the coulomb-counted
    reference, the error, measured and estimated voltage, current and battery
    temperature (one figure per cycle); a table of the study's metrics (the keys of
    ``panasonic.json``); then the fit (:func:`cell_fit_report`'s sections).
    """
    from socbounds.studies.panasonic import AIM, MUST, summarise

    summary = summarise(dict(study))
    fit = study["fit"]
    metrics: dict[str, Metric] = {}
    for name, m in summary["cycles"].items():
        metrics[f"{name}: RMS cell-SOC error"] = percent(m["rmse"], f"cycles.{name}.rmse")
        metrics[f"{name}: reference inside the interval"] = percent(
            m["coverage"], f"cycles.{name}.coverage")
        metrics[f"{name}: mean width"] = percent(m["mean_width"], f"cycles.{name}.mean_width")
        metrics[f"{name}: error first < 2 %"] = duration(
            m["first_within_2pct_s"], f"cycles.{name}.first_within_2pct_s")
    settings = {"cell": fit.cell.name, "mode": "certified",
                **_observer_settings(r["estimate"] for r in study["cycles"].values()),
                "observer start (cell SOC)": summary["cell_soc0"],
                "scored after": duration(summary["burn_in_s"]).text,
                "must": MUST, "aim": AIM, "data": summary["citation"]}
    rep = Report("A real cell: Panasonic 18650PF (25 degC)", settings, metrics,
                 subtitle="Fitted on the characterisation tests only; each drive cycle "
                          "scored against the tester's charge counter")
    rows = [{"cycle": name, **{k: m[k] for k in ("rmse", "max_error", "coverage",
                                                  "mean_width")},
             "error first < 2 %": duration(m["first_within_2pct_s"]).text,
             "stays < 2 % from": duration(m["settled_within_2pct_s"]).text}
            for name, m in summary["cycles"].items()]
    rep.table("Per cycle (after the first 10 minutes)", pd.DataFrame(rows),
              formats={k: "{:.2%}" for k in ("rmse", "max_error", "coverage", "mean_width")})
    for name, result in study["cycles"].items():
        meas = result["measurement"]
        temperature = (None if meas.temperature is None else
                       ("Temperature [degC]", np.asarray(meas.temperature) - 273.15))
        add_estimate_panels(rep, result["estimate"], result["reference"], soc="cell",
                            reference_name="coulomb-counted reference",
                            temperature=temperature, buckets=buckets, title=name)
    for kind, item in cell_fit_report(fit).sections:
        rep.sections.append((kind, item))
    return rep


def index_report(title: str, pages: Mapping[str, str | Path], notes: Sequence[str] = ()
                 ) -> Report:
    """A page of links to other pages (``reproduce all``), and what did not run."""
    rep = Report(title, subtitle="One page per experiment and study")
    rep.links("Pages", {name: Path(path).name for name, path in pages.items()},
              note="The pages sit beside this one.")
    if notes:
        rep.text("Not run", notes)
    return rep

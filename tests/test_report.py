"""HTML report pages: decimation, the numbers in the header, flags, the CLI (no browser).

The browser tests are in ``test_report_browser.py``.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from _report_data import page_figures, page_metric_texts, page_metrics, trace, week_frame
from socbounds import cli
from socbounds.estimation.flags import Flag
from socbounds.studies import report as rp
from socbounds.studies.scoring import convergence_metrics

ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
#: the size budget of a page, a 7-day record at 1 Hz included
SIZE_BUDGET = 5_000_000


@pytest.fixture(scope="module")
def week() -> pd.DataFrame:
    return week_frame()


@pytest.fixture(scope="module")
def week_page(week: pd.DataFrame, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("week") / "week.html"
    return rp.estimate_report(week, reference_name="truth").write(path)


# -- decimation ------------------------------------------------------------------------


def _bucket_of(x_raw: np.ndarray, buckets: rp.Buckets) -> np.ndarray:
    return np.searchsorted(buckets.starts, np.arange(x_raw.size), side="right") - 1


def test_buckets_keep_the_extremes_of_every_bucket() -> None:
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.uniform(0.5, 1.5, 50_000))
    y = np.cumsum(rng.normal(0, 1, x.size)) + rng.normal(0, 5, x.size)
    b = rp.Buckets.over(x, 700)
    assert b.decimated and len(b) <= 700
    ids = _bucket_of(x, b)
    lo, hi = b.reduce(y, "lower")[::2], b.reduce(y, "upper")[::2]
    np.testing.assert_array_equal(lo, pd.Series(y).groupby(ids).min().to_numpy())
    np.testing.assert_array_equal(hi, pd.Series(y).groupby(ids).max().to_numpy())
    pair = b.reduce(y, "value").reshape(-1, 2)
    np.testing.assert_array_equal(pair.min(1), lo)
    np.testing.assert_array_equal(pair.max(1), hi)
    # the pair is in time order: a falling signal is drawn falling
    falling = b.reduce(-x, "value").reshape(-1, 2)
    assert np.all(falling[:, 0] >= falling[:, 1])
    # a short series is not decimated: every sample is drawn as it is
    short = rp.Buckets.over(x[:1000], 700)
    assert not short.decimated
    np.testing.assert_array_equal(short.reduce(y[:1000], "lower"), y[:1000])


def test_the_drawn_week_envelope_contains_every_raw_sample(
    week: pd.DataFrame, week_page: Path
) -> None:
    """What the page draws (read back from the file) contains all 604 801 samples."""
    fig = page_figures(week_page.read_text())[0]
    t_raw = week["Time [s]"].to_numpy()
    x_raw = t_raw / 3600.0  # the page's axis is in hours for a week

    def drawn(name: str, key: str = "y") -> tuple[np.ndarray, np.ndarray]:
        tr = trace(fig, name)
        return np.asarray(tr["x"]), np.asarray(tr[key])

    checked = 0
    for band, lower_col, upper_col in (
        # a frame without its settings (as a CSV comes back) does not say its mode
        (f"interval ({rp.MODE_UNKNOWN})", "Paper SOC lower", "Paper SOC upper"),
        ("voltage bounds", "Voltage lower [V]", "Voltage upper [V]"),
    ):
        assert trace(fig, band)["type"] == "band"
        x_lo, y_lo = drawn(band, "lower")
        x_hi, y_hi = drawn(band, "upper")
        assert x_lo.size < 10_000, "the week is decimated"
        # the band is drawn as straight lines between its points: interpolate it
        assert np.all(np.interp(x_raw, x_lo, y_lo) <= week[lower_col].to_numpy())
        assert np.all(np.interp(x_raw, x_hi, y_hi) >= week[upper_col].to_numpy())
        checked += 2
    b = rp.Buckets.over(x_raw, rp.BUCKETS)
    ids = _bucket_of(x_raw, b)
    for name, column in (("estimate", "Paper SOC"), ("truth", "True paper SOC"),
                         ("measured voltage", "Measured voltage [V]"),
                         ("current", "Current [A]"), ("dSOC/dγ", "dSOC/dgamma")):
        x, y = drawn(name)
        np.testing.assert_array_equal(x, b.x(x_raw))
        pair = y.reshape(-1, 2)
        raw = week[column].to_numpy()
        assert np.all(pair.min(1)[ids] <= raw) and np.all(raw <= pair.max(1)[ids]), name
        checked += 1
    assert checked == 9
    # every flagged sample lies in a bucket that shows its flag
    for flag in Flag:
        x, _ = drawn(flag.name)
        flagged = (week["Flags"].to_numpy() & int(flag)) != 0
        shown = set(np.round(x, 9))
        assert {round(v, 9) for v in b.x(x_raw)[::2][np.unique(ids[flagged])]} <= shown
    assert "min/max decimation" in week_page.read_text()


def test_a_zoomed_view_still_says_it_is_decimated(week_page: Path) -> None:
    """The bucket width is on the time axis (seen when zoomed in), in a readable unit."""
    html = week_page.read_text()
    fig = page_figures(html)[0]
    width = 7 * 86400 / rp.BUCKETS  # the week's span over the buckets, in seconds
    # the time axis's title, under the bottom panel
    assert fig["x_label"] == f"Time [h] · min/max per {width:.4g} s bucket"
    assert f"display buckets of at most {width:.4g} s each" in html
    flag = next(t for t in fig["data"] if t["name"] == Flag.BOUNDS_CLIPPED.name)
    assert f"of the samples in the {width:.4g} s from {{x}} h" in flag["span"]


def test_voltage_axis_shows_every_measured_sample(estimates) -> None:
    """A one-sample spike in the measured voltage (a sensor fault) is inside the axis."""
    frame = estimates["paper"].to_frame()
    frame.loc[len(frame) // 2, "Measured voltage [V]"] = 4.5
    fig = page_figures(rp.estimate_report(frame).html())[0]
    voltage = trace(fig, "measured voltage")
    lo, hi = next(p for p in fig["panels"] if p["key"] == voltage["panel"])["y_range"]
    assert lo < frame["Measured voltage [V]"].min() and frame["Measured voltage [V]"].max() < hi


def test_week_page_size_budget(week_page: Path) -> None:
    size = week_page.stat().st_size
    assert size < SIZE_BUDGET, f"{size / 1e6:.2f} MB"


def test_short_record_draws_every_sample(estimates) -> None:
    est = estimates["paper"]
    fig = page_figures(rp.estimate_report(est).html())[0]
    tr = trace(fig, "interval (paper)")
    np.testing.assert_array_equal(tr["lower"], est.soc_lower)
    np.testing.assert_array_equal(tr["upper"], est.soc_upper)
    assert len(tr["x"]) == len(est)
    assert "temperature" not in [t["name"] for t in fig["data"]]


def test_temperature_is_drawn_when_present(estimates) -> None:
    frame = estimates["paper"].to_frame()
    frame["Temperature [degC]"] = np.linspace(25.0, 31.0, len(frame))
    fig = page_figures(rp.estimate_report(frame).html())[0]
    np.testing.assert_array_equal(trace(fig, "temperature")["y"], frame["Temperature [degC]"])
    # readings missing for a while are a gap in the panel, not an error or an empty panel
    frame.loc[10:20, "Temperature [degC]"] = np.nan
    fig = page_figures(rp.estimate_report(frame).html())[0]
    drawn = np.asarray(trace(fig, "temperature")["y"], dtype=float)
    assert np.isnan(drawn[10:21]).all() and np.isfinite(np.delete(drawn, range(10, 21))).all()


# -- the header's numbers are the studies' ---------------------------------------------


@pytest.mark.slow
def test_reproduce_page_numbers_equal_the_json(tmp_path: Path) -> None:
    """`reproduce pulse --report`: the page shows the numbers of metrics.json."""
    page = tmp_path / "pulse.html"
    result = CliRunner().invoke(cli.app, ["reproduce", "pulse", "--out", str(tmp_path),
                                          "--report", str(page)])
    assert result.exit_code == 0, (result.output, result.exception)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    html = page.read_text()
    shown = page_metrics(html)
    for key in ("coverage", "soc_rmse_after", "mean_width_after", "soc_within_1pct_s",
                "soc_settled_1pct_s", "voltage_within_3mV_s", "rank"):
        assert key in shown, key
        assert shown[key] == metrics[key], key
    texts = page_metric_texts(html)
    assert texts["coverage"] == f"{100 * metrics['coverage']:.2f} %"
    for label, text in (("cell", "Perez2015"), ("mode", "paper"), ("lambda", "-5"),
                        ("N (radial intervals)", "30")):  # the settings the issue names
        assert f'data-key="{label}">{text}</td>' in html, label
    assert texts["soc_rmse_after"] == f"{100 * metrics['soc_rmse_after']:.2f} %"


@pytest.mark.slow
def test_validation_page_numbers_equal_the_json(tmp_path: Path) -> None:
    out = tmp_path / "validation"
    page = tmp_path / "validation.html"
    result = CliRunner().invoke(cli.app, [
        "validate", "--condition", "pulse", "--condition", "rest2h", "--trials", "1",
        "--hull-samples", "4", "--out", str(out), "--report", str(page)])
    assert result.exit_code == 0, (result.output, result.exception)
    data = json.loads((out / "validation.json").read_text())
    shown = page_metrics(page.read_text())
    assert set(data["conditions"]) == {"pulse", "rest2h"}
    for name, c in data["conditions"].items():
        for mode in ("certified", "paper"):
            key = f"conditions.{name}.summary.{mode}.coverage"
            assert shown[key] == c["summary"][mode]["coverage"], key
    # the pooled coverage per condition is drawn, one bar per condition and mode
    fig = page_figures(page.read_text())[0]
    bars = next(t for t in fig["data"] if t["name"] == "certified")
    np.testing.assert_allclose(
        bars["y"], [100 * data["conditions"][n]["summary"]["certified"]["coverage"]
                    for n in bars["x"]])


def test_estimate_page_scores_with_the_study_function(estimates, truth) -> None:
    est = estimates["paper"]
    expected = convergence_metrics(est.time, truth.soc, est)
    shown = page_metrics(rp.estimate_report(est.to_frame(), truth.to_frame()).html())
    for key in ("coverage", "soc_rmse_after", "mean_width_after", "soc_within_1pct_s"):
        assert shown[key] == expected[key], key


def test_reference_column_in_the_file_is_used(estimates, truth) -> None:
    frame = estimates["paper"].to_frame()
    frame["True paper SOC"] = truth.soc
    html = rp.estimate_report(frame).html()
    assert page_metrics(html)["coverage"] == convergence_metrics(
        truth.time, truth.soc, estimates["paper"])["coverage"]
    assert "no reference" not in html.lower()


# -- flags -----------------------------------------------------------------------------


def test_flag_meanings_come_from_the_flag_enum() -> None:
    import inspect

    source = inspect.getsource(Flag)
    meanings = rp.flag_meanings()
    assert set(meanings) == set(Flag)
    for flag, meaning in meanings.items():
        assert len(meaning) > 30, (flag, meaning)
        # each meaning is the flag's own comment, word for word, in plain text
        assert "``" not in meaning and ":attr:" not in meaning, meaning
        plain = re.sub(r":\w+:`~?([^`]+)`", r"\1", " ".join(source.split())).replace("``", "")
        assert " ".join(meaning.split()[:5]) in plain, flag


def test_flag_markers_carry_their_meaning(estimates) -> None:
    est = estimates["paper"]
    fig = page_figures(rp.estimate_report(est).html())[0]
    for flag, meaning in rp.flag_meanings().items():
        count = int(np.count_nonzero(est.flags & int(flag)))
        names = [t["name"] for t in fig["data"]]
        if count == 0:
            assert flag.name not in names
            continue
        tr = trace(fig, flag.name)
        assert tr["type"] == "markers" and tr["y"] == flag.name
        assert sum(tr["counts"]) == count
        assert tr["meaning"] == meaning


# -- the page ------------------------------------------------------------------------------


def test_page_is_self_contained(estimates) -> None:
    html = rp.estimate_report(estimates["paper"]).html()
    assert "<script src" not in html and "<link" not in html
    assert not re.search(r"https?://", html.split('<script id="uplot-js"')[0])
    # uPlot's own JavaScript and CSS, as the uplot-python package ships them
    from importlib.resources import files

    static = files("uplot") / "static"
    assert (static / "uPlot.iife.js").read_text(encoding="utf-8") in html
    assert (static / "uPlot.min.css").read_text(encoding="utf-8") in html
    assert re.search(r"plots by uPlot \d+\.\d+\.\d+, embedded \(works offline\)", html)


def test_generic_builder_for_a_fit() -> None:
    cap = np.linspace(0.0, 2.3, 50)
    measured = 3.4 - 0.1 * cap
    pulses = {f"pulse {k}": {"Time [s]": np.arange(20.0) + 100 * k,
                             "Measured voltage [V]": np.full(20, 3.3),
                             "Model voltage [V]": np.full(20, 3.3 + 1e-3 * (k + 1))}
              for k in range(2)}
    rep = rp.fit_report({"Capacity [Ah]": cap, "Measured voltage [V]": measured,
                         "Model voltage [V]": measured + 2e-3}, pulses,
                        metrics={"OCV RMS residual [mV]": 2.0}, parameters={"R0 [Ohm]": 0.01})
    html = rep.html()
    ocv, pulse = page_figures(html)
    np.testing.assert_allclose(trace(ocv, "residual")["y"], 2.0)
    residuals = [t for t in pulse["data"] if t["name"] == "residual"]
    np.testing.assert_allclose([r["y"][0] for r in residuals], [1.0, 2.0])
    # one pulse at a time: a menu of the groups, the first shown
    assert [r["group"] for r in residuals] == ["pulse 0", "pulse 1"]
    assert pulse["groups"] == ["pulse 0", "pulse 1"] and pulse["group"] == "pulse 0"
    assert ocv["groups"] is None
    assert "R0 [Ohm]" in html


# -- the command line ------------------------------------------------------------------


def _run_main(monkeypatch, capsys, *args: str):
    monkeypatch.setattr(sys, "argv", ["socbounds", *map(str, args)])
    with pytest.raises(SystemExit) as info:
        cli.main()
    return info.value.code, ANSI.sub("", capsys.readouterr().err)


def test_report_command_writes_a_page(tmp_path: Path, estimates, truth) -> None:
    est_path = tmp_path / "estimate.parquet"
    frame = estimates["paper"].to_frame()
    frame.attrs[rp.SETTINGS_ATTR] = rp.estimate_settings(estimates["paper"], "Perez2015")
    frame.to_parquet(est_path)
    truth_path = tmp_path / "truth.csv"
    truth.to_frame().to_csv(truth_path, index=False)
    out = tmp_path / "page.html"
    result = CliRunner().invoke(cli.app, ["report", str(est_path), "--truth", str(truth_path),
                                          "--out", str(out)])
    assert result.exit_code == 0, (result.output, result.exception)
    html = out.read_text()
    assert "Perez2015" in html and "N (radial intervals)" in html
    assert page_metrics(html)["coverage"] == convergence_metrics(
        truth.time, truth.soc, estimates["paper"])["coverage"]


def test_estimate_command_writes_its_page_and_settings(tmp_path: Path, truth) -> None:
    telemetry = tmp_path / "truth.csv"
    frame = truth.to_frame()
    frame["Measured voltage [V]"] = truth.measure(noise_std=2e-3, seed=0).voltage
    frame.to_csv(telemetry, index=False)
    out, page = tmp_path / "estimate.parquet", tmp_path / "estimate.html"
    result = CliRunner().invoke(cli.app, [
        "estimate", str(telemetry), "--voltage-column", "Measured voltage [V]", "--mode",
        "hull", "--lam", "-4", "--out", str(out), "--report", str(page)])
    assert result.exit_code == 0, (result.output, result.exception)
    settings = pd.read_parquet(out).attrs[rp.SETTINGS_ATTR]
    assert settings["cell"] == "Perez2015" and settings["mode"] == "hull"
    assert settings["lambda"] == -4.0 and settings["N (radial intervals)"] == 30
    for html in (page.read_text(), rp.estimate_report(rp.read_estimate(out)).html()):
        for label, text in (("cell", "Perez2015"), ("mode", "hull"), ("lambda", "-4"),
                            ("N (radial intervals)", "30")):
            assert f'data-key="{label}">{text}</td>' in html, label
        assert "interval (hull)" in html


def test_estimate_command_scores_a_coulomb_counted_reference(tmp_path: Path, truth) -> None:
    """`estimate --counted-from SOC`: the reference counted from the current is drawn,
    written beside the estimate and scored on the page."""
    telemetry = tmp_path / "truth.csv"
    frame = truth.to_frame()
    frame["Measured voltage [V]"] = truth.measure(noise_std=2e-3, seed=0).voltage
    frame.to_csv(telemetry, index=False)
    start = float(truth.cell_soc[0])
    out, page = tmp_path / "estimate.parquet", tmp_path / "estimate.html"
    result = CliRunner().invoke(cli.app, [
        "estimate", str(telemetry), "--voltage-column", "Measured voltage [V]",
        "--counted-from", repr(start), "--out", str(out), "--report", str(page)])
    assert result.exit_code == 0, (result.output, result.exception)
    written = pd.read_parquet(out)
    # the plant's own cell SOC is what counting its current gives
    assert np.max(np.abs(written["Reference cell SOC"] - truth.cell_soc)) < 1e-3
    html = page.read_text()
    assert "coulomb-counted reference" in html
    est = rp.read_estimate(out)
    scored = rp.score(rp.estimate_from_frame(est), written["Reference cell SOC"].to_numpy(),
                      "cell")
    assert page_metrics(html)["coverage"] == scored["coverage"]
    # `socbounds report` finds the file's reference (a cell SOC) without being told
    again = tmp_path / "again.html"
    result = CliRunner().invoke(cli.app, ["report", str(out), "--out", str(again)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert page_metrics(again.read_text())["coverage"] == scored["coverage"]
    bad = CliRunner().invoke(cli.app, ["estimate", str(telemetry), "--counted-from", "1.5",
                                       "--out", str(tmp_path / "x.csv")])
    assert bad.exit_code != 0 and "--counted-from" in str(bad.exception)


def test_estimate_command_draws_the_logged_temperature(tmp_path: Path, truth) -> None:
    frame = truth.to_frame()
    frame["Measured voltage [V]"] = truth.measure(noise_std=2e-3, seed=0).voltage
    frame["Temperature [K]"] = 298.15 + np.linspace(0.0, 5.0, len(frame))
    telemetry = tmp_path / "logged.csv"
    frame.to_csv(telemetry, index=False)
    out, page = tmp_path / "estimate.parquet", tmp_path / "estimate.html"
    result = CliRunner().invoke(cli.app, [
        "estimate", str(telemetry), "--voltage-column", "Measured voltage [V]",
        "--out", str(out), "--report", str(page)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert np.array_equal(pd.read_parquet(out)["Temperature [K]"], frame["Temperature [K]"])
    for html in (page.read_text(), rp.estimate_report(rp.read_estimate(out)).html()):
        assert "Temperature [K]" in html


def test_readme_shows_a_report_and_its_command() -> None:
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    png = root / "docs" / "figures" / "report.png"
    assert "](docs/figures/report.png)" in readme
    assert png.read_bytes().startswith(b"\x89PNG") and png.stat().st_size < 300_000
    section = readme.split("### A report to look at", 1)[1].split("![", 1)[0]
    for command in ("socbounds simulate", "socbounds estimate", "socbounds report",
                    "python examples/report_screenshot.py report.html docs/figures/report.png"):
        assert command in section, command
    assert (root / "examples" / "report_screenshot.py").is_file()


#: an estimate file made wrong in one way: what the page would draw is not what was estimated
DEFECTS = {
    "no-sensitivity": lambda f: f.drop(columns="dSOC/deps"),
    "infinite-bound": lambda f: f.assign(**{"Paper SOC upper": f["Paper SOC upper"].where(
        f.index != 5, np.inf)}),
    "negative-flag": lambda f: f.assign(Flags=f["Flags"].where(f.index != 3, -1)),
    "fractional-flag": lambda f: f.assign(Flags=f["Flags"].astype(float).where(
        f.index != 3, 1.5)),
    "unknown-flag-bit": lambda f: f.assign(Flags=f["Flags"].where(f.index != 3, 2**40)),
    "huge-flag": lambda f: f.assign(Flags=f["Flags"].astype(float).where(f.index != 3, 1e30)),
    "text-temperature": lambda f: f.assign(**{"Temperature [K]": ["warm"] * len(f)}),
}


@pytest.mark.parametrize("case", ["missing", "not-an-estimate", "bad-truth", "unwritable",
                                  "bad-parquet", *DEFECTS])
def test_report_command_errors_are_one_line(case, tmp_path, monkeypatch, capsys,
                                            estimates, truth) -> None:
    good = tmp_path / "estimate.csv"
    estimates["paper"].to_frame().to_csv(good, index=False)
    if case in DEFECTS:
        DEFECTS[case](estimates["paper"].to_frame()).to_csv(tmp_path / "bad.csv", index=False)
    args = {
        "missing": [tmp_path / "nope.csv"],
        "not-an-estimate": [tmp_path / "truth.csv"],
        "bad-truth": [good, "--truth", tmp_path / "other.csv"],
        "unwritable": [good, "--out", tmp_path / "estimate.csv" / "page.html"],
        "bad-parquet": [tmp_path / "broken.parquet"],
    }.get(case, [tmp_path / "bad.csv"])
    truth.to_frame().to_csv(tmp_path / "truth.csv", index=False)
    pd.DataFrame({"a": [1.0]}).to_csv(tmp_path / "other.csv", index=False)
    (tmp_path / "broken.parquet").write_bytes(b"not parquet")
    code, err = _run_main(monkeypatch, capsys, "report", *args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err


@pytest.mark.slow
def test_measured_study_page_numbers_equal_the_json(tmp_path: Path) -> None:
    """The mode comparison on the paper's measured voltage: page numbers = measured.json."""
    from socbounds.studies.measured import run_measured
    from socbounds.studies.reporting import write_study
    from socbounds.studies.shared_data import find_shared_data

    if find_shared_data() is None:
        pytest.skip("the reference data (../shared/data) are absent: skipped")

    study = run_measured()
    paths = write_study(study, "measured", tmp_path)
    data = json.loads(paths["json"].read_text())
    html = rp.study_report(study, "measured").write(tmp_path / "measured.html").read_text()
    shown = page_metrics(html)
    for mode, m in data["modes"].items():
        for key in ("coverage_after_10min", "rmse_after_10min", "mean_width_after",
                    "soc_within_1pct_s"):
            assert shown[f"modes.{mode}.{key}"] == m[key], (mode, key)
    fig = page_figures(html)[0]
    for mode, r in study["results"].items():  # each mode's band is the estimate's
        np.testing.assert_array_equal(trace(fig, f"interval ({mode})")["lower"],
                                      r["estimate"].soc_lower)


def test_ranking_page_shows_each_cycle(cell) -> None:
    from socbounds.signals.profile import Profile
    from socbounds.studies.ranking import RankingResult, rank_cycle

    result = RankingResult(source="test", mode="paper")
    for k, duration in enumerate((600.0, 900.0)):
        result.cycles[f"pulse{k}"] = rank_cycle(cell, Profile.pulse(duration=duration))
    data = json.loads(json.dumps(result.to_json()))
    html = rp.study_report(result).html()
    assert page_metrics(html)["order"] == data["order"]
    bars = {t["name"]: t["y"] for t in page_figures(html)[0]["data"]}
    for name, c in data["cycles"].items():
        assert bars[name] == [c["normalised"][n] for n in ("eps", "q", "gamma", "delta")]


@pytest.mark.slow
def test_reproduce_all_links_one_page_per_study(tmp_path: Path, monkeypatch) -> None:
    from socbounds.studies import reproduce

    monkeypatch.setattr(reproduce, "EXPERIMENTS", ("pulse", "nonesuch"))
    monkeypatch.setattr(reproduce, "run_experiment", _fail_unknown(reproduce.run_experiment))
    index = tmp_path / "pages" / "report.html"
    reproduce.reproduce_all(tmp_path / "out", "paper", report=index)
    html = index.read_text()
    assert 'href="report-pulse.html"' in html and (tmp_path / "pages" / "report-pulse.html"
                                                   ).is_file()
    assert "nonesuch: not run" in html
    assert 'id="uplot-js"' not in html  # a page without plots carries no uPlot


def _fail_unknown(run):
    from socbounds.errors import InputError

    def wrapped(name, **kwargs):
        if name == "nonesuch":
            raise InputError("no such experiment")
        return run(name, **kwargs)

    return wrapped

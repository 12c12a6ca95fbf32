"""Writing a study's results: its JSON, its markdown table and its figure, side by side."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from socbounds.studies.scoring import fmt_minutes


def write_report(
    out_dir: str | Path,
    names: dict[str, str],
    data: object,
    table: str,
    plot: Callable[[Path], object],
) -> dict[str, Path]:
    """Write one result's JSON, markdown table and figure into ``out_dir``.

    Parameters
    ----------
    names : dict
        File name per output: ``"table"``, ``"figure"``, and one more key (such as
        ``"json"`` or ``"metrics"``) for the JSON file.
    data : JSON-able
    table : str
        Markdown.
    plot : callable
        Draws the figure to the path it is given.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {key: out / name for key, name in names.items()}
    json_key = next(k for k in paths if k not in ("table", "figure"))
    paths[json_key].write_text(json.dumps(data, indent=2) + "\n")
    paths["table"].write_text(table)
    plot(paths["figure"])
    return paths


def summarise_study(study: dict[str, Any]) -> dict[str, Any]:
    """The JSON-able part of :func:`run_dfn_mismatch` / :func:`run_measured`."""
    out = {k: v for k, v in study.items() if k not in ("truth", "time", "results")}
    out["modes"] = {mode: r["metrics"] for mode, r in study["results"].items()}
    return out


def write_study(study: dict[str, Any], name: str, out_dir: str | Path) -> dict[str, Path]:
    """Write ``<name>.json`` and ``<name>.png`` (truth or reference against the estimates)."""
    from socbounds.plotting import save_figure
    from socbounds.studies.figures import plot_study

    summary = summarise_study(study)
    return write_report(
        out_dir, {"json": f"{name}.json", "figure": f"{name}.png", "table": f"{name}.md"},
        summary, study_table(summary, name),
        lambda path: save_figure(plot_study(study, STUDY_TITLES.get(name, name)), path),
    )


STUDY_TITLES = {
    "measured": "Measured cell voltage (paper's UDDSx2) against coulomb counting",
    "mismatch": "PyBaMM DFN as the true cell (model mismatch)",
}


def study_table(summary: dict[str, Any], name: str) -> str:
    """Markdown (no heading): per mode, SOC error and how often the reference is inside."""
    lines = []
    if "voltage_dfn_minus_spm_mV" in summary:
        diff = summary["voltage_dfn_minus_spm_mV"]
        lines += [f"The DFN's voltage is {diff['rms']:.1f} mV RMS ({diff['max']:.1f} mV max) "
                  "away from socbounds' SPM plant on the same current (noise-free).", ""]
    lines += ["| mode | SOC first within 1 % | RMS SOC error after 10 min | "
              "reference inside the interval after 10 min | mean width |",
              "|---|---|---|---|---|"]
    for mode, m in summary["modes"].items():
        width = m["mean_width_after"]
        lines.append(
            f"| {mode} | {fmt_minutes(m['soc_within_1pct_s'])} | "
            f"{100 * m['rmse_after_10min']:.2f} % | {100 * m['coverage_after_10min']:.1f} % | "
            f"{'-' if width is None else f'{100 * width:.1f} %'} |"
        )
    return "\n".join(lines) + "\n"

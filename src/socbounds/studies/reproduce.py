"""``socbounds reproduce``: run the named experiments and studies and write their outputs.

``pulse`` and ``udds`` are the paper's experiments (:mod:`socbounds.studies.paper`),
``ranking`` its Fig. 5 (:mod:`socbounds.studies.ranking`); ``measured``,
``mismatch`` and ``panasonic`` go beyond the paper (:mod:`socbounds.studies.measured`,
:mod:`socbounds.studies.mismatch`, :mod:`socbounds.studies.panasonic`). ``all`` runs
everything that can run here and says in ``summary.md`` what could not.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from socbounds.errors import SocboundsError
from socbounds.studies.paper import (
    Experiment,
    metrics_table,
    run_experiment,
    write_experiment,
)
from socbounds.studies.reporting import STUDY_TITLES, write_study

#: what ``reproduce`` can run, in the order ``all`` runs them
EXPERIMENTS = ("pulse", "udds", "ranking", "measured", "mismatch", "panasonic")
#: tables of the studies appended to ``summary.md``, under these headings
_SUMMARY_PARTS = (
    ("ranking/ranking.md", "Sensitivity ranking (Fig. 5)"),
    ("measured/measured.md", STUDY_TITLES["measured"]),
    ("mismatch/mismatch.md", STUDY_TITLES["mismatch"]),
    ("panasonic/panasonic.md", "A real cell: Panasonic 18650PF"),
)


def reproduce_one(
    name: str, mode: str, target: Path, done: list[Experiment], *, report: Path | None = None
) -> dict[str, Path]:
    """Run one experiment or study and write its outputs into ``target``.

    The paper's experiments are appended to ``done`` (for the summary table). With
    ``report``, the study's HTML page is written there too (:mod:`socbounds.studies.report`).
    """
    study: object
    if name == "ranking":
        from socbounds.studies.ranking import run_ranking, write_ranking

        study = run_ranking(mode=mode)
        paths = write_ranking(study, target)
    elif name == "measured":
        from socbounds.studies.measured import run_measured

        study = run_measured()
        paths = write_study(study, "measured", target)
    elif name == "panasonic":
        from socbounds.studies.panasonic import run_panasonic, write_panasonic

        study = run_panasonic()
        paths = write_panasonic(study, target)
    elif name == "mismatch":
        from socbounds.studies.mismatch import run_dfn_mismatch

        try:
            study = run_dfn_mismatch()
        except SocboundsError:
            raise
        except Exception as exc:  # a third-party solver failure, reported in one line
            raise SocboundsError(f"PyBaMM's DFN failed: {str(exc).splitlines()[0]}") from None
        paths = write_study(study, "mismatch", target)
    else:
        study = run_experiment(name, mode=mode)
        done.append(study)
        paths = write_experiment(study, target)
    if report is not None:
        from socbounds.studies.report import panasonic_report, study_report

        page = (panasonic_report(study) if name == "panasonic" and isinstance(study, dict)
                else study_report(study, name))
        paths["report"] = page.write(report)
    return paths


def reproduce_all(
    out: Path,
    mode: str,
    on_done: Callable[[str, dict[str, Path] | None, str | None], None] = lambda *_: None,
    *,
    report: Path | None = None,
) -> tuple[list[Experiment], Path]:
    """Every experiment and study into ``out/<name>/``, ``out/paper.md`` and ``out/summary.md``.

    ``paper.md`` is the paper's table (:func:`metrics_table` of the experiments run);
    ``summary.md`` puts it and every study's table under one heading each.

    A study that cannot run here (missing reference data or PyBaMM) is listed under
    "Not run" with the reason; ``on_done(name, paths, reason)`` reports each. With
    ``report``, each study's page is written beside it as ``<stem>-<name>.html`` and
    ``report`` itself links to them.
    """
    done: list[Experiment] = []
    notes = []
    pages: dict[str, Path] = {}
    for name in EXPERIMENTS:
        page = None if report is None else report.with_name(f"{report.stem}-{name}.html")
        try:
            paths = reproduce_one(name, mode, out / name, done, report=page)
        except SocboundsError as exc:
            notes.append(f"- {name}: not run ({exc})")
            on_done(name, None, str(exc))
            continue
        if page is not None:
            pages[name] = page
        on_done(name, paths, None)
    if report is not None:
        from socbounds.studies.report import index_report

        index_report("Reproduction of Perez & Moura (2015)", pages, notes).write(report)
    text = ("# socbounds: reproduction of Perez & Moura (2015)\n\n"
            "## The paper's experiments\n\n" + metrics_table(done))
    for part, title in _SUMMARY_PARTS:
        if (out / part).is_file():
            text += f"\n## {title}\n\n" + (out / part).read_text()
    if notes:
        text += "\n## Not run\n\n" + "\n".join(notes) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "paper.md").write_text(metrics_table(done))
    summary = out / "summary.md"
    summary.write_text(text)
    return done, summary

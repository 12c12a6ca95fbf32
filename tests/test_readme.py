"""The README: its Python example runs as written, and its numbers are what the commands write.

Every table of figures in the README is a generated block between
``<!-- begin: NAME -->`` and ``<!-- end: NAME -->``: the exact content of the file that
the command named above it writes (fixed seeds). The cheap blocks are regenerated here
with the same functions and compared as strings (the formatting does the rounding).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_readme_python_example_runs(capsys) -> None:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python example"
    namespace: dict = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    est = namespace["est"]
    assert est.soc_lower[-1] <= est.soc[-1] <= est.soc_upper[-1]
    assert namespace["cert"].mode == "certified"


def test_readme_first_screen_has_the_two_commands() -> None:
    first_screen = "\n".join(README.read_text().splitlines()[:30])
    commands = re.findall(r"```bash\n(.*?)\n```", first_screen, flags=re.S)
    assert len(commands) == 2
    assert "socbounds reproduce all" in commands[0]
    assert "python -m pytest" in commands[1]
    ci = (README.parent / ".ci" / "run").read_text()
    assert 'pip install --quiet -e ".[test]"' in ci and "python -m pytest\n" in ci


# -- numbers that stay true: generated blocks ---------------------------------------------

BLOCK = re.compile(
    r"<!-- begin: (?P<name>[\w-]+) -->\n(?P<body>.*?)\n<!-- end: (?P=name) -->", flags=re.S
)

#: every generated block of the README: the command that writes it and the file it writes
#: (both named in the README right above the block); the block is that file's content
BLOCKS = {
    "reproduce-table": ("socbounds reproduce all --out results", "results/paper.md"),
    "ranking-table": ("socbounds reproduce all --out results", "results/ranking/ranking.md"),
    "validation-table": ("socbounds validate --out validation", "validation/validation.md"),
    "measured-table": ("socbounds reproduce all --out results", "results/measured/measured.md"),
    "mismatch-table": ("socbounds reproduce all --out results", "results/mismatch/mismatch.md"),
    "panasonic-table": ("socbounds reproduce all --out results",
                        "results/panasonic/panasonic.md"),
    "bench-table": ("socbounds bench --json bench.json --table bench.md", "bench.md"),
}
#: blocks too expensive to regenerate in the tests (Monte Carlo study, a DFN solve, timing):
#: checked for presence, command and form only
EXPENSIVE = {"validation-table", "mismatch-table", "bench-table", "panasonic-table"}


def readme_blocks() -> dict[str, str]:
    text = README.read_text()
    found = [(m["name"], m["body"]) for m in BLOCK.finditer(text)]
    names = [name for name, _ in found]
    assert len(names) == len(set(names)), f"a block appears twice: {names}"
    return dict(found)


def needs_reference_data() -> None:
    from socbounds.studies.shared_data import find_shared_data

    if find_shared_data() is None:
        pytest.skip("the README's paper tables were written with the reference data "
                    "(../shared/data: the paper's currents), which is absent here")


def test_readme_blocks_are_the_registered_ones() -> None:
    text = README.read_text()
    blocks = readme_blocks()
    assert set(blocks) == set(BLOCKS)
    assert text.count("<!-- begin:") == text.count("<!-- end:") == len(BLOCKS)
    for name, body in blocks.items():
        assert "PLACEHOLDER" not in body and body.strip(), name
        assert body.endswith("\n") and "<!--" not in body, name


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_each_block_names_the_command_that_writes_it(name: str) -> None:
    text = README.read_text()
    command, path = BLOCKS[name]
    before = text[: text.index(f"<!-- begin: {name} -->")]
    paragraph = before.rstrip().rsplit("\n\n", 1)[-1]
    assert f"`{command}`" in paragraph, (name, paragraph)
    assert f"`{path}`" in paragraph, (name, paragraph)


def test_reproduce_table_is_what_reproduce_writes() -> None:
    from socbounds.studies.paper import metrics_table, run_experiment

    needs_reference_data()
    table = metrics_table([run_experiment("pulse"), run_experiment("udds")])
    assert readme_blocks()["reproduce-table"] == table


def test_ranking_table_is_what_reproduce_writes() -> None:
    from socbounds.studies.ranking import ranking_table, run_ranking

    needs_reference_data()
    assert readme_blocks()["ranking-table"] == ranking_table(run_ranking())


@pytest.mark.slow
def test_measured_table_is_what_reproduce_writes() -> None:
    from socbounds.studies.measured import run_measured
    from socbounds.studies.reporting import study_table, summarise_study

    needs_reference_data()
    table = study_table(summarise_study(run_measured()), "measured")
    assert readme_blocks()["measured-table"] == table


def test_expensive_blocks_have_their_generated_form() -> None:
    blocks = readme_blocks()
    assert EXPENSIVE <= set(blocks)
    validation = blocks["validation-table"]
    assert validation.startswith("## Coverage study\n\nSeed 0, scored after 600 s")
    assert "| condition | trials | certified coverage | worst trial |" in validation
    mismatch = blocks["mismatch-table"]
    assert mismatch.startswith("The DFN's voltage is ")
    assert "| certified |" in mismatch
    real = blocks["panasonic-table"]
    assert real.startswith("## A real cell: Panasonic 18650PF (25 degC)\n\nData: Kollmeyer")
    assert "| cycle | RMSE | max error | coverage | mean width |" in real
    for cycle in ("Cycle_1", "Cycle_2", "Cycle_3", "Cycle_4", "US06", "HWFTa"):
        assert f"| {cycle} |" in real, cycle
    speed = blocks["bench-table"]
    assert speed.startswith("Measured by `socbounds bench` on "), "the full benchmark"
    assert " cores (" in speed.splitlines()[0] and "PyBaMM " in speed.splitlines()[0]
    assert "Baseline: pybamm.lithium_ion.SPM(" in speed and "t_interp=t" in speed
    for figure in ("plant", "batch estimate, paper", "batch estimate, hull",
                   "certified batch estimate", "streaming update", "fleet",
                   "`import socbounds`"):
        assert f"| {figure}" in speed, figure


def test_no_hand_typed_figures_outside_the_blocks() -> None:
    text = BLOCK.sub("", README.read_text())
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    for pattern in (r"\d\s?(ms|us|µs)\b", r"\d+(\.\d+)?x\b", r"\d+(\.\d+)?\s?%\s+(of|RMS)",
                    r"\d\s?mV\s+(RMS|max)", r"\d\.\d+\s?min\b"):
        assert not re.search(pattern, text), (pattern, re.search(pattern, text))


def test_readme_links_resolve() -> None:
    """Every relative link of the README opens (named documents: tests/test_repository.py)."""
    text = README.read_text()
    for link in re.findall(r"\]\(([^)#]+)\)", text):
        if not link.startswith(("http://", "https://")):
            assert (README.parent / link).exists(), link

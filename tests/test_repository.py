"""The repository stands on its own and its layers point one way.

* Every document a file names (``*.md``) is in the repository: a maintainer can open it.
* The core (cell model, plant, LTI, estimator) and the signals never import the
  studies, the reports or the command line; there is no import cycle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "socbounds"
SCANNED = [*sorted((ROOT / "src").rglob("*.py")), *sorted((ROOT / "tests").rglob("*.py")),
           *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "examples").rglob("*.py")),
           ROOT / "README.md"]
#: markdown documents named in text, with or without a folder
DOCUMENT = re.compile(r"[\w./-]*\b[\w-]+\.md\b")
#: reference folders beside the checkout that hold documents, not data
OUTSIDE = ("shared/" + "spec", "shared/" + "paper", "steering " + "repo")


def _named_documents(text: str) -> set[str]:
    return {m.group(0).lstrip("./") for m in DOCUMENT.finditer(text)}


def _written_by_the_package() -> set[str]:
    """File names of the markdown tables the package writes (results, not documents)."""
    names = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                names |= {Path(n).name for n in _named_documents(node.value)}
    return names


OUTPUTS = _written_by_the_package()


def _exists(name: str, where: Path) -> bool:
    return (ROOT / name).is_file() or (where.parent / name).is_file() or Path(name).name in OUTPUTS


#: a markdown file a command is told to write (``--table bench.md``) is an output too
WRITTEN = re.compile(r"--[\w-]+[\"']?[,=]?\s+(?:str\(\w+ / )?[\"']?([\w./-]+\.md)\b")


@pytest.mark.parametrize("path", SCANNED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_named_document_is_in_the_repository(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    written = {Path(m.group(1)).name for m in WRITTEN.finditer(text)}
    missing = sorted(n for n in _named_documents(text)
                     if not _exists(n, path) and Path(n).name not in written)
    assert not missing, f"{path.relative_to(ROOT)} names documents not in the repository: {missing}"
    outside = [s for s in OUTSIDE if s in text]
    assert not outside, f"{path.relative_to(ROOT)} points outside the repository: {outside}"


def test_the_document_check_can_fail(tmp_path: Path) -> None:
    absent = "spec/" + "MODEL" + ".md"
    text = f"see ``{absent}`` and docs/model.md"
    assert _named_documents(text) == {absent, "docs/model.md"}
    assert not _exists(absent, tmp_path / "x.py")
    assert _exists("docs/model.md", tmp_path / "x.py")


# -- layers --------------------------------------------------------------------------

#: what each layer may import (besides itself and the shared leaves)
LEAVES = {"errors", "defaults", "checks", "jit", "threads"}
LAYERS = {
    "cell": set(),
    "lti": set(),
    "signals": set(),
    "plant": {"cell", "lti", "signals", "plotting"},
    "plotting": set(),
    "estimation": {"cell", "lti", "signals", "plotting"},
    "drivecycles": {"cell", "signals"},
    "interop": {"cell", "signals", "plant", "estimation", "lti"},
    "studies": {"cell", "lti", "signals", "plant", "plotting", "estimation", "drivecycles",
                "interop", "studies"},
    "cli": {"cell", "lti", "signals", "plant", "plotting", "estimation", "drivecycles",
            "interop", "studies"},
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_nodes(tree: ast.Module, top_level: bool) -> list[ast.AST]:
    """Import statements that run (not under ``if TYPE_CHECKING``); optionally only those
    at module level (the ones that can make an import cycle)."""
    out: list[ast.AST] = []

    def walk(node: ast.AST, nested: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                out.append(child)
            is_def = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if not (top_level and is_def):
                walk(child, nested or is_def)

    walk(tree, False)
    return out


def _imports(path: Path, top_level: bool = False) -> set[str]:
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8")), top_level):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
    return {name for name in found if name.startswith("socbounds.")}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


#: the only edges against the layers: ``CellParameters.from_pybamm`` / ``from_bpx`` are the
#: constructors users look for on the cell; each is a one-line hand-off to its adapter,
#: imported inside the method (never at module level: checked below)
DEFERRED_ADAPTERS = {
    "socbounds.cell.parameters": {"socbounds.interop.pybamm", "socbounds.interop.bpx"},
}


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) in LAYERS))
def test_layers_point_one_way(module: str) -> None:
    own = _layer(module)
    allowed = LAYERS[own] | LEAVES | {own}
    adapters = DEFERRED_ADAPTERS.get(module, set())
    wrong = sorted(name for name in _imports(MODULES[module])
                   if _layer(name) not in allowed and name in MODULES
                   and not any(name == a or name.startswith(a + ".") for a in adapters))
    assert not wrong, f"{module} ({own}) imports {wrong}, outside {sorted(allowed)}"
    at_top = {name for name in _imports(MODULES[module], top_level=True)
              if any(name == a or name.startswith(a + ".") for a in adapters)}
    assert not at_top, f"{module} imports its adapters {sorted(at_top)} at module level"


def test_no_import_cycle() -> None:
    graph = {m: {n for n in _imports(p, top_level=True) if n in MODULES and n != m}
             for m, p in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = [*trail[trail.index(nxt):], nxt] if nxt in trail else [node, nxt]
                raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            if nxt not in state:
                visit(nxt, [*trail, nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])

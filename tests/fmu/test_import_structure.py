"""The importer's structure: a plain factory (no ``__new__``), modules without import cycles.

Truths: the import graph of ``fmu/importer/*.py`` read from the source with ``ast`` (every
``import`` statement, also those inside functions), and the classes' own constructors.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import fmu
from fmu.importer.archive import open_archive
from fmu.importer.base import FMUBlockBase
from fmu.importer.cs import CoSimulationFMUBlock
from fmu.importer.me import ModelExchangeFMUBlock

from _import_models import fmus  # noqa: F401  (session fixture)

IMPORTER = Path(fmu.__file__).parent / "importer"


def _graph() -> dict[str, set[str]]:
    mods = {p.stem for p in IMPORTER.glob("*.py")}
    graph: dict[str, set[str]] = {}
    for p in IMPORTER.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 1 and node.module in mods:
                    deps.add(node.module)
                elif node.module and node.module.startswith("fmu.importer."):
                    deps.add(node.module.split(".")[2])
        graph[p.stem] = deps
    return graph


def test_importer_modules_have_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in graph.get(m, ()):
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path + [m, d]))
            if d not in state:
                visit(d, path + [m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])
    assert "cs" not in graph["base"] and "me" not in graph["base"]


def test_fmublock_is_the_factory_and_no_class_overrides_new(fmus):
    assert fmu.FMUBlock is fmu.load_fmu
    for cls in (FMUBlockBase, CoSimulationFMUBlock, ModelExchangeFMUBlock):
        assert "__new__" not in vars(cls)
    cs = fmu.FMUBlock(fmus["arm2"], name="arm")
    me = fmu.load_fmu(fmus["bb"], name="ball")
    assert type(cs) is CoSimulationFMUBlock and type(me) is ModelExchangeFMUBlock
    assert isinstance(cs, FMUBlockBase) and isinstance(me, FMUBlockBase)
    assert "_preopened" not in vars(cs)


def test_classes_are_built_directly_from_a_path_or_an_opened_archive(fmus):
    archive = open_archive(fmus["arm3"])
    a = CoSimulationFMUBlock(archive, name="a")
    assert a.archive is archive and a.step == 0.01
    b = ModelExchangeFMUBlock(fmus["bb"], name="b")
    assert b.nx == 2
    with pytest.raises(fmu.FMUImportError, match="kind='me'"):
        CoSimulationFMUBlock(fmus["bb"], name="c")

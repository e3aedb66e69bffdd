"""Layer seams: one Lie derivative, import without CasADi as documented, CC with a launcher, private names, the
import graph (no cycles, one direction)."""

import ast
import os
import pathlib
import stat
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import blocks
from blocks import library as L


def decay(a=2.0, x0=1.5):
    """dx/dt = -a x, so x(t) = x0 e^(-a t) and, for V = x^2, dV/dt = -2 a x^2."""
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=x0, name="i"))
    b.add(L.Gain(-a, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    return b.build()


def test_one_lie_derivative_against_the_analytic_one():
    from blocks.symbolic import lyapunov
    assert blocks.lie_derivative is lyapunov.lie_derivative
    assert not hasattr(blocks.symbolic.fusion, "lie_derivative")
    d = decay()
    lie = blocks.lie_derivative(d, lambda fs: fs.state("i") ** 2)
    res = blocks.simulate(d, 1.0, solver="rk45", rtol=1e-11, atol=1e-13, record_dt=0.1, record_states=True)
    V, Vdot = lie.along(res)
    x = 1.5 * np.exp(-2.0 * res.t)
    np.testing.assert_allclose(V, x**2, rtol=1e-8)
    np.testing.assert_allclose(Vdot, -4.0 * x**2, rtol=1e-8)
    with pytest.raises(blocks.errors.SimulationError, match="record_states=True"):
        lie.along(blocks.simulate(d, 0.1))


BLOCK_CASADI = textwrap.dedent("""
    import sys
    class NoCasadi:
        def find_spec(self, name, path=None, target=None):
            if name == "casadi" or name.startswith("casadi."):
                raise ModuleNotFoundError("No module named 'casadi'", name="casadi")
    sys.meta_path.insert(0, NoCasadi())
""")


def test_without_casadi_the_interpreted_engine_works_and_the_symbolic_parts_say_why_not():
    script = BLOCK_CASADI + textwrap.dedent("""
        import numpy as np, blocks
        from blocks import library as L
        b = blocks.DiagramBuilder()
        b.add(L.Integrator(x0=1.0, name="i")); b.add(L.Gain(-1.0, name="k"))
        b.connect("i.y", "k.u"); b.connect("k.y", "i.u")
        d = b.build()
        res = blocks.simulate(d, 1.0, solver="rk45", rtol=1e-10, atol=1e-12)
        assert abs(res["i.y"][-1] - np.exp(-1.0)) < 1e-8
        for what, call in [("fuse", lambda: blocks.fuse(d)), ("linearize", lambda: blocks.linearize(d)),
                           ("fused", lambda: blocks.simulate(d, 1.0, fused=True)),
                           ("batch", lambda: blocks.batch_simulate(d, [{}], 1.0)),
                           ("lie_derivative", lambda: blocks.lie_derivative(d, lambda fs: fs.state("i") ** 2)),
                           ("blocks.symbolic", lambda: __import__("blocks.symbolic")),
                           ("blocks.compiled", lambda: __import__("blocks.compiled"))]:
            try:
                call()
            except ImportError as e:
                assert "needs CasADi, which is not installed: pip install" in str(e), str(e)
                assert "works without it" in str(e)
            else:
                raise AssertionError(what + " ran without CasADi")
        assert "casadi" not in sys.modules
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


def fake_launcher(tmp_path):
    """A compiler launcher (as ccache) that records its call, then runs the compiler it is given."""
    log = tmp_path / "launcher.log"
    script = tmp_path / "launch"
    script.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec "$@"\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script, log


def test_cc_with_a_launcher_runs_the_fused_path(tmp_path, monkeypatch):
    script, log = fake_launcher(tmp_path)
    monkeypatch.setenv("CC", f"{script} cc")
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path / "cache"))     # a cold cache: it must compile
    res = blocks.simulate(decay(), 0.5, dt=1e-3, fused=True)
    assert res.stats["cached"] is False
    np.testing.assert_allclose(res["i.y"][-1], 1.5 * np.exp(-1.0), rtol=1e-10)
    assert log.read_text().startswith("cc ") and "-shared" in log.read_text()


def test_no_private_names_cross_a_package_boundary():
    """blocks, fmu and bfnn_blocks use each other through public names only (private = a leading '_')."""
    import ast
    import pathlib
    root = pathlib.Path(blocks.__file__).resolve().parent.parent
    found = []
    for pkg in ("blocks", "fmu", "bfnn_blocks"):
        for f in sorted((root / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.ImportFrom) and not node.level:
                    parts = node.module.split(".")
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.Import):
                    parts, names = None, [a.name for a in node.names]
                else:
                    continue
                paths = [parts + [n] for n in names] if parts else [n.split(".") for n in names]
                for path in paths:
                    if path[0] in ("blocks", "fmu", "bfnn_blocks") and path[0] != pkg and any(
                            p.startswith("_") and not p.startswith("__") for p in path):
                        found.append(f"{f.relative_to(root)}:{node.lineno}: {'.'.join(path)}")
    assert not found, found


# -- the import graph of the three packages, read from the source with ast -----------------------------------
PACKAGES = ("blocks", "fmu", "bfnn_blocks")


def _imports(body):
    """Every import a module names: at module level and inside functions, classes, with/try/if blocks,
    those under ``if TYPE_CHECKING:`` included (an import for annotations only is a seam all the same:
    the two modules know each other)."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            yield from _imports(node.body)
            yield from _imports(node.orelse)
        elif isinstance(node, ast.Try):
            for part in (node.body, *(h.body for h in node.handlers), node.orelse, node.finalbody):
                yield from _imports(part)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.With, ast.For, ast.While)):
            yield from _imports(node.body)
            yield from _imports(getattr(node, "orelse", []))


def import_graph(root):
    """``{module: set of modules of the packages it imports}``; an import names the most specific module
    it loads (``from blocks.symbolic import fusion`` -> ``blocks.symbolic.fusion``)."""
    mods = {}
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            mods[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)

    def module_of(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for m, (f, is_pkg) in mods.items():
        here = m.split(".") if is_pkg else m.split(".")[:-1]
        deps = set()
        for node in _imports(ast.parse(f.read_text()).body):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = ".".join(here[:len(here) - node.level + 1] + [node.module or ""]).strip(".") \
                    if node.level else node.module
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            deps |= {t for t in map(module_of, targets) if t and t != m}
        graph[m] = deps
    return graph


def cycles(graph):
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on.discard(comp[-1])
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_lazy_circle_and_a_type_only_one(tmp_path):
    """Truth: a small package written here (a lazy import inside a function closes a circle, and so does
    one under TYPE_CHECKING)."""
    pkg = tmp_path / "blocks"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import g\n")
    (pkg / "b.py").write_text("def g():\n    from . import a\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .d import y\n")
    (pkg / "d.py").write_text("from blocks.c import x\nimport numpy\n")
    (pkg / "e.py").write_text("from blocks.d import y\n")
    graph = import_graph(tmp_path)
    assert graph["blocks.a"] == {"blocks.b"} and graph["blocks.b"] == {"blocks.a"}
    assert graph["blocks.c"] == {"blocks.d"} and graph["blocks.d"] == {"blocks.c"}
    assert graph["blocks.e"] == {"blocks.d"}
    assert sorted(cycles(graph)) == [["blocks.a", "blocks.b"], ["blocks.c", "blocks.d"]]


def test_no_import_cycles_and_imports_point_one_way():
    """No circle of modules in blocks, fmu, bfnn_blocks (a lazy import inside a function and one for type
    annotations only count: each is a circle of files all the same), and bfnn_blocks -> fmu -> blocks: blocks imports neither, fmu not
    bfnn_blocks."""
    root = pathlib.Path(blocks.__file__).resolve().parent.parent
    graph = import_graph(root)
    assert {"blocks.simulator", "fmu.importer.base", "bfnn_blocks.scenario.paper_run"} <= set(graph)
    assert cycles(graph) == []
    upward = sorted(f"{m} -> {d}" for m, deps in graph.items() for d in deps
                    if PACKAGES.index(d.split(".")[0]) > PACKAGES.index(m.split(".")[0]))
    assert not upward, upward
    # and at run time: importing blocks with its library, symbolic and compiled paths loads neither
    script = ("import sys, blocks, blocks.library, blocks.symbolic, blocks.compiled, blocks.sweeps; "
              "print(sorted(m for m in sys.modules if m.split('.')[0] in ('fmu', 'bfnn_blocks')))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr[-2000:]


def test_fmu_errors_live_in_fmu_and_every_module_is_a_plain_module():
    """FMUError belongs to fmu (blocks knows nothing of FMUs); no module swaps its own class to become
    callable (blocks.sweep is a function, blocks.sweeps a package)."""
    import importlib
    import inspect
    import pkgutil
    import types

    import fmu
    assert not hasattr(blocks.errors, "FMUError") and fmu.FMUError.__module__ == "fmu.errors"
    assert issubclass(fmu.FMUError, blocks.errors.BlocksError)
    assert inspect.isfunction(blocks.sweep) and not callable(blocks.sweeps)
    names = list(PACKAGES)
    for p in PACKAGES:
        names += [i.name for i in pkgutil.walk_packages(importlib.import_module(p).__path__, prefix=p + ".")]
    odd = [n for n in names if type(importlib.import_module(n)) is not types.ModuleType]
    assert not odd, odd

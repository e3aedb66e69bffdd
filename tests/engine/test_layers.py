"""Layer seams: one Lie derivative, import without CasADi as documented, CC with a launcher."""

import os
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
                           ("batch", lambda: blocks.batch_simulate(d, [{}], 1.0))]:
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

"""Large generated C is compiled as translation units in parallel (blocks.compiled.translation_units): the library so
built computes the same function, bit for bit, as the source compiled whole, and as CasADi itself."""

from __future__ import annotations

import re

import casadi as ca
import numpy as np
import pytest

import blocks.compiled.compile as C
from blocks.compiled.translation_units import split_units

_COMPILE_UNITS = C._compile_units


def _function() -> ca.Function:
    """An MX function calling 12 SX functions: CasADi writes each as a casadi_fN of its own."""
    x = ca.SX.sym("x", 3)
    parts = [ca.Function(f"g{k}", [x], [ca.sin((k + 1) * x) + k * x ** 2 + ca.exp(-x[0] * k)]) for k in range(12)]
    X = ca.MX.sym("x", 3)
    return ca.Function("f", [X], [sum(p(X) for p in parts)])


def _compiled(monkeypatch, tmp_path, units: int):
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path / f"cache{units}"))
    monkeypatch.setattr(C, "_unit_count", lambda n_bytes: units)
    calls = []
    monkeypatch.setattr(C, "_compile_units", lambda *a: calls.append(len(a[3])) or _COMPILE_UNITS(*a))
    fn, info = C.compile_function(_function(), flags=("-O1",) + C.NEUTRAL_FLAGS)
    assert not info["cached"]
    return fn, calls


def test_split_library_equals_the_whole_one_and_casadi(monkeypatch, tmp_path):
    whole, calls_whole = _compiled(monkeypatch, tmp_path, 1)
    split, calls_split = _compiled(monkeypatch, tmp_path, 3)
    assert calls_whole == [] and calls_split == [3]  # the split path was taken, with three units
    rng = np.random.default_rng(1)
    f = _function()
    for _ in range(20):
        x = rng.normal(size=3)
        a, b, ref = (np.asarray(g(x)).ravel() for g in (whole, split, f))
        assert np.array_equal(a, b)
        np.testing.assert_allclose(a, ref, rtol=1e-14, atol=1e-14)


def test_units_share_the_functions_and_only_the_first_exports():
    src = C.generate_c(_function())
    units = split_units(src, 2)
    assert units is not None and len(units) == 2
    definition = re.compile(r'visibility\("hidden"\)\)\) int (casadi_f\d+)\([^;{]*\{')
    names = [set(definition.findall(u)) for u in units]
    assert names[0] and names[1] and not names[0] & names[1]  # each function in one unit
    assert names[0] | names[1] == set(re.findall(r"static int (casadi_f\d+)\(", src))
    assert sum(u.count("CASADI_SYMBOL_EXPORT int f(") for u in units) == 1
    assert "CASADI_SYMBOL_EXPORT int f(" in units[0]


@pytest.mark.parametrize("source", ["int main(void) { return 0; }\n", "static int casadi_f0(void) { {\n"])
def test_sources_without_casadis_layout_are_compiled_whole(source):
    assert split_units(source, 2) is None

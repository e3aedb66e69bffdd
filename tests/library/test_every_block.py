"""Every class exported by ``blocks.library`` on the symbolic paths: interpreted and fused runs agree, ``linearize``
runs and agrees with finite differences of the interpreted outputs, and an exported FMU (FMPy) equals the native run.

One instance of each class comes from ``_pickle_cases.CASES`` (the test there fails for a class without one); each
is driven by sines as in ``case_diagram``. A block that cannot be symbolic refuses the fused path with a typed error.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L
from blocks.errors import SymbolicUnsupportedError

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _pickle_cases import BIAS, CASES, ROUNDED, SAMPLED  # noqa: E402

T_FINAL, DT = 0.3, 1e-2


def test_every_exported_class_has_a_case():
    classes = {n for n in L.__all__ if isinstance(getattr(L, n), type)}
    assert classes <= set(CASES), sorted(classes - set(CASES))
    assert len(classes) >= 100


def _all_blocks(without_switch_times=False):
    """Every case in one flat diagram: block ``b_<name>``, its inputs driven by sines; its outputs exported.

    ``without_switch_times`` leaves out the blocks with known switch times (a source's edges, a delay's
    start), which an exported FMU's doStep does not land on yet."""
    b = blocks.DiagramBuilder("every")
    outputs = []
    for name in sorted(CASES):
        if without_switch_times and CASES[name]().switch_times is not None:
            continue
        blk = CASES[name]()
        blk.name = f"b_{name}"
        b.add(blk)
        for k, (port, spec) in enumerate(blk.input_ports.items()):
            src = f"s_{name}_{k}"
            b.add(L.Sine(0.8, 10.0 + 3.0 * k, -0.4 + 0.1 * k, BIAS.get(name, 0.05), shape=spec.shape or None, name=src))
            if name in ROUNDED:
                b.add(L.Rounding("round", name=f"r_{name}_{k}"))
                b.connect(f"{src}.y", f"r_{name}_{k}.u")
                src = f"r_{name}_{k}"
            if name in SAMPLED:
                b.add(L.ZeroOrderHold(0.05, name=f"h_{name}_{k}"))
                b.connect(f"{src}.y", f"h_{name}_{k}.u")
                src = f"h_{name}_{k}"
            b.connect(f"{src}.y", f"{blk.name}.{port}")
        for port in blk.output_ports:
            outputs.append(b.export_output(f"{blk.name}.{port}", name=f"{name}_{port}"))
    return b.build(), outputs


@pytest.fixture(scope="module")
def every():
    d, outputs = _all_blocks()
    assert all(c.symbolic for c in d.children.values())
    native = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, record=outputs, record_dt=DT)
    return d, outputs, native


def test_interpreted_and_fused_runs_of_every_block_agree(every):
    d, outputs, native = every
    fused = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, record=outputs, record_dt=DT, fused=True)
    for name in outputs:
        np.testing.assert_allclose(fused[name], native[name], rtol=0, atol=1e-10, err_msg=name)


def test_the_fmu_of_every_block_equals_the_native_run(tmp_path):
    from fmpy import simulate_fmu
    d, outputs = _all_blocks(without_switch_times=True)
    assert len(outputs) >= 90
    native = blocks.simulate(d, T_FINAL, solver="rk4", dt=DT, record=outputs, record_dt=DT)
    path = fmu.export_fmu(d, tmp_path / "every.fmu", step=DT, default_experiment=(0.0, T_FINAL, DT))
    res = simulate_fmu(str(path), stop_time=T_FINAL, output_interval=DT)
    assert len(res) == len(native.t)
    for name in outputs:
        want = np.asarray(native[name]).reshape(len(native.t), -1)
        cols = sorted((c for c in res.dtype.names if c == name or c.startswith(name + "[")),
                      key=lambda c: [int(i) for i in c[len(name):].strip("[]").split(",") if i])
        got = np.stack([res[c] for c in cols], axis=1)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10, err_msg=name)


@pytest.mark.filterwarnings("ignore::blocks.errors.NotEquilibriumWarning")
@pytest.mark.parametrize("name", sorted(CASES))
def test_linearize_runs_on_every_block(name):
    """``linearize`` of the block with its inputs exported at u = 0.31, 0.48, ...: finite matrices of the block's sizes, and for a
    block without state a D equal to central differences of its output function."""
    blk = CASES[name]()
    blk.name = "b"
    b = blocks.DiagramBuilder()
    b.add(blk)
    for port in blk.input_ports:
        if name in SAMPLED:            # an inherited discrete rate: through a hold
            b.add(L.ZeroOrderHold(0.05, name=f"h_{port}"))
            b.connect(f"h_{port}.y", f"b.{port}")
            b.export_input(f"h_{port}.u", port)
        else:
            b.export_input(f"b.{port}", port)
    outs = [b.export_output(f"b.{p}", p) for p in blk.output_ports]
    if not outs:
        assert isinstance(blk, L.Terminator)
        return
    d = b.build()
    blk = d.children["b"]
    # distinct values per input, none at a switching point of the cases (a comparison of two equal inputs)
    u0 = {p: np.full(s.shape, 0.31 + 0.17 * k + BIAS.get(name, 0.0)) for k, (p, s) in enumerate(blk.input_ports.items())}
    sys_ = blocks.linearize(d, u0=u0)
    D = np.asarray(sys_.D)
    for m in (sys_.A, sys_.B, sys_.C, D):
        assert np.all(np.isfinite(np.asarray(m)))
    n_u = sum(int(np.prod(s.shape)) for s in blk.input_ports.values())
    n_y = sum(int(np.prod(blk.output_ports[p].shape)) for p in blk.output_ports)
    assert D.shape == (n_y, n_u)
    if blk.state_shape is None and blk.discrete_state_shape is None and blk.input_ports:
        np.testing.assert_allclose(D, _central_differences(blk, u0), rtol=1e-6, atol=1e-7)


def _central_differences(blk, u0, h=1e-6):
    from blocks.backend import NUMPY
    from blocks.block import LocalContext
    p = {n: spec.default for n, spec in blk.parameters.items()}

    def y(u):
        ctx = LocalContext("b", NUMPY, 0.0, None, None, u, p)
        return np.concatenate([np.ravel(np.asarray(o.calc(ctx), dtype=float)) for o in blk.output_ports.values()])

    cols = []
    for port, v in u0.items():
        for i in range(v.size):
            du = np.zeros(v.size)
            du[i] = h
            up = {k: (w + du.reshape(w.shape) if k == port else w) for k, w in u0.items()}
            um = {k: (w - du.reshape(w.shape) if k == port else w) for k, w in u0.items()}
            cols.append((y(up) - y(um)) / (2 * h))
    return np.stack(cols, axis=1)


def test_blocks_that_cannot_be_symbolic_refuse_the_fused_path_with_a_typed_error():
    for blk in (L.FromFunction(lambda t: np.sin(t), name="f"),
                L.Function(lambda u: np.tanh(u), 1, name="f")):
        assert not blk.symbolic and "numeric-only" in type(blk).__doc__
        b = blocks.DiagramBuilder()
        b.add(blk)
        if blk.input_ports:
            b.add(L.Constant(0.5, name="c")); b.connect("c.y", "f.u")
        with pytest.raises(SymbolicUnsupportedError, match="'f'"):
            blocks.simulate(b.build(), 0.1, dt=0.01, fused=True)

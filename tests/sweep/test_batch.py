"""blocks.compiled.kernel_runs: the batch kernel reproduces blocks.simulate(..., fused=True) run by run.

The scalar kernel (simd=False) bit for bit; the SIMD kernel (runs in vector lanes) bit for bit where the
step uses no sin/cos/exp/log, and to rounding (libmvec, within 4 ulp) where it does.

Checked on diagrams that exercise each rule of the fused path: periodic updates on the step grid,
a terminal event (with and without an error) ending some runs of the batch at different times,
a diverging run, an off-grid final time, and the state at the end (the context to continue from).
"""

from __future__ import annotations

import numpy as np
import pytest

import blocks
from blocks.compiled.kernel import batch_kernel
from blocks.compiled.kernel_runs import batch_simulate
from blocks.errors import NonFiniteError, ParameterError, TerminalEventError

import sweep_models as M


def _same(res, ref):
    np.testing.assert_array_equal(res.t, ref.t)
    assert res.names == ref.names
    for name in ref.names:
        np.testing.assert_array_equal(res[name], ref[name])
    assert res.status == ref.status and res.message == ref.message
    assert [(e.block, e.name, e.direction) for e in res.events] == [(e.block, e.name, e.direction)
                                                                    for e in ref.events]
    np.testing.assert_array_equal([e.time for e in res.events], [e.time for e in ref.events])
    np.testing.assert_array_equal(res.context.x, ref.context.x)
    np.testing.assert_array_equal(res.context.z, ref.context.z)
    assert res.context.t == ref.context.t
    assert res.params == ref.params


def test_arm_batch_is_bit_identical_to_the_fused_path():
    d = M.arm_factory()
    ks = [150.0, 2500.0, 9000.0]
    out = batch_simulate(d, [{"wall.k_w": k} for k in ks], 1.5, dt=1e-3, record=["arm.x", "wall.f"],
                         record_states=True, threads=2, runs_per_call=1, simd=False)
    assert out[0].stats["lanes"] == 1
    for k, res in zip(ks, out):
        ref = blocks.simulate(d, 1.5, dt=1e-3, fused=True, params={"wall.k_w": k}, record=["arm.x", "wall.f"],
                              record_states=True)
        _same(res, ref)
        np.testing.assert_array_equal(res.x, ref.x)
        # and the interpreted engine agrees to rounding
        eng = blocks.simulate(d, 1.5, dt=1e-3, params={"wall.k_w": k}, record=["arm.x"])
        np.testing.assert_allclose(res["arm.x"], eng["arm.x"], rtol=0, atol=1e-12)


def test_simd_lanes_agree_with_the_scalar_kernel_to_rounding():
    d = M.arm_factory()
    runs = [{"wall.k_w": k} for k in np.geomspace(100.0, 1e4, 11)]  # 11: a last, partly filled lane block
    scalar = batch_simulate(d, runs, 2.5, dt=1e-3, record=["arm.x", "wall.f"], simd=False)
    lanes = batch_simulate(d, runs, 2.5, dt=1e-3, record=["arm.x", "wall.f"], runs_per_call=3)
    if lanes[0].stats["lanes"] == 1:
        pytest.skip("no AVX2/AVX-512 with libmvec here: the SIMD kernel fell back to the scalar one")
    for a, b in zip(scalar, lanes):
        assert len(a.t) == len(b.t) and a.params == b.params
        np.testing.assert_allclose(b["arm.x"], a["arm.x"], rtol=0, atol=1e-13)
        np.testing.assert_allclose(b["wall.f"], a["wall.f"], rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("simd", [False, True])
@pytest.mark.parametrize("error", [None, "threshold crossed"])
def test_updates_terminal_events_and_off_grid_end(error, simd):
    d = M.sampled_diagram(error)
    # c = 10 is never reached; c = 0.9, 0.6 are reached at different times: those runs stop early
    runs = [{"lag.a": 1.0, "lag.c": 10.0}, {"lag.a": 1.0, "lag.c": 0.9}, {"lag.a": 2.0, "lag.c": 0.3},
            {"lag.a": -2.0}, {"lag.a": 0.5, "lag.c": 0.6}]
    t_final = 3.0037  # not a multiple of dt: a last short step, as in the fused path
    out = batch_simulate(d, runs, t_final, dt=1e-2, record=["lag.y", "lag.ys"], simd=simd)
    assert isinstance(out[3], ParameterError)
    for params, res in zip(runs, out):
        if "lag.c" not in params:
            continue
        try:
            ref = blocks.simulate(d, t_final, dt=1e-2, fused=True, params=params, record=["lag.y", "lag.ys"])
        except TerminalEventError as e:
            assert isinstance(res, TerminalEventError) and str(res).startswith("threshold crossed")
            ref, res = e.result, res.result
        _same(res, ref)
    ok = out[0]
    assert ok.status == "ok" and ok.t[-1] == t_final
    # the sampled output holds y at the last multiple of 50 ms (periodic update semantics)
    k = np.flatnonzero(np.isclose(ok.t, 0.05 * np.floor(ok.t / 0.05 + 1e-9)))
    np.testing.assert_array_equal(ok["lag.ys"][k, 0], ok["lag.y"][k, 0])
    np.testing.assert_array_equal(ok["lag.ys"][k, 1], 2.0 * ok["lag.y"][k, 0])
    assert len(k) == 61 and np.all(ok["lag.ys"][k[1] - 1] == 0.0)  # held between samples
    stopped = out[1] if error is None else out[1].result
    assert stopped.status == ("terminated" if error is None else "error")
    assert stopped.t[-1] < 3.0 and stopped["lag.y"][-1, 0] >= 0.9 > stopped["lag.y"][-2, 0]


def test_diverging_run_ends_at_its_last_finite_sample():
    d = M.lag_diagram()
    # lanes: the lag's step has no transcendental function, so SIMD lanes are bit-identical too
    out = batch_simulate(d, [{"lag.a": 1e5}, {"lag.a": 1.0}], 1.0, dt=1e-2, record=["lag.y"])
    assert isinstance(out[0], NonFiniteError) and out[0].block == "lag"
    with pytest.raises(NonFiniteError) as info:
        blocks.simulate(d, 1.0, dt=1e-2, fused=True, params={"lag.a": 1e5}, record=["lag.y"])
    assert out[0].time == info.value.time
    _same(out[0].result, info.value.result)
    assert out[1].status == "ok" and out[1]["lag.y"][-1, 0] == pytest.approx(M.lag_exact(1.0, 1.0, 1.0), rel=1e-9)


def test_kernel_is_compiled_once_and_cached():
    d = M.lag_diagram()
    k1 = batch_kernel(d, "rk4", ["lag.y"])
    k2 = batch_kernel(d, "rk4", ["lag.y"])
    assert k2.cached and k2.compile_s == 0.0 and k1.library == k2.library
    # a new diagram of the same structure loads the same library from the disk cache
    k3 = batch_kernel(M.lag_diagram(), "rk4", ["lag.y"])
    assert k3.cached and k3.library == k1.library


def test_simd_selection_and_comparison_ops_are_bit_identical_lane_by_lane():
    d = M.switching_diagram()
    runs = [{"sw.a": a, "sw.b": b} for a in (0.5, 3.0, 7.0) for b in (0.1, 0.4, 2.0)]  # 9 runs: 2 lane blocks
    scalar = batch_simulate(d, runs, 3.0, dt=1e-2, record=["sw.x"], simd=False)
    lanes = batch_simulate(d, runs, 3.0, dt=1e-2, record=["sw.x"])
    for a, b in zip(scalar, lanes):
        np.testing.assert_array_equal(b["sw.x"], a["sw.x"])
    ref = blocks.simulate(d, 3.0, dt=1e-2, fused=True, params=runs[4], record=["sw.x"])
    np.testing.assert_array_equal(lanes[4]["sw.x"], ref["sw.x"])
    assert len({float(r["sw.x"][-1, 0]) for r in lanes}) > 3  # the runs differ: the switches matter


@pytest.mark.parametrize("simd", [False, True])
def test_nan_through_maximum_ends_the_run_as_in_the_fused_path(simd):
    """maximum(NaN, 0) is NaN (numpy's rule) in the scalar kernel and lane by lane, so the run stops."""
    d = M.root_diagram()
    rates = [0.5, 1.0, 2.0, 4.0, 0.25]  # x0 < 0 after 1/a: within 1.5 s for a >= 1
    out = batch_simulate(d, [{"root.a": a} for a in rates], 1.5, dt=1e-2, record=["root.x"], simd=simd)
    for a, res in zip(rates, out):
        if a < 1.0:
            assert res.status == "ok" and np.isfinite(res["root.x"]).all()
            continue
        assert isinstance(res, NonFiniteError) and res.block == "root"
        assert 1.0 / a - 0.011 <= res.time <= 1.0 / a + 0.011
        with pytest.raises(NonFiniteError) as info, np.errstate(invalid="ignore"):
            blocks.simulate(d, 1.5, dt=1e-2, fused=True, params={"root.a": a}, record=["root.x"])
        assert res.time == info.value.time


@pytest.mark.parametrize("params", [{"lag.c": 10.0}, {"lag.c": 0.9}, {"lag.a": 2.0, "lag.c": 0.3}])
def test_fused_run_in_progress_chunks_equals_one_call(params):
    """With a progress bar the fused path runs its grid in ~200 calls, each continuing the last:
    same samples, events, stop and final context as one call (updates at each call's first
    instant are not applied twice; a terminal crossing at a call's last instant still stops)."""
    d = M.sampled_diagram()
    kw = dict(dt=1e-2, fused=True, params=params, record=["lag.y", "lag.ys"], record_states=True)
    one = blocks.simulate(d, 3.0037, progress=False, **kw)
    chunked = blocks.simulate(d, 3.0037, progress=True, **kw)
    _same(chunked, one)
    np.testing.assert_array_equal(chunked.x, one.x)
    np.testing.assert_array_equal(chunked.z, one.z)
    # and a run continued from the first one's context equals the uninterrupted run
    if one.status == "ok":
        half = blocks.simulate(d, 1.5, progress=True, **kw)
        rest = blocks.simulate(d, 3.0037, context=half.context, **kw)
        np.testing.assert_array_equal(rest["lag.y"], one["lag.y"][len(half.t) - 1:])

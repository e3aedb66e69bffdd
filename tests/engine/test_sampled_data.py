"""Sampled-data and multirate semantics against python-control's discrete closed loops.

The loops are ``r -> (r - y) -> ZeroOrderHold -> discrete controller (D != 0) -> continuous plant``.
At a hit the blocks run in data-flow order, so the controller applies ``u_k = C x_k + D e_k`` with
``e_k = r - y(t_k)``: the samples of the plant output must equal those of python-control's
``feedback(series(C, c2d(P, Ts, "zoh")), 1)``. The truth is built from state-space objects (the
polynomial arithmetic of ``tf`` feedback alone is 1.5e-11 off for the PI loop).
"""

import control as ct
import numpy as np
import pytest

import blocks
from blocks import library as L
from blocks.errors import AlgebraicLoopError

TS = 0.01
PLANT = ct.tf([1.0], [1.0, 3.0, 2.0])
PI = ct.c2d(ct.tf([2.0, 1.0], [1.0, 0.0]), TS, "tustin")             # 2 + 1/s, D = 2.005
LEAD = ct.c2d(ct.tf([8.0, 16.0], [1.0, 10.0]), TS, "tustin")         # 8 (s + 2) / (s + 10)
PATHS = [pytest.param(dict(solver="rk4", dt=1e-3), id="rk4"),
         pytest.param(dict(solver="rk45", rtol=1e-12, atol=1e-14), id="rk45"),
         pytest.param(dict(solver="rk4", dt=1e-3, fused=True), id="fused")]


def _loop(controller, t_ctrl=TS, filt=None, t_filt=None):
    """The sampled-data loop; with ``filt``, the plant output is filtered at ``t_filt`` first."""
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.ZeroOrderHold(t_ctrl, shape=(1,), name="zoh"))
    b.add(L.TransferFunction(controller, name="ctrl"))
    b.add(L.TransferFunction(PLANT, name="plant"))
    b.connect("r.y", "e.u0")
    b.connect("e.y", "zoh.u")
    b.connect("zoh.y", "ctrl.u")
    b.connect("ctrl.y", "plant.u")
    if filt is None:
        b.connect("plant.y", "e.u1")
    else:
        b.add(L.ZeroOrderHold(t_filt, shape=(1,), name="adc"))
        b.add(L.TransferFunction(filt, name="filt"))
        b.connect("plant.y", "adc.u")
        b.connect("adc.y", "filt.u")
        b.connect("filt.y", "e.u1")
    return b.build()


def _at(res, name, times):
    idx = np.searchsorted(res.t, times - 1e-9)
    np.testing.assert_allclose(res.t[idx], times, rtol=0, atol=1e-12)
    return res[name][idx, 0]


def _closed_loop_truth(controller, n):
    pd = ct.c2d(ct.ss(PLANT), TS, "zoh")
    cl = ct.feedback(ct.series(ct.ss(controller), pd), 1)
    k = np.arange(n + 1)
    return ct.forced_response(cl, k * TS, np.ones(n + 1)).outputs


@pytest.mark.parametrize("sim", PATHS)
@pytest.mark.parametrize("controller", [pytest.param(PI, id="pi"), pytest.param(LEAD, id="lead")])
def test_single_rate_loop_equals_the_discrete_closed_loop(controller, sim):
    assert abs(float(np.asarray(ct.ss(controller).D).squeeze())) > 1  # direct feedthrough: the case at stake
    d = _loop(controller)
    st = d.flat.sample_times
    assert st["zoh"] == st["ctrl"] == blocks.SampleTime.discrete(TS) and st["plant"].kind == "continuous"
    n = 200
    res = blocks.simulate(d, n * TS, record=["plant.y", "ctrl.y"], **sim)
    y = _at(res, "plant.y", np.arange(n + 1) * TS)
    np.testing.assert_allclose(y, _closed_loop_truth(controller, n), rtol=0, atol=1e-12)
    # the controller output is held between hits
    held = res["ctrl.y"][:, 0]
    k = np.floor(res.t / TS + 1e-9).astype(int)
    np.testing.assert_array_equal(held, held[np.searchsorted(res.t, k * TS - 1e-9)])


def _filter_truth(n_slow, ratio):
    """Plant output every fast sample of the two-rate loop: a hand recursion at the fast rate, checked
    against python-control's closed loop of the loop lifted to the slow rate."""
    tf = TS / ratio
    pd = ct.c2d(ct.ss(PLANT), tf, "zoh")
    fd = ct.ss(FILTER)
    cd = ct.ss(PI)
    Ap, Bp, Cp = (np.asarray(m) for m in (pd.A, pd.B, pd.C))
    Af, Bf, Cf, Df = (np.asarray(m) for m in (fd.A, fd.B, fd.C, fd.D))
    Ac, Bc, Cc, Dc = (np.asarray(m) for m in (cd.A, cd.B, cd.C, cd.D))
    xp, xf, xc = np.zeros(Ap.shape[0]), np.zeros(Af.shape[0]), np.zeros(Ac.shape[0])
    y, u = [], np.zeros(1)
    for j in range(n_slow * ratio + 1):
        yk = Cp @ xp
        yf = Cf @ xf + Df @ yk                    # the filter at every fast hit ...
        xf = Af @ xf + Bf @ yk
        if j % ratio == 0:                        # ... the controller at every slow one reads it
            e = 1.0 - yf
            u = Cc @ xc + Dc @ e
            xc = Ac @ xc + Bc @ e
        y.append(yk[0])
        xp = Ap @ xp + Bp @ u
    y = np.array(y)
    # the same loop lifted to the slow rate: plant and filter over `ratio` fast steps with u held
    g = ct.series(pd, fd)  # u -> filtered y at the fast rate (no feedthrough)
    A, B, C = (np.asarray(m) for m in (g.A, g.B, g.C))
    Al = np.linalg.matrix_power(A, ratio)
    Bl = sum(np.linalg.matrix_power(A, i) @ B for i in range(ratio))
    cl = ct.feedback(ct.series(cd, ct.ss(Al, Bl, C, 0, TS)), 1)
    k = np.arange(n_slow + 1)
    yf_slow = ct.forced_response(cl, k * TS, np.ones(n_slow + 1)).outputs
    # the recursion's filter output at the slow samples, from its own plant samples, is the lifted loop's
    return y, yf_slow


FILTER = ct.c2d(ct.tf([1.0], [0.02, 1.0]), TS / 5, "tustin")  # first-order low-pass at 2 ms, D != 0


@pytest.mark.parametrize("sim", PATHS)
def test_two_rate_loop_equals_the_lifted_closed_loop(sim):
    d = _loop(PI, filt=FILTER, t_filt=TS / 5)
    st = d.flat.sample_times
    assert st["filt"] == st["adc"] == blocks.SampleTime.discrete(TS / 5)
    assert st["e"] == blocks.SampleTime.discrete(TS / 5)      # inherited from the filter (r is constant)
    assert [r.period for r in d.flat.rates] == [TS / 5, TS]
    n = 100
    res = blocks.simulate(d, n * TS, record=["plant.y", "filt.y"], **sim)
    y_fast, yf_slow = _filter_truth(n, 5)
    np.testing.assert_allclose(_at(res, "plant.y", np.arange(5 * n + 1) * TS / 5), y_fast, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_at(res, "filt.y", np.arange(n + 1) * TS), yf_slow, rtol=0, atol=1e-12)


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize("split", [0.5, 0.55])  # at a common hit, and between hits
def test_a_continued_run_carries_the_held_outputs(fused, split):
    d = _loop(PI, filt=FILTER, t_filt=TS / 5)
    names = blocks.fuse(d).discrete_names
    assert "ctrl.y.held[0]" in names and "filt.y.held[0]" in names  # held outputs are discrete state
    sim = dict(solver="rk4", dt=1e-3, record=["plant.y", "ctrl.y"], fused=fused)
    whole = blocks.simulate(d, 1.0, **sim)
    first = blocks.simulate(d, split, **sim)
    rest = blocks.simulate(d, 1.0, context=first.context, **sim)
    for name in ("plant.y", "ctrl.y"):
        np.testing.assert_allclose(rest[name][-1], whole[name][-1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(rest["ctrl.y"][0], first["ctrl.y"][-1], rtol=0, atol=0)

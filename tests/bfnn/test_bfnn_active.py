"""The active-slot switches of :mod:`bfnn_blocks.bfnn_active` against the masked all-slot forms.

The all-slot forms of :mod:`bfnn_blocks.bfnn` (every slot evaluated, inactive
ones masked) are the independent reference: the switch on ``count`` must give
the same values, the same growth and the same derivatives (through the call
node, as linearization and the Lie derivatives use them), for every count.
"""

import casadi as ca
import numpy as np
import pytest

from blocks.backend import CASADI
from bfnn_blocks import bfnn, bfnn_active
from bfnn_blocks.bfnn import NetworkLayout

RNG = np.random.default_rng(5)
LAYOUTS = [NetworkLayout(5, 2, 4), NetworkLayout(4, 4, 2)]


def _state(lay: NetworkLayout, k: int, xi: np.ndarray, spread: float = 0.6):
    """Weights X and a discrete state with ``k`` active nodes around ``xi`` (inactive slots zero)."""
    z = np.zeros(lay.z_size)
    z[0:k * lay.n] = (xi + RNG.uniform(-spread, spread, (k, lay.n))).ravel()
    z[lay.N * lay.n:lay.N * lay.n + k] = 1.0
    a = lay.N * (lay.n + 1)
    z[a:a + k * lay.m] = RNG.normal(size=k * lay.m)
    z[lay.N * (lay.n + lay.m + 1)] = k
    x = np.zeros(lay.N * lay.m)
    x[0:k * lay.m] = RNG.normal(size=k * lay.m)
    return x, z


def _symbols(lay: NetworkLayout):
    return (ca.SX.sym("X", lay.N * lay.m), ca.SX.sym("Z", lay.z_size), ca.SX.sym("xi", lay.n), ca.SX.sym("eta"),
            ca.SX.sym("theta"), ca.SX.sym("sig", lay.m), ca.SX.sym("delta"), ca.SX.sym("gamma"))


@pytest.mark.parametrize("lay", LAYOUTS, ids=str)
def test_network_and_rate_equal_the_masked_forms_for_every_count(lay):
    X, Z, xi, eta, _, sig, delta, gamma = _symbols(lay)
    f, th = bfnn_active.network_call(lay, X, Z, xi, eta)
    rate = bfnn_active.rate_call(lay, th, X, Z, sig, delta, gamma)
    f_ref, th_ref = bfnn.network_output(CASADI, lay, X, Z, xi, eta)
    w = lay.weights(CASADI, X, Z)
    rate_ref = ca.reshape(ca.mtimes(th_ref, sig.T).T, -1, 1)
    rate_ref = -gamma * (rate_ref + delta * ca.reshape(w.T, -1, 1))
    rate_ref = rate_ref * ca.reshape(ca.repmat(lay.mask(Z).T, lay.m, 1), -1, 1)
    args = [X, Z, xi, eta, sig, delta, gamma]
    fn = ca.Function("a", args, [f, th, rate])
    ref = ca.Function("r", args, [f_ref, th_ref, rate_ref])
    for k in range(1, lay.N + 1):
        p = RNG.uniform(-1, 1, lay.n)
        x, z = _state(lay, k, p)
        vals = [x, z, p + RNG.uniform(-0.3, 0.3, lay.n), 0.4, RNG.normal(size=lay.m), 1.5, 0.7]
        got, want = fn(*vals), ref(*vals)
        for g_, w_ in zip(got, want):
            assert np.abs(np.array(g_) - np.array(w_)).max() < 1e-14
        assert np.all(np.array(got[1]).ravel()[k:] == 0.0) and np.all(np.array(got[2]).ravel()[k * lay.m:] == 0.0)


@pytest.mark.parametrize("lay", LAYOUTS, ids=str)
def test_growth_equals_bfnn_grow_for_every_count_inside_and_beyond_theta(lay):
    X, Z, xi, eta, theta, *_ = _symbols(lay)
    fn = ca.Function("a", [X, Z, xi, eta, theta], [bfnn_active.grow_call(lay, X, Z, xi, eta, theta)])
    ref = ca.Function("r", [X, Z, xi, eta, theta], [bfnn.grow(CASADI, lay, X, Z, xi, eta, theta)[0]])
    for k in range(1, lay.N + 1):
        p = RNG.uniform(-1, 1, lay.n)
        x, z = _state(lay, k, p, spread=0.05)
        for q, grows in ((p + 0.01, False), (p + 2.0, True)):
            got = np.array(fn(x, z, q, 0.4, 0.5)).ravel()
            want = np.array(ref(x, z, q, 0.4, 0.5)).ravel()
            assert np.abs(got - want).max() < 1e-14
            count = got[lay.N * (lay.n + lay.m + 1)]
            assert count == (k + 1 if grows and k < lay.N else k)
            assert got[-1] == (1.0 if grows and k == lay.N else 0.0)   # saturated only when full


def test_derivatives_through_the_call_node_equal_the_masked_forms():
    lay = LAYOUTS[0]
    X, Z, xi, eta, _, sig, delta, gamma = _symbols(lay)
    f, th = bfnn_active.network_call(lay, X, Z, xi, eta)
    f_ref, th_ref = bfnn.network_output(CASADI, lay, X, Z, xi, eta)
    wrt = ca.vertcat(X, xi)
    jac = ca.Function("j", [X, Z, xi, eta], [ca.jacobian(ca.vertcat(f, th), wrt)])
    jac_ref = ca.Function("jr", [X, Z, xi, eta], [ca.jacobian(ca.vertcat(f_ref, th_ref), wrt)])
    for k in (1, 3, lay.N):
        p = RNG.uniform(-1, 1, lay.n)
        x, z = _state(lay, k, p)
        q = p + 0.2
        assert np.abs(np.array(jac(x, z, q, 0.4)) - np.array(jac_ref(x, z, q, 0.4))).max() < 1e-12


@pytest.mark.parametrize("lay", LAYOUTS, ids=str)
def test_the_generated_loops_give_casadis_values_bit_for_bit_for_every_count(lay, tmp_path, monkeypatch):
    """Generated C runs hand-written loops over the active count (blocks.compiled.c_bodies) in place of
    the switch and the masked law; CasADi evaluates its own forms: the same IEEE operations, every count."""
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    from blocks.compiled.compile import compile_function
    X, Z, xi, eta, _, sig, delta, gamma = _symbols(lay)
    f, th = bfnn_active.network_call(lay, X, Z, xi, eta)
    fn = ca.Function("net_rate", [X, Z, xi, eta, sig, delta, gamma],
                     [f, th, bfnn_active.rate_call(lay, th, X, Z, sig, delta, gamma)])
    compiled, _ = compile_function(fn)
    for k in range(1, lay.N + 1):
        p = RNG.uniform(-1, 1, lay.n)
        x, z = _state(lay, k, p)
        vals = [x, z, p + RNG.uniform(-0.3, 0.3, lay.n), 0.4, RNG.normal(size=lay.m), 1.5, 0.7]
        for a, b in zip(compiled(*vals), fn(*vals)):
            assert np.array_equal(np.array(a), np.array(b))


def test_the_generated_code_has_no_case_per_count():
    """The switch's cases are not in the generated C: its one body loops to the count read at run time."""
    from blocks.compiled.compile import generate_c
    lay = LAYOUTS[0]
    X, Z, xi, eta, *_ = _symbols(lay)
    src = generate_c(ca.Function("net", [X, Z, xi, eta], list(bfnn_active.network_call(lay, X, Z, xi, eta))))
    assert src.count("static int casadi_f") == 2 and "for (j = 0; j < k; ++j)" in src


def test_the_generated_growth_writes_the_computed_slot_as_casadi_does(tmp_path, monkeypatch):
    """The insertion writes at indices computed from the count: generated C against CasADi, every count."""
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    from blocks.compiled.compile import compile_function
    for lay in LAYOUTS:
        X, Z, xi, eta, theta, *_ = _symbols(lay)
        fn = ca.Function("grow", [X, Z, xi, eta, theta], [bfnn_active.grow_call(lay, X, Z, xi, eta, theta)])
        compiled, _ = compile_function(fn)
        for k in range(1, lay.N + 1):
            p = RNG.uniform(-1, 1, lay.n)
            x, z = _state(lay, k, p, spread=0.05)
            for q in (p + 0.01, p + 2.0):  # no node needed; a node needed (none free when k = N)
                got, want = np.array(compiled(x, z, q, 0.4, 0.5)), np.array(fn(x, z, q, 0.4, 0.5))
                assert np.array_equal(got, want)


def test_a_count_outside_the_slots_gives_nan_not_a_silent_value(tmp_path, monkeypatch):
    """Growth never produces count 0 or > N (the numpy path raises on it); CasADi's switch and the
    generated loops give NaN."""
    monkeypatch.setenv("BFNN_CACHE", str(tmp_path))
    from blocks.compiled.compile import compile_function
    lay = LAYOUTS[0]
    X, Z, xi, eta, theta, sig, delta, gamma = _symbols(lay)
    f, th = bfnn_active.network_call(lay, X, Z, xi, eta)
    fn = ca.Function("a", [X, Z, xi, eta, theta, sig, delta, gamma],
                     [f, bfnn_active.rate_call(lay, th, X, Z, sig, delta, gamma),
                      bfnn_active.grow_call(lay, X, Z, xi, eta, theta)])
    p = RNG.uniform(-1, 1, lay.n)
    x, z = _state(lay, 2, p)
    compiled, _ = compile_function(fn)
    for count in (0.0, lay.N + 1.0):
        z[lay.N * (lay.n + lay.m + 1)] = count
        for f_ in (fn, compiled):
            for out in f_(x, z, p, 0.4, 0.5, RNG.normal(size=lay.m), 1.5, 0.7):
                assert np.all(np.isnan(np.array(out)))

"""Logic, index routing, repeating sequences, zero-pole blocks, discrete LQR and sample offsets against numpy, scipy
and python-control."""

import control as ct
import numpy as np
import pytest

import blocks
import blocks.library as L
from blocks.errors import DeclarationError, ParameterError

from .harness import output

A = np.array([-1.0, 0.0, 0.5, 2.0, 2.0])
B = np.array([0.0, 0.0, 1.0, 2.0, -3.0])


@pytest.mark.parametrize("op, truth", [("==", A == B), ("~=", A != B), ("!=", A != B), ("<", A < B),
                                       ("<=", A <= B), (">", A > B), (">=", A >= B)])
def test_relational_operator(op, truth):
    y = output(L.RelationalOperator(op, shape=5), u={"u0": A, "u1": B})
    np.testing.assert_array_equal(y, truth.astype(float))


@pytest.mark.parametrize("op, fn", [("AND", np.logical_and), ("OR", np.logical_or), ("XOR", np.logical_xor),
                                    ("NAND", lambda a, b: ~np.logical_and(a, b)),
                                    ("NOR", lambda a, b: ~np.logical_or(a, b)),
                                    ("NXOR", lambda a, b: ~np.logical_xor(a, b))])
def test_logical_operator_of_two_inputs(op, fn):
    y = output(L.LogicalOperator(op, shape=5), u={"u0": A, "u1": B})
    np.testing.assert_array_equal(y, fn(A != 0, B != 0).astype(float))


def test_logical_operator_of_three_inputs_not_and_errors():
    c = np.array([1.0, 1.0, 0.0, 1.0, 1.0])
    y = output(L.LogicalOperator("XOR", 3, shape=5), u={"u0": A, "u1": B, "u2": c})
    np.testing.assert_array_equal(y, ((A != 0).astype(int) + (B != 0) + (c != 0)) % 2)
    np.testing.assert_array_equal(output(L.LogicalOperator("NOT", shape=5), u={"u": A}), (A == 0).astype(float))
    with pytest.raises(DeclarationError, match="NOT takes one input"):
        L.LogicalOperator("NOT", 2)
    with pytest.raises(DeclarationError, match="operator must be one of AND, OR"):
        L.LogicalOperator("IMPLIES")


def test_comparisons_with_constants_and_intervals():
    np.testing.assert_array_equal(output(L.CompareToConstant(">", 0.5, shape=5), u={"u": A}), (A > 0.5) * 1.0)
    np.testing.assert_array_equal(output(L.CompareToZero("==", shape=5), u={"u": A}), (A == 0) * 1.0)
    np.testing.assert_array_equal(output(L.IntervalTest(0.0, 2.0, shape=5), u={"u": A}), [0, 1, 1, 1, 1])
    np.testing.assert_array_equal(output(L.IntervalTest(0.0, 2.0, closed_upper=False, closed_lower=False, shape=5),
                                         u={"u": A}), [0, 0, 1, 0, 0])
    with pytest.raises(ParameterError, match="lower must be <= upper"):
        L.IntervalTest(1.0, 0.0)


def test_edge_detectors_against_their_sequences():
    seq = np.array([0.0, 1.0, 1.0, -1.0, -1.0, 2.0, 0.0, -2.0, 3.0])
    b = blocks.DiagramBuilder()
    b.add(L.FromData(np.arange(seq.size) * 0.1, seq, method="hold", name="u"))
    b.add(L.ZeroOrderHold(0.1, name="s"))
    b.connect("u.y", "s.u")
    kinds = {"inc": L.DetectIncrease, "dec": L.DetectDecrease, "chg": L.DetectChange, "rise": L.DetectRisePositive,
             "fall": L.DetectFallNegative}
    for n, cls in kinds.items():
        b.add(cls(name=n))
        b.connect("s.y", f"{n}.u")
    d = b.build()
    rec = [f"{n}.y" for n in kinds]
    for fused in (False, True):
        res = blocks.simulate(d, 0.8, solver="rk4", dt=0.05, record=rec, record_dt=0.1, fused=fused)
        prev = np.concatenate([[0.0], seq[:-1]])
        np.testing.assert_array_equal(res["inc.y"], seq > prev)
        np.testing.assert_array_equal(res["dec.y"], seq < prev)
        np.testing.assert_array_equal(res["chg.y"], seq != prev)
        np.testing.assert_array_equal(res["rise.y"], (seq > 0) & (prev <= 0))
        np.testing.assert_array_equal(res["fall.y"], (seq < 0) & (prev >= 0))


def test_multiport_and_manual_switch_selector_assignment():
    u = {"u1": np.array([1.0, 2.0]), "u2": np.array([3.0, 4.0]), "u3": np.array([5.0, 6.0])}
    sw = L.MultiportSwitch(3, shape=2)
    for c, want in ((-4.0, "u1"), (1.0, "u1"), (1.99, "u1"), (2.0, "u2"), (2.7, "u2"), (3.0, "u3"), (9.0, "u3")):
        np.testing.assert_array_equal(output(sw, u={"c": c, **u}), u[want])
    ms = L.ManualSwitch(1, shape=2)
    np.testing.assert_array_equal(output(ms, u={"u0": u["u1"], "u1": u["u2"]}), u["u2"])
    np.testing.assert_array_equal(output(ms, u={"u0": u["u1"], "u1": u["u2"]}, p={"position": 0.0}), u["u1"])
    v = np.array([10.0, 11.0, 12.0, 13.0])
    np.testing.assert_array_equal(output(L.Selector([3, 0, 3], 4), u={"u": v}), v[[3, 0, 3]])
    want = v.copy()
    want[[2, 0]] = [-1.0, -2.0]
    np.testing.assert_array_equal(output(L.Assignment([2, 0], 4), u={"u0": v, "u1": np.array([-1.0, -2.0])}), want)
    with pytest.raises(DeclarationError, match=r"each in \[0, 3\]"):
        L.Selector([4], 4)
    with pytest.raises(DeclarationError, match="distinct"):
        L.Assignment([1, 1], 4)


def test_repeating_sequences():
    b = blocks.DiagramBuilder()
    b.add(L.RepeatingSequence([0.0, 0.5, 2.0], [1.0, 3.0, -1.0], name="rs"))
    b.add(L.RepeatingSequenceStair([3.0, 1.0, 4.0], period=0.25, name="st"))
    d = b.build()
    for fused in (False, True):
        res = blocks.simulate(d, 5.0, solver="rk4", dt=0.05, record_dt=0.05, fused=fused)
        np.testing.assert_allclose(res["rs.y"], np.interp(np.mod(res.t, 2.0), [0.0, 0.5, 2.0], [1.0, 3.0, -1.0]),
                                   atol=1e-9)
        k = np.floor(res.t / 0.25 + 1e-9).astype(int)
        np.testing.assert_array_equal(res["st.y"], np.array([3.0, 1.0, 4.0])[k % 3])


def test_zero_pole_blocks_are_pythoncontrols_zpk():
    zc, pc = [-1.0], [-2.0, -3.0 + 1j, -3.0 - 1j]
    H = ct.zpk(zc, pc, 4.0)
    s = 1j * np.logspace(-1, 2, 7)
    for blk, truth, pts in ((L.ZeroPole(zc, pc, 4.0, name="zp"), H, s),
                            (L.DiscreteZeroPole([0.5], [0.9, 0.2], 0.3, 0.1, name="zp"),
                             ct.zpk([0.5], [0.9, 0.2], 0.3, 0.1), np.exp(1j * np.linspace(0.1, 3.0, 7)))):
        b = blocks.DiagramBuilder()
        b.add(blk); b.export_input("zp.u", "u"); b.export_output("zp.y", "y")
        np.testing.assert_allclose(blocks.linearize(b.build())(pts).ravel(), truth(pts).ravel(), rtol=1e-10)
    with pytest.raises(ParameterError, match="conjugate pairs"):
        L.ZeroPole([], [-1.0 + 1j])
    with pytest.raises(ParameterError, match="improper"):
        L.ZeroPole([-1.0, -2.0], [-3.0])


def test_discrete_lqr_is_dlqr_and_stabilises_the_sampled_loop():
    sysd = ct.c2d(ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1))), 0.1)
    Q, R = np.diag([1.0, 0.1]), [[0.5]]
    k = L.DiscreteLQR(sysd, Q, R, name="k")
    K, S, E = ct.dlqr(sysd, Q, R)
    np.testing.assert_allclose(k.parameters["K"].default, K, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(k.poles), np.sort_complex(E), rtol=1e-12)
    assert np.all(np.abs(k.poles) < 1)
    b = blocks.DiagramBuilder()
    b.add(L.DiscreteStateSpace(sysd.A, sysd.B, np.eye(2), np.zeros((2, 1)), 0.1, x0=[1.0, 0.0], name="plant"))
    b.add(k)
    b.connect("plant.y", "k.x"); b.connect("k.u", "plant.u")
    res = blocks.simulate(b.build(), 3.0, dt=0.1, record_dt=0.1)
    cl = ct.ss(sysd.A - sysd.B @ K, np.zeros((2, 1)), np.eye(2), np.zeros((2, 1)), 0.1)
    truth = ct.initial_response(cl, np.arange(31) * 0.1, [1.0, 0.0]).outputs
    np.testing.assert_allclose(res["plant.y"].T, truth, atol=1e-12)
    with pytest.raises(DeclarationError, match="the model is continuous; use LQR"):
        L.DiscreteLQR(ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]), [[1.0]], [[1.0]])


def test_offsets_of_the_discrete_lti_and_pid_blocks():
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, name="r"))
    b.add(L.DiscreteTransferFunction([0.5], [1.0, -0.5], 0.1, offset=0.04, name="tf"))
    b.add(L.DiscreteStateSpace([[0.5]], [[1.0]], [[0.5]], [[0.0]], 0.1, offset=0.04, name="ss"))
    b.add(L.DiscretePID(0.0, 2.0, period=0.1, offset=0.04, name="pid"))
    b.add(L.Constant(0.0, name="zero"))
    b.connect("r.y", "tf.u"); b.connect("r.y", "ss.u"); b.connect("r.y", "pid.r"); b.connect("zero.y", "pid.y")
    res = blocks.simulate(b.build(), 0.5, dt=0.02, record_dt=0.02)
    hits = 0.04 + 0.1 * np.arange(5)
    k = np.searchsorted(hits, res.t + 1e-12, side="right")        # hits up to and including t
    y_seq = np.concatenate([[0.0], 1.0 - 0.5 ** np.arange(5)])   # 0.5/(z - 0.5) step response: 0, 0.5, 0.75, ...
    np.testing.assert_allclose(res["tf.y"][:, 0], y_seq[k], atol=1e-12)
    np.testing.assert_allclose(res["ss.y"][:, 0], y_seq[k], atol=1e-12)
    np.testing.assert_allclose(res["pid.u"], np.concatenate([[0.0], 2.0 * 0.1 * np.arange(5)])[k], atol=1e-12)
    with pytest.raises(ParameterError, match="offset"):
        L.DiscreteTransferFunction([1.0], [1.0, 0.5], 0.1, offset=0.2)
    with pytest.raises(ParameterError, match="an offset needs a discrete system"):
        L.StateSpace(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), offset=0.1)


def test_dynamic_dead_zone_and_rate_limiter_squeeze_matrix_product_truth_table():
    u, lo, hi = np.array([-2.0, -0.5, 0.2, 1.5]), np.array([-1.0, -1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.1, 1.0])
    np.testing.assert_allclose(output(L.DeadZoneDynamic(shape=4), u={"u": u, "lower": lo, "upper": hi}),
                               u - np.clip(u, lo, hi), rtol=1e-15)
    m = np.arange(6.0).reshape(1, 6) - 2.0
    np.testing.assert_array_equal(output(L.Squeeze((1, 6)), u={"u": m}), m.ravel())
    a, v = np.array([[1.0, 2.0], [-3.0, 0.5]]), np.array([0.25, -4.0])
    np.testing.assert_allclose(output(L.MatrixMultiply((2, 2), (2,)), u={"u0": a, "u1": v}), a @ v, rtol=1e-15)
    np.testing.assert_allclose(output(L.MatrixMultiply((2, 2), (2, 2)), u={"u0": a, "u1": a.T}), a @ a.T, rtol=1e-15)
    table = np.array([0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0])                   # 3-input XOR, rows 000..111
    blk = L.CombinatorialLogic(table)
    for bits in np.ndindex(2, 2, 2):
        assert output(blk, u={"u": np.array(bits, dtype=float) * 2.5}) == sum(bits) % 2
    b = blocks.DiagramBuilder()
    b.add(L.Step(0.0, name="step")); b.add(L.Constant(2.0, name="up")); b.add(L.Constant(-2.0, name="lo"))
    b.add(L.RateLimiterDynamic(period=0.01, name="rl"))
    b.connect("step.y", "rl.u"); b.connect("up.y", "rl.up"); b.connect("lo.y", "rl.lo")
    res = blocks.simulate(b.build(), 1.0, solver="rk4", dt=0.01, record_dt=0.01)
    np.testing.assert_allclose(res["rl.y"], np.minimum(2.0 * res.t, 1.0), atol=1e-12)


def test_discrete_sine_memory_and_second_order_integrator():
    b = blocks.DiagramBuilder()
    b.add(L.DiscreteSine(2.0, 3.0, 0.5, 1.0, period=0.1, offset=0.05, name="ds"))
    b.add(L.ZeroOrderHold(0.1, name="zoh"))
    b.add(L.Memory(x0=-1.0, name="mem"))
    b.add(L.Constant(1.0, name="one"))
    b.add(L.SecondOrderIntegrator(x0=0.5, v0=-1.0, name="soi"))
    b.connect("ds.y", "zoh.u"); b.connect("zoh.y", "mem.u"); b.connect("one.y", "soi.u")
    d = b.build()
    for fused in (False, True):
        res = blocks.simulate(d, 1.0, solver="rk4", dt=0.05, record_dt=0.05, fused=fused)
        t = res.t
        last_hit = 0.05 + 0.1 * np.floor((t - 0.05) / 0.1 + 1e-9)
        ds = np.where(t >= 0.05 - 1e-12, 2.0 * np.sin(3.0 * last_hit + 0.5) + 1.0, 0.0)
        np.testing.assert_allclose(res["ds.y"], ds, atol=1e-12)
        samples = ds[::2]                                          # the hold's hits at 0, 0.1, ...
        np.testing.assert_allclose(res["mem.y"][::2], np.concatenate([[-1.0], samples[:-1]]), atol=1e-12)
        np.testing.assert_allclose(res["soi.x"], 0.5 - t + t ** 2 / 2, atol=1e-12)      # RK4 is exact on it
        np.testing.assert_allclose(res["soi.dx"], -1.0 + t, atol=1e-12)

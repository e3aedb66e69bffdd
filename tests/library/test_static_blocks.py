"""Memoryless blocks (dead zone, quantizer, abs, sign, friction, clamp, switch, min/max, math functions,
tables) against closed forms and scipy, each evaluated on numpy and CasADi (agreeing to 1e-14)."""

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator, interp1d

import blocks.library as L
from blocks.errors import DeclarationError, ParameterError

from .harness import output

U = np.array([-3.2, -1.0, -0.4, 0.0, 0.25, 0.75, 1.0, 2.5])


def each(block, u, port="u", **more):
    return np.array([float(output(block, u={port: v, **more})) for v in u])


def test_dead_zone_quantizer_abs_sign_friction():
    np.testing.assert_allclose(each(L.DeadZone(-0.5, 1.0), U),
                               np.where(U > 1.0, U - 1.0, np.where(U < -0.5, U + 0.5, 0.0)), atol=0)
    np.testing.assert_allclose(each(L.Quantizer(0.5), U), 0.5 * np.floor(U / 0.5 + 0.5), atol=0)
    np.testing.assert_allclose(each(L.Abs(), U), np.abs(U))
    np.testing.assert_allclose(each(L.Sign(), U), np.sign(U))
    np.testing.assert_allclose(each(L.CoulombViscousFriction(2.0, 0.5), U), 2.0 * np.sign(U) + 0.5 * U)
    v = L.DeadZone([-1.0, 0.0], [1.0, 0.5])
    np.testing.assert_allclose(output(v, u={"u": [2.0, 0.25]}), [1.0, 0.0])


def test_clamp_switch_minmax():
    c = L.Clamp()
    assert float(output(c, u={"u": 3.0, "lower": -1.0, "upper": 2.0})) == 2.0
    assert float(output(c, u={"u": -3.0, "lower": -1.0, "upper": 2.0})) == -1.0
    s = L.Switch(0.5)
    assert float(output(s, u={"u0": 1.0, "u1": 0.5, "u2": 2.0})) == 1.0      # >= threshold passes u0
    assert float(output(s, u={"u0": 1.0, "u1": 0.49, "u2": 2.0})) == 2.0
    assert float(output(L.Switch(criterion=">"), u={"u0": 1.0, "u1": 0.0, "u2": 2.0})) == 2.0
    assert float(output(L.Switch(criterion="!="), u={"u0": 1.0, "u1": -3.0, "u2": 2.0})) == 1.0
    m = L.MinMax("max", 3, shape=2)
    np.testing.assert_array_equal(output(m, u={"u0": [1, 5], "u1": [3, 2], "u2": [0, 9]}), [3, 9])
    assert float(output(L.MinMax("min", 1, shape=3), u={"u": [4.0, -2.0, 7.0]})) == -2.0
    with pytest.raises(DeclarationError, match="criterion must be one of"):
        L.Switch(criterion="<")


@pytest.mark.parametrize("fn, truth", [("sin", np.sin), ("exp", np.exp), ("tanh", np.tanh), ("atan", np.arctan),
                                       ("sinh", np.sinh), ("cosh", np.cosh), ("square", np.square),
                                       ("reciprocal", lambda a: 1 / a), ("log10", np.log10), ("sqrt", np.sqrt)])
def test_math_functions_of_one_input(fn, truth):
    u = np.array([0.3, 1.7, 2.9])
    np.testing.assert_allclose(each(L.MathFunction(fn), u), truth(u), rtol=1e-14)


def test_math_functions_of_two_inputs_and_errors():
    a, b = 1.7, -0.6
    for fn, truth in [("pow", 1.7 ** -0.6), ("atan2", np.arctan2(a, b)), ("hypot", np.hypot(a, b)),
                      ("mod", np.fmod(a, b))]:
        assert float(output(L.MathFunction(fn), u={"u0": a, "u1": b})) == pytest.approx(truth, rel=1e-14)
    with pytest.raises(DeclarationError, match="unknown function 'sine'. Did you mean one of 'sin'"):
        L.MathFunction("sine")


X = np.array([0.0, 0.5, 1.5, 2.0, 3.5])
Y = np.array([1.0, -0.5, 2.0, 2.5, 0.0])
Q = np.array([-1.0, 0.0, 0.2, 0.5, 1.0, 1.49, 2.7, 3.5, 4.2])


@pytest.mark.parametrize("method", ["linear", "nearest", "cubic"])
@pytest.mark.parametrize("extrapolation", ["clip", "extrapolate"])
def test_lookup_1d_matches_scipy_interp1d(method, extrapolation):
    t = L.LookupTable1D(X, Y, method, extrapolation)
    got = each(t, Q)
    q = np.clip(Q, X[0], X[-1]) if extrapolation == "clip" or method == "nearest" else Q
    truth = interp1d(X, Y, kind=method, fill_value="extrapolate")(q)
    np.testing.assert_allclose(got, truth, atol=1e-12)
    # table values are a parameter: the override changes the curve
    assert float(output(t, u={"u": 1.0}, p={"y": 2 * Y})) == pytest.approx(2 * interp1d(X, Y, kind=method)(1.0),
                                                                          abs=1e-12)


def test_lookup_1d_vector_input_and_errors():
    t = L.LookupTable1D(X, Y, shape=3)
    np.testing.assert_allclose(output(t, u={"u": [0.2, 1.0, 3.0]}), np.interp([0.2, 1.0, 3.0], X, Y))
    with pytest.raises(ParameterError, match=r"x must be strictly increasing, but x\[1\] = 2.0 >= x\[2\] = 1.0"):
        L.LookupTable1D([0, 2, 1], [0, 1, 2])
    with pytest.raises(ParameterError, match="one value per breakpoint"):
        L.LookupTable1D([0, 1, 2], [0, 1])
    with pytest.raises(DeclarationError, match="method must be one of"):
        L.LookupTable1D([0, 1], [0, 1], method="spline")


@pytest.mark.parametrize("method", ["linear", "nearest"])
@pytest.mark.parametrize("extrapolation", ["clip", "extrapolate"])
def test_lookup_2d_matches_regular_grid_interpolator(method, extrapolation):
    x0, x1 = np.array([0.0, 1.0, 2.5]), np.array([-1.0, 0.0, 0.5, 2.0])
    T = np.array([[1.0, 2.0, -1.0, 0.5], [0.0, 3.0, 1.0, 1.0], [2.0, -2.0, 0.0, 4.0]])
    blk = L.LookupTable2D(x0, x1, T, method, extrapolation)
    rgi = RegularGridInterpolator((x0, x1), T, method=method, bounds_error=False, fill_value=None)
    pts = [(0.3, -0.7), (1.9, 0.25), (2.5, 2.0), (-0.5, 3.0), (3.0, -2.0), (1.0, 0.0), (0.6, 1.1)]
    for a, b in pts:
        q = (np.clip(a, 0, 2.5), np.clip(b, -1, 2)) if extrapolation == "clip" or method == "nearest" else (a, b)
        assert float(output(blk, u={"u0": a, "u1": b})) == pytest.approx(float(rgi([q])[0]), abs=1e-12), (a, b)


def test_from_data_linear_hold_and_csv(tmp_path):
    from .harness import evaluate
    t = np.array([0.0, 1.0, 2.5, 4.0])
    v = np.array([[0.0, 1.0], [2.0, 0.0], [1.0, 1.0], [3.0, -1.0]])
    lin = L.FromData(t, v)
    hold = L.FromData(t, v, method="hold")
    ext = L.FromData(t, v[:, 0], after="extrapolate")
    for s in [-1.0, 0.0, 0.4, 1.0, 2.0, 2.5, 3.9, 5.0]:
        fn = lambda b: evaluate(b, b.output_ports["y"].calc, t=s)
        np.testing.assert_allclose(fn(lin), [np.interp(s, t, v[:, 0]), np.interp(s, t, v[:, 1])], atol=1e-14)
        np.testing.assert_allclose(fn(hold), v[max(0, np.searchsorted(t, s, side="right") - 1)], atol=0)
        truth = interp1d(t, v[:, 0], fill_value="extrapolate")(max(s, 0.0))
        assert float(fn(ext)) == pytest.approx(float(truth), abs=1e-14)
    path = tmp_path / "data.csv"
    path.write_text("t,a,b\n0,0,1\n1,2,0\n2.5,1,1\n4,3,-1\n")
    c = L.FromData.from_csv(path, columns=["b"], name="rec")
    np.testing.assert_allclose(c.values, v[:, 1])
    with pytest.raises(ParameterError, match="no column 'c'.*columns: t, a, b"):
        L.FromData.from_csv(path, columns=["c"])
    with pytest.raises(ParameterError, match="cannot read the file"):
        L.FromData.from_csv(tmp_path / "missing.csv")

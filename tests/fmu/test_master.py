"""The co-simulation master (fmu.cosimulate) on the two-mass oscillator benchmark.

The two subsystems are exported as FMUs from native diagrams (tests/fmu/_two_mass.py; subsystem 1 as
FMI 2.0, subsystem 2 as FMI 3.0, so one run couples both versions). The truth is the monolithic
native diagram (checked against ``expm(A t) x0``). Co-simulation theory: with inputs held constant
over a step both Jacobi and Gauss-Seidel converge with order 1 in the communication step, with
linear extrapolation (interpolation for Gauss-Seidel) with order 2.
"""

from __future__ import annotations

import numpy as np
import pytest

import blocks
import fmu
from blocks.errors import AlgebraicLoopError, UnknownKeywordError

import _two_mass as tm

INTERNAL = 1e-3   # the FMUs' internal RK4 step: its error (~1e-9) is far below the coupling error measured


@pytest.fixture(scope="module")
def two_mass_fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("two_mass")
    return (fmu.export_fmu(tm.mass1_diagram(), root / "mass1.fmu", fmi_version=2, step=INTERNAL),
            fmu.export_fmu(tm.mass2_diagram(), root / "mass2.fmu", fmi_version=3, step=INTERNAL))


def cosim_diagram(paths, h1, h2=None):
    b = blocks.DiagramBuilder("cosim")
    b.add(fmu.FMUBlock(paths[0], step=h1, name="mass1"))
    b.add(fmu.FMUBlock(paths[1], step=h2 or h1, name="mass2"))
    b.connect("mass1.xv1", "mass2.xv1")
    b.connect("mass2.F", "mass1.F")
    return b.build()


@pytest.fixture(scope="module")
def reference():
    """The monolithic native diagram (RK45 at rtol 1e-12) at 1 ms samples to 1 s, as a function of time."""
    res = blocks.simulate(tm.monolithic_diagram(), 1.0, solver="rk45", rtol=1e-12, atol=1e-14, record_dt=1e-3,
                          record_states=True)
    x = res.x      # (x1, v1, x2, v2)
    assert np.max(np.abs(x - tm.exact(res.t))) < 1e-9       # the native reference is the exact solution
    return lambda t: np.array([x[int(round(s / 1e-3))] for s in t])


def _error(res, reference):
    return float(np.max(np.abs(res["mass1.xv1"] - reference(res.t)[:, :2])))


def _slope(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


HS = (0.02, 0.01, 0.005)


@pytest.mark.parametrize("order,extrapolation,expected", [
    ("jacobi", "constant", 1), ("gauss_seidel", "constant", 1),
    ("jacobi", "linear", 2), ("gauss_seidel", "linear", 2)])
def test_convergence_order(two_mass_fmus, reference, order, extrapolation, expected):
    errs = []
    for h in HS:
        res = fmu.cosimulate(cosim_diagram(two_mass_fmus, h), 1.0, cosim_order=order, extrapolation=extrapolation)
        assert res.t[-1] == pytest.approx(1.0) and len(res.t) == round(1.0 / h) + 1
        assert res.solver["cosim_order"] == order
        errs.append(_error(res, reference))
    slope = _slope(HS, errs)
    print(f"{order}, {extrapolation}: max |x1, v1 - monolithic| = "
          + ", ".join(f"{e:.2e} (h = {h:g})" for h, e in zip(HS, errs)) + f"; slope {slope:.2f}")
    assert abs(slope - expected) < 0.2
    assert errs[-1] < (0.1 if expected == 1 else 5e-3)


def test_multirate_holds_the_slow_fmu_and_steps_the_fast_one_twice(two_mass_fmus):
    """mass2 at twice mass1's step, inputs held: mass1 steps twice with mass2's held force (the same as one
    step of 2h, the system is linear) and mass2 reads x1 at its own points: the coarse single-rate run."""
    fine = fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01, 0.02), 1.0)
    assert fine.stats["do_steps"] == {"mass1": 100, "mass2": 50}
    assert np.allclose(fine.t, np.arange(101) * 0.01)
    coarse = fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.02), 1.0)
    assert np.max(np.abs(fine["mass1.xv1"][::2] - coarse["mass1.xv1"])) < 1e-10
    assert np.max(np.abs(fine["mass2.F"][::2] - coarse["mass2.F"])) < 1e-9
    f = fine["mass2.F"][:, 0]
    assert np.array_equal(f[1::2], f[0:-1:2])      # mass2's output is held between its points


def test_multirate_gauss_seidel_interpolates_the_slow_fmu(two_mass_fmus, reference):
    """mass1 at 2h first, mass2 at h interpolating x1 (linear): more accurate than both at 2h, less than both at h."""
    def err(h1, h2):
        res = fmu.cosimulate(cosim_diagram(two_mass_fmus, h1, h2), 1.0, cosim_order="gauss_seidel",
                             extrapolation="linear")
        return float(np.max(np.abs(res["mass1.xv1"][::2] - reference(res.t[::2])[:, :2])))

    fine, mixed, coarse = err(0.01, 0.01), err(0.02, 0.01), err(0.02, 0.02)
    print(f"Gauss-Seidel, linear: error {fine:.2e} (both 10 ms), {mixed:.2e} (mass1 20 ms, mass2 10 ms), "
          f"{coarse:.2e} (both 20 ms)")
    assert fine < mixed < coarse


def test_slow_output_is_held_between_its_communication_points(two_mass_fmus):
    res = fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01, 0.03), 0.3)
    f = res["mass2.F"][:, 0]
    assert np.array_equal(f[1::3], f[0:-1:3]) and np.array_equal(f[2::3], f[0:-1:3])
    assert np.all(np.diff(f[0::3]) != 0)


def test_jacobi_without_feedthrough_is_the_engine_loop(two_mass_fmus):
    """mass1 alone around a native Gain (no FMU feedthrough): the master equals blocks.simulate's Jacobi loop."""
    from blocks import library as L

    def loop():
        b = blocks.DiagramBuilder()
        b.add(fmu.FMUBlock(two_mass_fmus[0], step=0.01, name="mass1"))
        b.add(L.Gain(np.array([[-5.0, -0.5]]), name="k"))
        b.connect("mass1.xv1", "k.u")
        b.connect("k.y", "mass1.F")
        return b.build()

    res = fmu.cosimulate(loop(), 0.5)
    eng = blocks.simulate(loop(), 0.5, solver="rk4", dt=0.01, record=["mass1.xv1", "k.y"])
    assert np.allclose(res.t, eng.t)
    assert np.max(np.abs(res["mass1.xv1"] - eng["mass1.xv1"])) < 1e-12
    assert np.max(np.abs(res["k.y"] - eng["k.y"])) < 1e-12


def test_native_block_wired_directly_between_fmus(two_mass_fmus):
    """mass1 as an FMU, mass2 as a native block (integrated by the engine) in the same diagram."""
    for order in ("jacobi", "gauss_seidel"):
        b = blocks.DiagramBuilder()
        b.add(fmu.FMUBlock(two_mass_fmus[0], step=0.01, name="mass1"))
        b.add(tm.mass2_block("mass2"))
        b.connect("mass1.xv1", "mass2.u")
        b.connect("mass2.y", "mass1.F")
        res = fmu.cosimulate(b.build(), 1.0, cosim_order=order)
        both = fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01), 1.0, cosim_order=order)
        diff = np.max(np.abs(res["mass1.xv1"] - both["mass1.xv1"]))
        print(f"{order}: native mass2 vs FMU mass2: {diff:.1e}")
        assert diff < 1e-9      # both integrate with RK4 at 1 ms between the same communication points
        assert np.max(np.abs(res["mass2.y"] - both["mass2.F"])) < 1e-8


def test_bad_settings_are_typed_errors(two_mass_fmus):
    d = cosim_diagram(two_mass_fmus, 0.01)
    with pytest.raises(fmu.CosimError, match="gauss_seidel"):
        fmu.cosimulate(d, 1.0, cosim_order="gauss-seidel")
    with pytest.raises(fmu.CosimError, match="mass1.F"):
        fmu.cosimulate(d, 1.0, extrapolation={"mass1.f": "linear"})
    with pytest.raises(fmu.CosimError, match="'linear'"):
        fmu.cosimulate(d, 1.0, extrapolation="quadratic")
    with pytest.raises(fmu.CosimError, match="mass3"):
        fmu.cosimulate(d, 1.0, cosim_order=["mass1", "mass3"])
    with pytest.raises(UnknownKeywordError, match="cosim_order"):
        fmu.cosimulate(d, 1.0, order="jacobi")
    with pytest.raises(fmu.CosimError, match="multiple") as exc:
        fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01, 0.015), 0.3)
    assert exc.value.block == "mass2"
    with pytest.raises(fmu.CosimError, match="t_final"):
        fmu.cosimulate(d, 0.015)


# --------------------------------------------------------------------------- algebraic loops between FMUs
LOOP_A, LOOP_B = 0.5, -0.8     # feedthrough gains of the two lags: loop gain a b = -0.4


def _lag(name, pole, d):
    """x' = -pole x + u, y = x + d u (direct feedthrough), x(0) = 1."""
    import control as ct
    from blocks import library as L
    b = blocks.DiagramBuilder(name)
    b.add(L.StateSpace(ct.ss([[-pole]], [[1.0]], [[1.0]], [[d]]), x0=[1.0], name="s"))
    b.export_input("s.u", name="u")
    b.export_output("s.y", name="y")
    return b.build()


@pytest.fixture(scope="module")
def lag_fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("lags")
    return (fmu.export_fmu(_lag("lagA", 1.0, LOOP_A), root / "lagA.fmu", fmi_version=2, step=1e-4),
            fmu.export_fmu(_lag("lagB", 2.0, LOOP_B), root / "lagB.fmu", fmi_version=3, step=1e-4))


def _loop_diagram(paths, h):
    b = blocks.DiagramBuilder("loop")
    b.add(fmu.FMUBlock(paths[0], step=h, name="A"))
    b.add(fmu.FMUBlock(paths[1], step=h, name="B"))
    b.connect("A.y", "B.u")
    b.connect("B.y", "A.u")
    return b.build()


def _loop_exact(t):
    """The loop solved by hand: y_A = (x_A + a x_B) / (1 - a b), y_B = (x_B + b x_A) / (1 - a b)."""
    from scipy.linalg import expm
    a, b = LOOP_A, LOOP_B
    s = 1.0 / (1.0 - a * b)
    out = np.array([[1.0, a], [b, 1.0]]) * s            # (y_A, y_B) = out @ (x_A, x_B)
    dyn = np.diag([-1.0, -2.0]) + np.array([[0.0, 1.0], [1.0, 0.0]]) @ out
    x = np.array([expm(dyn * ti) @ np.ones(2) for ti in t])
    return x @ out.T


def test_algebraic_loop_between_fmus_is_iterated_to_the_exact_coupling(lag_fmus):
    errs = []
    for h in (0.04, 0.02, 0.01):
        res = fmu.cosimulate(_loop_diagram(lag_fmus, h), 1.0, cosim_order="jacobi")
        y = np.hstack([res["A.y"], res["B.y"]])
        errs.append(float(np.max(np.abs(y - _loop_exact(res.t)))))
        assert res.stats["loop_sweeps"] >= len(res.t)     # one loop solve (a few sweeps) per communication point
    assert abs(y[0, 0] - _loop_exact([0.0])[0, 0]) < 1e-9  # at t0 the loop holds exactly
    slope = _slope((0.04, 0.02, 0.01), errs)
    print(f"FMU loop, Jacobi: error {', '.join(f'{e:.2e}' for e in errs)}; slope {slope:.2f}")
    assert abs(slope - 1) < 0.2 and errs[-1] < 1e-2


def test_algebraic_loop_is_named_when_not_to_be_solved(lag_fmus):
    with pytest.raises(fmu.CosimLoopError) as exc:
        fmu.cosimulate(_loop_diagram(lag_fmus, 0.01), 1.0, algebraic_loops="error")
    assert isinstance(exc.value, AlgebraicLoopError)
    assert exc.value.loop in (["A.y", "B.u", "B.y", "A.u", "A.y"], ["B.y", "A.u", "A.y", "B.u", "B.y"])
    assert "A.y -> B.u -> B.y -> A.u -> A.y" in str(exc.value) or "B.y -> A.u -> A.y -> B.u -> B.y" in str(exc.value)


def test_diverging_loop_is_a_typed_error(lag_fmus):
    d = _loop_diagram(lag_fmus, 0.01)
    shape = d.children["A"].parameters["s_D"].default.shape
    with pytest.raises(fmu.CosimLoopError, match="did not converge") as exc:
        fmu.cosimulate(d, 1.0, params={"A.s_D": np.full(shape, 2.0)})      # loop gain -1.6
    assert exc.value.time == 0.0 and exc.value.residual > 1e-3


# --------------------------------------------------------------------------- step-size control with rollback
def test_step_control_reaches_the_tolerance_in_fewer_steps_than_the_fixed_step(two_mass_fmus):
    """Linear extrapolation, error from the extrapolation (rejected steps rolled back with getFMUstate /
    setFMUstate): against the exact solution, better than a fixed step with as many doSteps (rejected ones
    counted), so the fixed step needs more steps for the same error."""
    t_final = 2.0
    ctl = fmu.StepControl(rtol=1e-3, atol=1e-3)
    res = fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01), t_final, extrapolation="linear", step_control=ctl)
    cost = res.stats["do_steps"]["mass1"]
    assert cost == res.stats["steps"] + res.stats["rejected"] and res.stats["rejected"] > 0
    assert res.t[-1] == pytest.approx(t_final) and np.ptp(np.diff(res.t)) > 1e-3      # the step varied
    err = float(np.max(np.abs(res["mass1.xv1"] - tm.exact(res.t)[:, :2])))
    fixed = fmu.cosimulate(cosim_diagram(two_mass_fmus, t_final / cost), t_final, extrapolation="linear")
    err_fixed = float(np.max(np.abs(fixed["mass1.xv1"] - tm.exact(fixed.t)[:, :2])))
    print(f"step control: {res.stats['steps']} steps + {res.stats['rejected']} rejected, error {err:.2e}; "
          f"fixed step {t_final / cost:.2e} s ({cost} steps): error {err_fixed:.2e}")
    assert err < err_fixed


def test_step_control_that_cannot_meet_its_tolerance_stops_with_the_result(two_mass_fmus):
    ctl = fmu.StepControl(rtol=1e-12, atol=1e-12, h_min=1e-3, initial=1e-2)
    with pytest.raises(fmu.CosimStepError, match="h_min") as exc:
        fmu.cosimulate(cosim_diagram(two_mass_fmus, 0.01), 1.0, step_control=ctl)
    assert exc.value.time == 0.0 and exc.value.result.t[0] == 0.0
    with pytest.raises(fmu.CosimError, match="estimate"):
        fmu.StepControl(estimate="richardson")

"""A diagram with a Saturation in a loop exported as an FMU (co-simulation and model exchange), run by FMPy,
against the native engine. Its witness events 'lower'/'upper' share their names with its parameters; the
event indicators take the suffix '_guard'."""

from __future__ import annotations

import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L

T_END, H_OUT = 4.0, 0.01


def saturated_loop() -> blocks.Diagram:
    """``x' = sat(3 sin(2 t) - x, -1, 1)``: the limits are reached and left twice a period."""
    b = blocks.DiagramBuilder("satloop")
    b.add(L.Sine(3.0, 2.0, name="r"))
    b.add(L.Sum("+-", name="e"))
    b.add(L.Saturation(-1.0, 1.0, name="sat"))
    b.add(L.Integrator(name="x"))
    b.connect("r.y", "e.u0"); b.connect("x.y", "e.u1"); b.connect("e.y", "sat.u"); b.connect("sat.y", "x.u")
    b.export_output("x.y", "y")
    return b.build()


def test_the_event_indicators_do_not_take_the_parameters_names():
    model = fmu.SymbolicModel.from_diagram(saturated_loop())
    assert set(model.events) == {"sat.lower_guard", "sat.upper_guard"}
    assert {"sat.lower", "sat.upper"} <= {p.name for p in model.parameters}


@pytest.mark.parametrize("version", [2, 3])
def test_cosimulation_fmu_run_by_fmpy_equals_the_native_fixed_step_run(tmp_path, version):
    from fmpy import simulate_fmu
    d = saturated_loop()
    path = fmu.export_fmu(d, tmp_path / "sat.fmu", fmi_version=version, step=1e-3)
    out = simulate_fmu(str(path), stop_time=T_END, output_interval=H_OUT, output=["y"])
    native = blocks.simulate(d, T_END, solver="rk4", dt=1e-3, record=["y"], record_dt=H_OUT)
    assert len(out) == len(native.t)
    np.testing.assert_allclose(out["y"], native["y"], rtol=0, atol=1e-12)
    # the limits were reached: the loop ran on all three pieces
    assert np.ptp(np.diff(native["y"]) / H_OUT) > 1.9


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_fmu_run_by_fmpy_equals_the_native_adaptive_run(tmp_path, version):
    from fmpy import simulate_fmu
    d = saturated_loop()
    path = fmu.export_fmu(d, tmp_path / "sat_me.fmu", fmi_version=version, kind="me")
    out = simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=T_END, output_interval=H_OUT,
                       output=["y"], relative_tolerance=1e-9)
    native = blocks.simulate(d, T_END, solver="rk45", rtol=1e-10, atol=1e-12, record=["y"], record_dt=H_OUT)
    y = np.interp(native.t, out["time"], out["y"])
    np.testing.assert_allclose(y, native["y"], rtol=0, atol=1e-6)

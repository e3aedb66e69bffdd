"""Model-exchange export (``fmu.export_fmu(..., kind="me")``): the two-link arm and the arm pressing on
the wall (a witness event, exported as an event indicator), FMI 2 and 3, against the checkers and
against the native engine."""

from __future__ import annotations

import ctypes
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blocks
import fmu
from bfnn_blocks.cli.export_fmu import arm_diagram

from test_export_events import TAU, wall_diagram

FMUTOOL = str(Path(sys.executable).parent / "fmutool")
F_E = np.array([5.0, -3.0])  # constant contact force of the free arm [N]
H_OUT = 0.01
#: diagram, its constant inputs, the horizon [s] of the comparison
CASES = {"arm": (arm_diagram, {"tau_x": TAU, "f_e": F_E}, 1.0),
         "wall": (wall_diagram, {"tau_x": TAU}, 0.6)}


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory):
    """{(case, FMI version): path} of the model-exchange FMUs."""
    root = tmp_path_factory.mktemp("me")
    return {(case, v): fmu.export_fmu(make(), root / f"{case}{v}.fmu", fmi_version=v, kind="me")
            for case, (make, _, _) in CASES.items() for v in (2, 3)}


KEYS = [(case, v) for case in CASES for v in (2, 3)]
IDS = [f"{case}-fmi{v}" for case, v in KEYS]


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_validate_fmu_reports_no_problem(me_fmus, key):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(me_fmus[key])) == []


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_fmutool_check_compliant(me_fmus, key):
    proc = subprocess.run([FMUTOOL, "-input", str(me_fmus[key]), "-check"], capture_output=True, text=True,
                          timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert f"compliant with FMI-{key[1]}.0" in out and f"No semantic error against the FMI-{key[1]}" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_model_description_declares_states_derivatives_indicators_and_their_dependencies(me_fmus, key):
    from fmpy import read_model_description

    md = read_model_description(me_fmus[key])
    assert md.modelExchange is not None and md.coSimulation is None
    assert md.numberOfEventIndicators == (1 if key[0] == "wall" else 0)
    names = {v.valueReference: v.name for v in md.modelVariables}
    der = {names[d.variable.valueReference]: sorted(names[x.valueReference] for x in d.dependencies)
           for d in md.derivatives}
    assert sorted(der) == [f"der(arm.x[{i}])" for i in range(4)]
    assert der["der(arm.x[0])"] == ["arm.x[2]"]  # dq1/dt = qdot1 only: sparsity, not a dense block
    force = ["tau_x[0]", "tau_x[1]"] + (["f_e[0]", "f_e[1]"] if key[0] == "arm" else [])
    assert set(force) <= set(der["der(arm.x[2])"])
    outputs = {names[o.variable.valueReference]: [names[x.valueReference] for x in o.dependencies]
               for o in md.outputs}
    assert not any(n.startswith("tau_x") for n in outputs["x[0]"])  # the tip position has no feedthrough
    if key[0] == "wall" and key[1] == 3:
        assert [names[e.variable.valueReference] for e in md.eventIndicators] == ["wall.contact"]


def _grid_rows(res, t):
    """Rows of an FMPy result at the output grid t (after an event at a grid point: the last row)."""
    return [np.flatnonzero(np.isclose(res["time"], tk, rtol=0, atol=1e-12))[-1] for tk in t]


@pytest.mark.parametrize("key", KEYS, ids=IDS)
def test_fmpy_cvode_equals_the_native_engine(me_fmus, key):
    """FMPy integrates the FMU with CVode (relative tolerance 1e-10); the native engine runs the diagram
    with rk45 at 1e-13. The difference is CVode's tolerance (1e-12 gives 2e-10); the wall's contact
    times come out of FMPy's event indicator handling equal to the native located events."""
    from fmpy import simulate_fmu

    make, inputs, t_end = CASES[key[0]]
    start = {f"{k}[{i}]": float(v[i]) for k, v in inputs.items() for i in range(2)}
    outputs = ["x[0]", "x[1]"]
    res = simulate_fmu(str(me_fmus[key]), stop_time=t_end, output_interval=H_OUT, fmi_type="ModelExchange",
                       solver="CVode", relative_tolerance=1e-10, start_values=start, output=outputs)
    native = blocks.simulate(make(), t_end, solver="rk45", rtol=1e-13, atol=1e-14, inputs=inputs, record=["x"],
                             record_dt=H_OUT)
    got = np.column_stack([res[n] for n in outputs])[_grid_rows(res, native.t)]
    err = np.max(np.abs(got - native["x"]))
    print(f"{key}: FMPy CVode (ME) vs native rk45 over [0, {t_end}] s: {err:.1e}")
    assert err <= 1e-8 and np.ptp(native["x"][:, 0]) > 0.05
    grid = np.round(native.t / H_OUT)
    extra = np.unique([t for t in res["time"] if not np.isclose(t / H_OUT, np.round(t / H_OUT), atol=1e-9, rtol=0)])
    located = np.array([e.time for e in native.events])
    assert len(grid) and extra.size == located.size == (3 if key[0] == "wall" else 0)
    if located.size:
        gap = np.max(np.abs(extra - located))
        print(f"{key}: contact times FMPy vs native: {gap:.1e} s")
        assert gap <= 1e-8


@pytest.mark.parametrize("version", [2, 3])
def test_me_calls_out_of_their_mode_are_errors_and_cs_is_refused(me_fmus, version):
    """A model-exchange-only FMU cannot be instantiated for co-simulation; fmi3DoStep on an ME instance
    is refused by the state table."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model

    path = me_fmus[("wall", version)]
    md = read_model_description(path)
    from fmpy import extract
    unzip = extract(str(path))
    ident = md.modelExchange.modelIdentifier
    messages = []
    if version == 2:  # own callbacks: the refusal is logged through them
        from fmpy.fmi2 import (calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, st, cat, msg: messages.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        with pytest.raises(Exception):
            FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident).instantiate(callbacks=cb)
        assert any("Model Exchange only" in m for m in messages), messages
        m = FMU2Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident)
        m.instantiate(callbacks=cb)
        m.setupExperiment(startTime=0.0)
        m.enterInitializationMode()
    else:
        m = FMU3Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident)
        m.instantiate(logMessage=lambda env, st, cat, msg: messages.append(msg.decode()))
        m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    z = (ctypes.c_double * 1)()
    get = m.dll.fmi2GetEventIndicators if version == 2 else m.dll.fmi3GetEventIndicators
    get.argtypes, get.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t], ctypes.c_int
    assert get(m.component, z, 1) == 0 and z[0] == pytest.approx(0.75131011 - 0.7713, abs=1e-6)
    raw = m.dll.fmi2SetContinuousStates if version == 2 else m.dll.fmi3SetContinuousStates
    raw.argtypes, raw.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t], ctypes.c_int
    x = (ctypes.c_double * 4)(0.0, 0.0, 0.0, 0.0)
    assert raw(m.component, x, 4) == 3  # Event Mode: states are set in Continuous-Time Mode only
    assert "must not be called in state Event Mode" in messages[-1]
    m.freeInstance()
    import shutil
    shutil.rmtree(unzip, ignore_errors=True)

"""An exported FMU of a sampled-data loop gives the samples of the loop.

The loop is ``r -> (r - y) -> ZeroOrderHold(10 ms) -> discrete PI (tustin, D != 0) -> continuous plant``,
exported whole with :func:`fmu.export_fmu` (the hold and the controller are discrete state of the FMU,
updated at their hits inside ``doStep``) and run by FMPy's ``simulate_fmu``. At every communication
point its plant output equals python-control's discrete closed loop (``feedback`` of the c2d plant and
the controller) and the interpreted engine's run to 1e-12; a two-rate loop (filter at 2 ms) and an FMU
state saved and restored between hits give the same samples too.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L
from fmu.export.errors import InvalidModelError

TS = 0.01
PLANT = ct.tf([1.0], [1.0, 3.0, 2.0])
PI = ct.c2d(ct.tf([2.0, 1.0], [1.0, 0.0]), TS, "tustin")             # 2 + 1/s, D = 2.005
FILTER = ct.c2d(ct.tf([1.0], [0.02, 1.0]), TS / 5, "tustin")         # low-pass at 2 ms, D != 0
N = 150


def _loop(filt=False):
    b = blocks.DiagramBuilder()
    b.add(L.Constant([1.0], name="r"))
    b.add(L.Sum("+-", shape=(1,), name="e"))
    b.add(L.ZeroOrderHold(TS, shape=(1,), name="zoh"))
    b.add(L.TransferFunction(PI, name="ctrl"))
    b.add(L.TransferFunction(PLANT, name="plant"))
    wires = [("r.y", "e.u0"), ("e.y", "zoh.u"), ("zoh.y", "ctrl.u"), ("ctrl.y", "plant.u")]
    if filt:
        b.add(L.ZeroOrderHold(TS / 5, shape=(1,), name="adc"))
        b.add(L.TransferFunction(FILTER, name="filt"))
        wires += [("plant.y", "adc.u"), ("adc.y", "filt.u"), ("filt.y", "e.u1")]
    else:
        wires += [("plant.y", "e.u1")]
    for a, c in wires:
        b.connect(a, c)
    b.export_output("plant.y", name="y")
    return b.build()


def _truth(n):
    cl = ct.feedback(ct.series(ct.ss(PI), ct.c2d(ct.ss(PLANT), TS, "zoh")), 1)
    return ct.forced_response(cl, np.arange(n + 1) * TS, np.ones(n + 1)).outputs


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("sampled")
    out = {}
    for key, d, kw in (("fmi2", _loop(), dict(fmi_version=2)), ("fmi3", _loop(), dict(fmi_version=3)),
                       ("two_rate", _loop(filt=True), dict(fmi_version=2))):
        out[key] = fmu.export_fmu(d, root / f"loop_{key}.fmu", step=1e-3, default_experiment=(0.0, N * TS, TS),
                                  **kw)
    return out


def _output(res):
    names = [n for n in res.dtype.names if n != "time"]
    assert len(names) == 1, names
    return res[names[0]]


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_fmu_of_the_loop_gives_the_discrete_closed_loop(fmus, key):
    from fmpy import simulate_fmu
    res = simulate_fmu(str(fmus[key]), stop_time=N * TS, output_interval=TS)
    np.testing.assert_allclose(res["time"], np.arange(N + 1) * TS, rtol=0, atol=1e-12)
    y = _output(res)
    truth = _truth(N)
    assert np.ptp(truth) > 0.5  # the loop moves
    np.testing.assert_allclose(y, truth, rtol=0, atol=1e-12)
    native = blocks.simulate(_loop(), N * TS, dt=1e-3, record=["y"], record_dt=TS)
    np.testing.assert_allclose(y, native["y"][:, 0], rtol=0, atol=1e-12)


def test_fmu_of_the_two_rate_loop_equals_the_interpreted_run(fmus):
    from fmpy import simulate_fmu
    h = TS / 5
    res = simulate_fmu(str(fmus["two_rate"]), stop_time=N * TS, output_interval=h)
    native = blocks.simulate(_loop(filt=True), N * TS, dt=1e-3, record=["y"], record_dt=h)
    assert len(res) == len(native.t)
    np.testing.assert_allclose(_output(res), native["y"][:, 0], rtol=0, atol=1e-12)


def test_the_discrete_state_is_part_of_the_fmu_state(fmus):
    # save between hits, run on, restore, run again: the same samples (held outputs and controller state)
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = str(fmus["fmi2"])
    md = read_model_description(path)
    y_vr = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="a")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    t, h = 0.0, 0.005  # communication points between the controller's hits too
    for _ in range(7):
        s.doStep(t, h)
        t += h
    saved, t_saved = s.getFMUstate(), t
    first = []
    for _ in range(10):
        s.doStep(t, h)
        t += h
        first.append(s.getReal(y_vr)[0])
    s.setFMUstate(saved)
    t = t_saved
    again = []
    for _ in range(10):
        s.doStep(t, h)
        t += h
        again.append(s.getReal(y_vr)[0])
    s.freeFMUstate(saved)
    s.terminate()
    s.freeInstance()
    assert again == first
    np.testing.assert_allclose(first[0::2], _truth(N)[4:9], rtol=0, atol=1e-12)  # t = 0.04, 0.05, ...
    assert first[1] != first[0]  # between hits the plant moves on


def test_model_exchange_of_a_sampled_data_loop_is_refused(tmp_path):
    with pytest.raises(InvalidModelError, match="discrete"):
        fmu.export_fmu(_loop(), tmp_path / "me.fmu", kind="me")


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_the_fmu_passes_the_validators(fmus, key):
    import subprocess
    import sys
    from pathlib import Path
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmus[key])) == []
    proc = subprocess.run([str(Path(sys.executable).parent / "fmutool"), "-input", str(fmus[key]), "-check"],
                          capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "No semantic error" in out, out
    import zipfile
    src = Path(str(fmus[key]) + ".src")
    with zipfile.ZipFile(fmus[key]) as zf:
        zf.extractall(src)
    for name in ("core.c", "step.c", "state.c", f"fmi{key[3]}.c"):  # the discrete parts compile cleanly too
        proc = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC", "-I",
                               str(src / "sources"), "-c", str(src / "sources" / name), "-o", "/dev/null"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    discrete = [v for v in read_model_description(str(fmus[key])).modelVariables if v.variability == "discrete"]
    # the hold's and the controller's held outputs and the controller's state (tustin PI: one)
    assert {v.causality for v in discrete} == {"local"} and len(discrete) == 3, [v.name for v in discrete]

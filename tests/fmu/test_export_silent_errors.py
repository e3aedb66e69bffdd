"""Calls that used to return OK with a wrong result, each now right or refused with a message.

* A sampled-data FMU started at a large absolute time (1e6 s, 1e7 s, a year of 3.15e7 s) gives the
  samples of the run started at 0 to 1e-9: the hits of its timers are counted as integers, so the
  tolerance that decides "this communication point is a hit" no longer grows with the absolute time
  (it reached the 10 ms period at 1e7 s and the controller then updated at every other point).
* The discrete states (``ctrl.z[0]``, declared ``initial="exact"``) can be set before initialization,
  as FMPy's ``start_values`` does, and the run starts from that value.
* A negative or zero tolerance, an FMU state of a different FMU, and a doStep that would take more
  internal steps than its documented bound are refused with a message naming the cause.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import fmu

sys.path.insert(0, str(Path(__file__).parent))
from test_export_sampled_data import N, TS, _loop, _truth  # noqa: E402


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    root = tmp_path_factory.mktemp("silent")
    return {v: str(fmu.export_fmu(_loop(), root / f"loop{v}.fmu", step=1e-3, default_experiment=(0.0, N * TS, TS),
                                  fmi_version=v)) for v in (2, 3)}


def _slave(path, name="s"):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(path)
    cls = FMU2Slave if md.fmiVersion.startswith("2") else FMU3Slave
    s = cls(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name)
    from _models import instantiate
    instantiate(s)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return s, vrs, md.fmiVersion.startswith("2")


def _init(s, fmi2, t0, tolerance=None, start=None, vrs=None):
    if fmi2:
        s.setupExperiment(tolerance=tolerance, startTime=t0)
        s.enterInitializationMode()
    else:
        s.enterInitializationMode(tolerance=tolerance, startTime=t0)
    for name, value in (start or {}).items():
        (s.setReal if fmi2 else s.setFloat64)([vrs[name]], [value])
    s.exitInitializationMode()


def _run(path, t0, n=N, h=TS):
    s, vrs, fmi2 = _slave(path)
    _init(s, fmi2, t0)
    get = s.getReal if fmi2 else s.getFloat64
    y = [get([vrs["y[0]"]])[0]]
    for k in range(n):
        s.doStep(t0 + k * h, h)  # communication points as an importer computes them
        y.append(get([vrs["y[0]"]])[0])
    s.terminate()
    s.freeInstance()
    return np.array(y)


@pytest.mark.parametrize("t0", [1e6, 1e7, 3.15e7])
@pytest.mark.parametrize("version", [2, 3])
def test_a_large_start_time_gives_the_samples_of_the_run_started_at_zero(loops, version, t0):
    y0 = _run(loops[version], 0.0)
    np.testing.assert_allclose(y0, _truth(N), rtol=0, atol=1e-12)
    np.testing.assert_allclose(_run(loops[version], t0), y0, rtol=0, atol=1e-9)


def test_communication_points_between_the_hits_at_a_large_start_time(loops):
    # half-period communication steps: every other point is a hit, at 3.15e7 s as at 0
    y0 = _run(loops[2], 0.0, n=2 * N, h=TS / 2)
    np.testing.assert_allclose(y0[::2], _truth(N), rtol=0, atol=1e-12)
    np.testing.assert_allclose(_run(loops[2], 3.15e7, n=2 * N, h=TS / 2), y0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_start_values_set_a_discrete_state(loops, version):
    from fmpy import simulate_fmu
    base = simulate_fmu(loops[version], stop_time=N * TS, output_interval=TS)
    moved = simulate_fmu(loops[version], stop_time=N * TS, output_interval=TS, start_values={"ctrl.z[0]": 0.5})
    assert np.max(np.abs(moved["y[0]"] - base["y[0]"])) > 1e-3  # the value was taken
    # truth: the engine run with the controller's state starting at 0.5
    import blocks
    d = _loop()
    ctx = d.create_context()
    ctx.set_discrete_state("ctrl", np.full_like(ctx.discrete_state("ctrl"), 0.5))
    native = blocks.simulate(d, N * TS, dt=1e-3, record=["y"], record_dt=TS, context=ctx)
    np.testing.assert_allclose(moved["y[0]"], native["y"][:, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("tolerance", [-1e-6, 0.0])
def test_a_negative_or_zero_tolerance_is_refused(loops, version, tolerance):
    from fmpy.fmi1 import FMICallException
    s, vrs, fmi2 = _slave(loops[version])
    with pytest.raises(FMICallException):
        _init(s, fmi2, 0.0, tolerance=tolerance)
    s.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_state_of_a_different_fmu_is_refused(loops, tmp_path, version):
    from fmpy.fmi1 import FMICallException
    other_model = _loop()
    other = str(fmu.export_fmu(other_model, tmp_path / "other.fmu", step=2e-3,  # the same layout, another token
                               default_experiment=(0.0, N * TS, TS), fmi_version=version))
    a, _, fmi2 = _slave(loops[version], "a")
    b, _, _ = _slave(other, "b")
    for s in (a, b):
        _init(s, fmi2, 0.0)
    get_state = (lambda s: s.getFMUstate()) if fmi2 else (lambda s: s.getFMUState())
    set_state = (lambda s, st: s.setFMUstate(st)) if fmi2 else (lambda s, st: s.setFMUState(st))
    st, mine = get_state(b), get_state(a)
    with pytest.raises(FMICallException):
        set_state(a, st)
    set_state(a, mine)  # its own state is accepted (and leaves the error state)
    a.doStep(0.0, TS)
    for s in (a, b):
        s.terminate()
        s.freeInstance()


def test_a_step_the_tolerances_cannot_finish_returns_within_its_trial_bound(tmp_path):
    # x' = -1e9 x under the explicit Dormand-Prince (dopri5): stable only below ~3e-9 s, so a 10 s step needs
    # ~3e9 trials;
    # the FMU stops after 4 * ceil(10 / h) + 1e6 of them with Discard (it used to run up to 1e9)
    import blocks
    import control as ct
    from blocks import library as L
    from fmpy.fmi1 import FMICallException
    b = blocks.DiagramBuilder(name="stiff")
    b.add(L.TransferFunction(ct.tf([1.0], [1.0, 1e9]), name="p"))
    b.add(L.Constant([1.0], name="c"))
    b.connect("c.y", "p.u")
    b.export_output("p.y", name="y")
    path = fmu.export_fmu(b.build(), tmp_path / "stiff.fmu", method="dopri5", step=1.0, rtol=1e-6, atol=1e-9)
    import zipfile
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp_path / "stiff")
    from _models import Slave
    s = Slave(str(path), str(tmp_path / "stiff"))
    s.init()
    with pytest.raises(FMICallException, match="status 2"):
        s.step(0.0, 10.0)
    message = [m for st, m in s.log if st == 2][-1]
    assert "took 1000040 trial steps" in message, message
    t_stop = float(message.split("stopped at t=")[1].split()[0])
    assert 0.0 < t_stop < 10.0
    s.close()

"""Hostile calls on exported FMUs: each returns an error status with a log message (or, for an
unreachable tolerance, a Discard that names the real cause), and nothing is changed silently."""

from __future__ import annotations

import struct
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import blocks
import fmu
from bfnn_blocks.cli.export_fmu import arm_diagram

import _models as M

H_COMM = 0.01


def _unzip(path, root):
    out = root / (path.stem + "_unzip")
    with zipfile.ZipFile(path) as zf:
        zf.extractall(out)
    return path, out


@pytest.fixture(scope="module")
def arm_fmus(tmp_path_factory):
    """The bfnn arm diagram (its blocks declare m, l > 0 and g >= 0): FMI 2 and 3 (RK4), FMI 2 dopri5."""
    root = tmp_path_factory.mktemp("hostile")
    d = arm_diagram()
    out = {}
    for key, kw in (("fmi2", dict(fmi_version=2)), ("fmi3", dict(fmi_version=3)),
                    ("fmi2_dopri5", dict(fmi_version=2, method="dopri5", step=0.05))):
        out[key] = _unzip(fmu.export_fmu(d, root / f"arm_{key}.fmu", **kw), root)
    return out


def _states(s):
    return s.get([f"arm.x[{i}]" for i in range(4)])


@pytest.mark.parametrize("key", ["fmi2", "fmi3", "fmi2_dopri5"])
def test_a_communication_step_too_long_for_the_step_count_is_an_error(arm_fmus, key):
    s = M.Slave(*arm_fmus[key])
    s.init()
    x0 = _states(s)
    with pytest.raises(FMICallException, match="status 3"):
        s.step(0.0, 1e20)  # 1e23 internal steps of 1 ms: the old count overflowed, time jumped, state kept
    assert "internal steps" in s.log[-1][1] and "1e+20" in s.log[-1][1], s.log
    assert np.array_equal(_states(s), x0)
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_an_internal_step_of_1e_300_is_an_error(arm_fmus, key):
    s = M.Slave(*arm_fmus[key])
    s.init(values={"fixedInternalStepSize": 1e-300})
    with pytest.raises(FMICallException, match="status 3"):
        s.step(0.0, H_COMM)
    assert "fixedInternalStepSize" in s.log[-1][1] and "internal steps" in s.log[-1][1]
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
@pytest.mark.parametrize("name, value, rule", [("arm.m1", -1.0, "> 0"), ("arm.l2", 0.0, "> 0"),
                                               ("arm.g", -9.81, ">= 0"), ("arm.I1", 0.0, "> 0")])
def test_parameters_the_block_declares_invalid_are_refused_when_set(arm_fmus, key, name, value, rule):
    s = M.Slave(*arm_fmus[key])
    s.enter_init()
    before = s.get([name])[0]
    with pytest.raises(FMICallException, match="status 3"):
        s.set([name], [value])
    message = s.log[-1][1]
    assert f"'{name}'" in message and rule in message and "not set" in message, message
    s.fmu.reset()
    s.enter_init()
    assert s.get([name])[0] == before  # a refused value was never stored
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_declared_checks_hold_between_steps_and_allow_the_boundary(arm_fmus, key):
    s = M.Slave(*arm_fmus[key])
    s.init(values={"arm.g": 0.0})  # nonnegative: 0 is allowed
    t = 0.0
    for _ in range(3):
        s.set(["tau_x[0]", "tau_x[1]"], [1.0, 0.0])
        s.step(t, H_COMM)
        t = round(t + H_COMM, 12)
    s.set(["arm.m2"], [2.0])  # tunable, valid
    good = s.get_state()
    with pytest.raises(FMICallException):
        s.set(["arm.m2"], [-2.0])  # tunable, invalid: refused in Step Mode too
    assert "'arm.m2'" in s.log[-1][1]
    s.set_state(good)
    assert s.get(["arm.m2"])[0] == 2.0
    s.step(t, H_COMM)
    s.free_state(good)
    s.close()


def _matrix_diagram():
    """x' = -K x with K a declared positive-definite 2 x 2 parameter."""

    class Decay(blocks.Block):
        symbolic = True

        def __init__(self, name=None):
            super().__init__(name)
            self.declare_state((2,), np.array([1.0, -1.0]))
            self.declare_parameter("K", np.array([[2.0, 0.5], [0.5, 1.0]]), check=blocks.positive_definite)
            self.declare_output("y", (2,), lambda c: c.x, feedthrough=())

        def derivatives(self, c):
            return -(c.p["K"] @ c.x)

    b = blocks.DiagramBuilder(name="decay")
    b.add(Decay(name="d"))
    b.export_output("d.y", name="y")
    return b.build()


@pytest.mark.parametrize("version", [2, 3])
def test_a_positive_definite_parameter_matrix_stays_positive_definite(tmp_path, version):
    model = fmu.SymbolicModel.from_diagram(_matrix_diagram())
    assert model.positive_definite == (("d.K[0,0]", "d.K[0,1]", "d.K[1,0]", "d.K[1,1]"),)
    s = M.Slave(*_unzip(fmu.export_fmu(model, tmp_path / "decay.fmu", fmi_version=version), tmp_path))
    s.enter_init()
    s.set(["d.K[0,1]", "d.K[1,0]"], [0.9, 0.9])  # [[2, .9], [.9, 1]]: still positive definite
    with pytest.raises(FMICallException):
        s.set(["d.K[0,1]"], [0.3])  # not symmetric
    assert "'d.K'" in s.log[-1][1] and "positive-definite" in s.log[-1][1]
    s.fmu.reset()
    s.enter_init()
    with pytest.raises(FMICallException):
        s.set(["d.K[0,1]", "d.K[1,0]"], [3.0, 3.0])  # symmetric, eigenvalues 4.7 and -1.7
    s.close()


def test_start_values_that_break_a_declared_check_are_refused_at_export():
    f, g = M.arm_model().f, M.arm_model().g
    base = M.arm_model()
    params = [fmu.Parameter(p.name, -1.0 if p.name == "m1" else p.start, p.unit, variability=p.variability,
                            check="positive" if p.name == "m1" else "") for p in base.parameters]
    with pytest.raises(blocks.errors.ParameterError, match="m1") as info:
        fmu.SymbolicModel(name="arm2", f=f, g=g, states=base.states, inputs=base.inputs, outputs=base.outputs,
                          parameters=params)
    assert info.value.parameter == "m1"


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
@pytest.mark.parametrize("start, stop", [(float("nan"), None), (float("inf"), None), (0.0, float("nan"))])
def test_non_finite_start_or_stop_time_is_refused(arm_fmus, key, start, stop):
    s = M.Slave(*arm_fmus[key])
    kw = {} if stop is None else dict(stopTime=stop)
    with pytest.raises(FMICallException, match="status 3"):
        if s.version == 2:
            s.fmu.setupExperiment(startTime=start, **kw)
        else:
            s.fmu.enterInitializationMode(startTime=start, **kw)
    assert "startTime" in s.log[-1][1] or "stopTime" in s.log[-1][1]
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
@pytest.mark.parametrize("offset, value, what", [(0, float("nan"), "time"), (0, float("inf"), "time"),
                                                 (1, float("nan"), "arm.x[0]"), (None, -1.0, "arm.m1")])
def test_a_deserialized_state_with_a_non_finite_time_or_bad_values_is_refused(arm_fmus, key, offset, value, what):
    s = M.Slave(*arm_fmus[key])
    s.init()
    s.step(0.0, H_COMM)
    blob = bytearray(s.serialize(s.get_state()))
    vr = offset if offset is not None else s.vr[what]
    struct.pack_into("<d", blob, 16 + 48 + 8 * vr, value)  # header of 16 bytes, magic and token (48), then r[] by value reference
    with pytest.raises(FMICallException, match="status 3"):
        s.deserialize(bytes(blob))
    message = s.log[-1][1]
    assert ("non-finite" in message and (what == "time" or f"'{what}'" in message)) or f"'{what}'" in message, \
        message
    s.close()


def test_unreachable_dopri5_tolerances_are_reported_as_such_not_as_a_non_finite_state(tmp_path):
    path = fmu.export_fmu(M.arm_model(), tmp_path / "tight.fmu", method="dopri5", step=0.05, rtol=1e-300,
                          atol=1e-300)
    s = M.Slave(*_unzip(path, tmp_path))
    s.init()
    with pytest.raises(FMICallException, match="status 2"):
        s.step(0.0, H_COMM)
    message = [m for st, m in s.log if st == 2][-1]
    assert "Step size underflow" in message and "tolerances" in message and "non-finite" not in message, message
    assert np.all(np.isfinite(s.get(M.STATE_NAMES)))
    s.close()


def test_a_diagram_without_outputs_is_a_typed_error_at_export(tmp_path):
    from blocks import library as L

    b = blocks.DiagramBuilder(name="silent")
    b.add(L.Integrator(x0=1.0, name="i"))
    b.export_input("i.u", name="u")
    with pytest.raises(fmu.NoOutputsError, match="no outputs") as info:
        fmu.export_fmu(b.build(), tmp_path / "silent.fmu")
    assert isinstance(info.value, fmu.FMUError) and info.value.block == "silent"
    assert not (tmp_path / "silent.fmu").exists()

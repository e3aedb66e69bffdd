"""FMI 3 array variables: ``export_fmu(..., fmi_version=3, arrays=True)`` writes each vector port as one
``Float64`` variable with ``<Dimension>``.

The two-link arm (inputs ``tau_q``, ``f_e`` and outputs ``q``, ``qdot``, ``x``, ``xdot``, each of 2
elements): FMPy's ``validate_fmu`` and ``fmutool -check`` accept it; FMPy's ``simulate_fmu`` runs it and
gives the same outputs as the FMU with scalar variables, bit for bit; ``fmu.load_fmu`` reads its arrays
as ports of shape (2,), and the diagram with the FMU block driven by a constant torque equals the native
arm to 1e-12 at every communication point; directional derivatives with respect to an array variable
equal those of the scalar FMU. FMI 2 refuses ``arrays=True``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blocks
import fmu
from bfnn_blocks.cli.export_fmu import arm_diagram
from blocks import library as L

sys.path.insert(0, str(Path(__file__).parent))

H, T_END = 0.01, 0.5
TAU = np.array([0.5, -0.2])


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    root = tmp_path_factory.mktemp("arrays")
    d = arm_diagram(input="joint")
    kw = dict(fmi_version=3, default_experiment=(0.0, T_END, H))
    return (str(fmu.export_fmu(d, root / "arm_arrays.fmu", arrays=True, **kw)),
            str(fmu.export_fmu(d, root / "arm_scalars.fmu", **kw)))


def test_the_array_fmu_is_valid_and_declares_arrays(pair):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path, _ = pair
    assert validate_fmu(path) == []
    proc = subprocess.run([str(Path(sys.executable).parent / "fmutool"), "-input", path, "-check"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "No semantic error" in proc.stdout + proc.stderr, proc.stdout + proc.stderr
    ports = {v.name: v.shape for v in read_model_description(path).modelVariables
             if v.causality in ("input", "output")}
    assert ports == {"tau_q": (2,), "f_e": (2,), "q": (2,), "qdot": (2,), "x": (2,), "xdot": (2,)}


def test_fmpy_runs_the_array_fmu_as_the_scalar_one(pair):
    from fmpy import simulate_fmu
    arrays, scalars = (simulate_fmu(p, stop_time=T_END, output_interval=H, start_values={}) for p in pair)
    assert np.ptp(arrays["q"][:, 0]) > 0.1  # the arm falls
    for k in (0, 1):
        assert np.array_equal(arrays["q"][:, k], scalars[f"q[{k}]"])
        assert np.array_equal(arrays["xdot"][:, k], scalars[f"xdot[{k}]"])


def test_the_importer_reads_arrays_as_ports_and_equals_the_native_arm(pair):
    blk = fmu.load_fmu(pair[0], name="arm", step=H, input_defaults=True)
    assert blk.input_ports["tau_q"].shape == (2,) and blk.output_ports["q"].shape == (2,)
    b = blocks.DiagramBuilder("fmu_arm")
    b.add(blk)
    b.add(L.Constant(TAU, name="tau"))
    b.connect("tau.y", "arm.tau_q")
    b.export_output("arm.q", name="q")
    res = blocks.simulate(b.build(), T_END, record=["q"], record_dt=H)
    n = blocks.DiagramBuilder("native")
    n.add(arm_diagram(input="joint"))
    n.add(L.Constant(TAU, name="tau"))
    n.add(L.Constant(np.zeros(2), name="f"))
    n.connect("tau.y", "two_link_arm.tau_q")
    n.connect("f.y", "two_link_arm.f_e")
    n.export_output("two_link_arm.q", name="q")
    native = blocks.simulate(n.build(), T_END, dt=1e-3, record=["q"], record_dt=H)
    assert np.array_equal(res.t, native.t)
    err = np.max(np.abs(res["q"] - native["q"]))
    print(f"array FMU block vs the native arm: {err:.1e}")
    assert err <= 1e-12 and np.ptp(native["q"][:, 0]) > 0.1


def test_directional_derivatives_of_arrays_equal_the_scalar_fmus(pair):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    out = []
    ders = ["der(arm.x[2])", "der(arm.x[3])"]  # the joint accelerations, fed through by the torques
    for path, unknowns, knowns in ((pair[0], ders, ["tau_q"]), (pair[1], ders, ["tau_q[0]", "tau_q[1]"])):
        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        s = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="d")
        from _models import instantiate
        instantiate(s)
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        s.doStep(0.0, H)
        jac = [s.getDirectionalDerivative([vr[n] for n in unknowns], [vr[n] for n in knowns], list(e), 2)
               for e in np.eye(2)]
        out.append(np.array(jac))
        s.terminate()
        s.freeInstance()
    assert np.max(np.abs(out[1])) > 0 and np.array_equal(out[0], out[1])


def test_fmi2_refuses_arrays(tmp_path):
    with pytest.raises(fmu.InvalidModelError, match="arrays=True needs fmi_version=3"):
        fmu.export_fmu(arm_diagram(input="joint"), tmp_path / "a.fmu", fmi_version=2, arrays=True)

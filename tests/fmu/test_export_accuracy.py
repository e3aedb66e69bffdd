"""Exported arm FMUs (FMI 2 and 3) against independent integrations of the same equations."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import _models as M

H = 1e-3


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
@pytest.mark.parametrize("h_comm", [0.01, 0.0025])  # a multiple of the internal step, and not one
def test_open_loop_matches_numpy_rk4(exported_fmus, key, h_comm):
    path, unzip = exported_fmus[key]
    t = np.round(np.arange(0, 201) * h_comm, 12)
    s = M.Slave(path, unzip)
    s.init()
    xs, ys = M.run_open_loop(s, t, h_comm)
    s.close()
    ref = M.rk4_reference(M.X0, M.P0, t, h_comm, H, M.torque)
    err = np.max(np.abs(xs - ref))
    y_ref = np.array([M.arm_outputs(x, M.torque(tk), M.P0) for x, tk in zip(ref[:-1], t[:-1])])
    err_y = np.max(np.abs(ys - y_ref))
    print(f"{key} h_comm={h_comm}: max |x_fmu - x_numpy_rk4| = {err:.2e}, outputs {err_y:.2e}")
    assert err <= 1e-8 and err_y <= 1e-8
    assert np.max(np.abs(ref[-1] - ref[0])) > 0.1  # the arm really moved


def _ivp_reference(t):
    """scipy solve_ivp (DOP853, rtol 1e-12) with the torque held over each communication interval."""
    x = np.array(M.X0, float)
    xs = [x]
    for k in range(len(t) - 1):
        u = M.torque(t[k])
        sol = solve_ivp(lambda _t, z: M.arm_rhs(z, u, M.P0), (t[k], t[k + 1]), x, method="DOP853",
                        rtol=1e-12, atol=1e-13)
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("key, tol", [("fmi3", 1e-8), ("fmi2_dopri5", 1e-7)])
def test_against_solve_ivp(exported_fmus, key, tol):
    path, unzip = exported_fmus[key]
    t = np.round(np.arange(0, 101) * 0.02, 12)
    s = M.Slave(path, unzip)
    s.init()
    xs, _ = M.run_open_loop(s, t, 0.02)
    s.close()
    err = np.max(np.abs(xs - _ivp_reference(t)))
    print(f"{key}: max |x_fmu - x_solve_ivp| = {err:.2e}")
    assert err <= tol


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_simulate_fmu_with_input_table(exported_fmus, key):
    from fmpy import simulate_fmu

    path, _ = exported_fmus[key]
    h_comm = 0.01
    t = np.round(np.arange(0, 101) * h_comm, 12)
    u = np.array([M.torque(tk) for tk in t])
    # duplicate time stamps make FMPy's input a step held over each interval (zero-order hold)
    rows = [(t[0], *u[0])] + [r for k in range(1, len(t)) for r in ((t[k], *u[k - 1]), (t[k], *u[k]))]
    inp = np.array(rows, dtype=[("time", float), ("tau[0]", float), ("tau[1]", float)])
    res = simulate_fmu(path, start_time=0.0, stop_time=1.0, output_interval=h_comm, input=inp,
                       output=["tip.x", "tip.y"], validate=False)
    ref = M.rk4_reference(M.X0, M.P0, t, h_comm, H, M.torque)
    tip = np.array([M.arm_outputs(x, np.zeros(2), M.P0)[:2] for x in ref])
    got = np.column_stack([res["tip.x"], res["tip.y"]])
    assert got.shape == tip.shape
    err = np.max(np.abs(got - tip))
    print(f"{key}: simulate_fmu tip position vs numpy RK4: {err:.2e}")
    assert err <= 1e-8


_LIBCOSIM = r"""
import json, sys
import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimManipulator import CosimManipulator
sys.path.insert(0, sys.argv[5])
import _models as M
path, h, n, vrs, vr_u = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4]), json.loads(sys.argv[6])
ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="arm"))
last = CosimObserver.create_last_value()
ex.add_observer(observer=last)
manip = CosimManipulator.create_override()
ex.add_manipulator(manipulator=manip)
xs = []
for k in range(n):
    manip.slave_real_values(idx, vr_u, list(M.torque(k * h)))
    ok = ex.step(step_count=1)
    xs.append(list(last.last_real_values(idx, vrs)))
print("RESULT " + json.dumps({"ok": bool(ok), "x": xs}))
"""


def _no_core_dump():
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_libcosimpy(exported_fmus, key):
    path, _ = exported_fmus[key]
    from fmpy import read_model_description

    md_vr = {v.name: v.valueReference for v in read_model_description(path).modelVariables}
    vrs = [md_vr[n] for n in M.STATE_NAMES]
    vr_u = [md_vr[n] for n in M.INPUT_NAMES]
    n = 100
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM, str(path), "0.01", str(n), json.dumps(vrs),
                           str(Path(M.__file__).parent), json.dumps(vr_u)],
                          capture_output=True, text=True, timeout=120, preexec_fn=_no_core_dump)
    if key == "fmi3" and proc.returncode in (-11, 139):
        pytest.skip("libcosimpy 0.0.6 crashed (SIGSEGV) in the subprocess on this FMI 3.0 FMU: a known "
                    "libcosimpy crash on every FMI 3.0 FMU, the Modelica Reference FMUs included")
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT "):])
    assert out["ok"]
    t = np.round(np.arange(0, n + 1) * 0.01, 12)
    ref = M.rk4_reference(M.X0, M.P0, t, 0.01, H, M.torque)
    err = np.max(np.abs(np.array(out["x"]) - ref[1:]))
    print(f"libcosimpy {key} with the torque profile vs numpy RK4, t in (0, 1]: {err:.2e}")
    assert err <= 1e-8


def test_dopri5_tolerance_from_setup_experiment_controls_the_error(exported_fmus):
    """fmi2SetupExperiment(tolerance) becomes relativeTolerance; a loose one gives a larger error."""
    path, unzip = exported_fmus["fmi2_dopri5"]
    t = np.round(np.arange(0, 51) * 0.02, 12)
    ref = _ivp_reference(t)
    errors = {}
    for tol in (1e-4, None):
        s = M.Slave(path, unzip)
        s.fmu.setupExperiment(tolerance=tol, startTime=0.0)
        s.fmu.enterInitializationMode()
        rtol = s.get(["relativeTolerance"])[0]
        s.fmu.exitInitializationMode()
        xs, _ = M.run_open_loop(s, t, 0.02)
        s.close()
        errors[rtol] = np.max(np.abs(xs - ref))
    print(f"dopri5 error vs solve_ivp by relativeTolerance: {errors}")
    assert set(errors) == {1e-4, 1e-10}
    assert errors[1e-10] < 1e-8 < errors[1e-4] < 1e-2

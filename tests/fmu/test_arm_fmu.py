"""The arm FMU made by ``bfnn export-fmu arm`` (FMI 2 and 3): checkers, importers, and its open-loop
response against the native TwoLinkArm block in a blocks diagram."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import blocks
from blocks import library as L
from bfnn_blocks import cli
from bfnn_blocks.arm import TwoLinkArm

import _models as M

FMUTOOL = str(Path(sys.executable).parent / "fmutool")
H_COMM = 0.01      # communication step [s]
H_INT = 1e-3       # internal RK4 step of the FMU and step of the native run [s]
T_END = 1.0
N = round(T_END / H_COMM)
INPUTS = ("tau_x[0]", "tau_x[1]", "f_e[0]", "f_e[1]")
OUTPUTS = ("q[0]", "q[1]", "qdot[0]", "qdot[1]", "x[0]", "x[1]", "xdot[0]", "xdot[1]")


def force_profile(t: float) -> np.ndarray:
    """Cartesian force tau_x [N] (2,) and contact force f_e [N] (2,) of the open-loop test, as (4,)."""
    return np.array([60.0 * np.sin(3.0 * t) + 20.0, 150.0 + 40.0 * np.cos(5.0 * t),
                     15.0 * (t >= 0.3), -5.0 * (t >= 0.6)])


def _tau_x(t):
    return force_profile(t)[:2]


def _f_e(t):
    return force_profile(t)[2:]


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def arm_fmu(request, tmp_path_factory):
    """(path, unzip dir, FMI version) of the arm exported through the CLI, built once per version."""
    root = tmp_path_factory.mktemp(f"arm_cli_fmi{request.param}")
    path = root / "arm.fmu"
    assert cli.main(["export-fmu", "arm", str(path), "--fmi", str(request.param), "--step", str(H_INT)]) == 0
    unzip = root / "unzip"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(unzip)
    return path, unzip, request.param


@pytest.fixture(scope="module")
def native_response():
    """The native TwoLinkArm driven by the profile sampled every H_COMM by ZeroOrderHold blocks, RK4 at H_INT;
    outputs (N + 1, 8) at the communication points."""
    b = blocks.DiagramBuilder("open_loop")
    b.add(TwoLinkArm(name="arm"))
    b.add(L.FromFunction(_tau_x, shape=2, name="tau_src"))
    b.add(L.FromFunction(_f_e, shape=2, name="fe_src"))
    b.add(L.ZeroOrderHold(H_COMM, shape=2, name="zoh_tau"))
    b.add(L.ZeroOrderHold(H_COMM, shape=2, name="zoh_fe"))
    b.connect("tau_src.y", "zoh_tau.u")
    b.connect("fe_src.y", "zoh_fe.u")
    b.connect("zoh_tau.y", "arm.tau_x")
    b.connect("zoh_fe.y", "arm.f_e")
    ports = ("arm.q", "arm.qdot", "arm.x", "arm.xdot")
    res = blocks.simulate(b.build(), T_END, solver="rk4", dt=H_INT, record=list(ports))
    idx = np.round(res.t / H_COMM, 9)
    on_grid = np.isclose(idx, np.round(idx), atol=1e-9, rtol=0)
    y = np.hstack([res[p] for p in ports])[on_grid]
    assert y.shape == (N + 1, 8)
    assert np.allclose(res.t[on_grid], np.arange(N + 1) * H_COMM, atol=1e-12, rtol=0)
    return y


def _fmutool_check(path):
    proc = subprocess.run([FMUTOOL, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout + proc.stderr


def test_validate_fmu_reports_no_problem(arm_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(arm_fmu[0])) == []


def test_fmutool_check_compliant(arm_fmu):
    path, _, version = arm_fmu
    rc, out = _fmutool_check(path)
    assert rc == 0, out
    assert f"compliant with FMI-{version}.0" in out, out
    assert f"No semantic error against the FMI-{version} standard" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


def test_own_fmpy_loop_equals_native_arm(arm_fmu, native_response):
    """FMPy's low-level slave, inputs set at t_k and doStep(t_k, H_COMM): the outputs at every t_{k+1}
    equal the native block's to 1e-8 (same equations, same RK4 at 1 ms)."""
    path, unzip, _ = arm_fmu
    s = M.Slave(path, unzip)
    s.init()
    ys = [s.get(OUTPUTS)]
    for k in range(N):
        s.set(INPUTS, force_profile(k * H_COMM))
        s.step(k * H_COMM, H_COMM)
        ys.append(s.get(OUTPUTS))
    s.close()
    err = np.max(np.abs(np.array(ys) - native_response))
    print(f"FMI {arm_fmu[2]}: own FMPy loop vs native TwoLinkArm (q, qdot, x, xdot), {N} steps: {err:.2e}")
    assert err <= 1e-8
    assert np.ptp(native_response[:, 0]) > 0.2 and np.ptp(native_response[:, 1]) > 0.2  # the arm really moved


def test_simulate_fmu_equals_native_arm(arm_fmu, native_response):
    """``fmpy.simulate_fmu`` with the profile as a step-wise input table (duplicate time stamps: held over
    each communication step)."""
    from fmpy import simulate_fmu

    t = np.arange(N + 1) * H_COMM
    u = np.array([force_profile(tk) for tk in t])
    rows = [(t[0], *u[0])] + [r for k in range(1, N + 1) for r in ((t[k], *u[k - 1]), (t[k], *u[k]))]
    table = np.array(rows, dtype=[("time", float)] + [(n, float) for n in INPUTS])
    res = simulate_fmu(str(arm_fmu[0]), start_time=0.0, stop_time=T_END, output_interval=H_COMM, input=table,
                       output=list(OUTPUTS), fmi_type="CoSimulation", validate=False)
    got = np.column_stack([res[n] for n in OUTPUTS])
    assert got.shape == native_response.shape
    err = np.max(np.abs(got - native_response))
    print(f"FMI {arm_fmu[2]}: simulate_fmu vs native TwoLinkArm: {err:.2e}")
    assert err <= 1e-8


_LIBCOSIM = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimManipulator import CosimManipulator
path, h, vr_y, vr_u, profile = sys.argv[1], float(sys.argv[2]), json.loads(sys.argv[3]), json.loads(sys.argv[4]), \
    json.loads(sys.argv[5])
ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="arm"))
last = CosimObserver.create_last_value()
ex.add_observer(observer=last)
manip = CosimManipulator.create_override()
ex.add_manipulator(manipulator=manip)
ys, ok = [], True
for u in profile:
    manip.slave_real_values(idx, vr_u, u)
    ok = ex.step(step_count=1) and ok
    ys.append(list(last.last_real_values(idx, vr_y)))
print("RESULT " + json.dumps({"ok": bool(ok), "y": ys}))
"""


def _no_core_dump():
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def test_libcosimpy_runs_fmi2_and_equals_native_arm(arm_fmu, native_response):
    """libcosimpy (an independent master), in a subprocess: it segfaults on FMI 3 FMUs (the Reference FMUs
    too), so FMI 3 is skipped only when it crashes."""
    path, _, version = arm_fmu
    from fmpy import read_model_description

    vr = {v.name: v.valueReference for v in read_model_description(path).modelVariables}
    profile = [force_profile(k * H_COMM).tolist() for k in range(N)]
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM, str(path), str(H_COMM),
                           json.dumps([vr[n] for n in OUTPUTS]), json.dumps([vr[n] for n in INPUTS]),
                           json.dumps(profile)], capture_output=True, text=True, timeout=120,
                          preexec_fn=_no_core_dump)
    if version == 3 and proc.returncode in (-11, 139):
        pytest.skip("libcosimpy 0.0.6 crashed (SIGSEGV) on the FMI 3.0 FMU: a known libcosimpy "
                    "crash on every FMI 3.0 FMU, the Modelica Reference FMUs included")
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1][len("RESULT "):])
    assert out["ok"]
    err = np.max(np.abs(np.array(out["y"]) - native_response[1:]))
    print(f"libcosimpy FMI {version} vs native TwoLinkArm, t in (0, {T_END}]: {err:.2e}")
    assert err <= 1e-8

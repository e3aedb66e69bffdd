"""The paper's controller closed around the arm FMU (co-simulation block) against the all-native loop
with the same one-step coupling (bfnn_blocks.scenario.cosim)."""

from __future__ import annotations

import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L
from blocks.errors import BlocksError, ParameterError
from bfnn_blocks.arm import TwoLinkArm
from bfnn_blocks.scenario.cosim import OneStepArm, arm_fmu_block, cosim_diagram, native_sampled_diagram, replace_arm
from bfnn_blocks.diagram import paper_diagram
from bfnn_blocks.cli.export_fmu import arm_diagram

DT = 1e-3
SIGNALS = ("arm.q", "arm.qdot", "arm.x", "arm.xdot", "ctrl.tau_x", "imp.x_r", "wall.f")


@pytest.fixture(scope="module")
def arm_fmus(tmp_path_factory):
    """{2: path, 3: path}: the arm (Cartesian input) exported with internal RK4 step 1 ms."""
    root = tmp_path_factory.mktemp("cosim_arm")
    return {v: fmu.export_fmu(arm_diagram(), root / f"arm{v}.fmu", fmi_version=v, step=DT) for v in (2, 3)}


def _run(d, t_final):
    return blocks.simulate(d, t_final, solver="rk4", dt=DT, record=list(SIGNALS))


def _max_diff(a, b, signals=SIGNALS):
    assert np.array_equal(a.t, b.t)
    return {s: float(np.max(np.abs(a[s] - b[s]))) for s in signals}


@pytest.fixture(scope="module")
def native_true_5ms():
    return _run(native_sampled_diagram(0.005, model="true"), 3.0)


@pytest.mark.parametrize("version", [2, 3])
def test_cosim_loop_equals_native_sampled_loop(arm_fmus, native_true_5ms, version):
    """h = 5 ms, exact model in the control law, 3 s (the tip enters the wall at x_w = 1.1 m)."""
    d = cosim_diagram(arm_fmus[version], 0.005, model="true")
    assert isinstance(d.children["arm"], fmu.FMUBlockBase) and d.children["arm"].fmi_major == version
    res = _run(d, 3.0)
    diff = _max_diff(res, native_true_5ms)
    print(f"FMI {version}, h = 5 ms, model=true, 3 s: max |FMU loop - native loop| = "
          + ", ".join(f"{k} {v:.1e}" for k, v in diff.items()))
    assert max(v for k, v in diff.items() if k not in ("ctrl.tau_x", "wall.f")) <= 1e-6
    assert diff["ctrl.tau_x"] <= 1e-6 * np.max(np.abs(res["ctrl.tau_x"]))
    assert diff["wall.f"] <= 1e-6 * max(1.0, np.max(np.abs(res["wall.f"])))
    assert np.max(res["wall.f"][:, 0]) > 1.0   # the contact (and the wall force path) is exercised
    assert np.ptp(res["arm.x"][:, 0]) > 0.4    # the tip travels along the circle


def test_cosim_loop_with_growing_estimators(arm_fmus):
    """model="bfnn" (estimators (10)-(14), (22), (26) with node growth), h = 1 ms, 1 s."""
    res = _run(cosim_diagram(arm_fmus[2], 0.001, model="bfnn"), 1.0)
    ref = _run(native_sampled_diagram(0.001, model="bfnn"), 1.0)
    diff = _max_diff(res, ref, ("arm.q", "arm.qdot", "arm.x", "arm.xdot", "imp.x_r"))
    print("FMI 2, h = 1 ms, model=bfnn, 1 s: " + ", ".join(f"{k} {v:.1e}" for k, v in diff.items()))
    assert max(diff.values()) <= 1e-6
    assert np.max(np.abs(res["ctrl.tau_x"] - ref["ctrl.tau_x"])) <= 1e-6 * np.max(np.abs(ref["ctrl.tau_x"]))


def test_comparison_resolves_model_and_coupling_differences(arm_fmus, native_true_5ms):
    """Negative controls at the same 1e-6 scale: an FMU arm 1 % heavier, and the native arm in continuous
    contact with the controller (paper_diagram), both differ clearly from the sampled native loop; the
    continuous loop is still close (the sampled loop tracks the same circle)."""
    heavy = replace_arm(paper_diagram(model="true"), arm_fmu_block(arm_fmus[2], 0.005, m2=10.1))
    res = _run(heavy, 1.0)
    n = len(res.t)
    err_mass = np.max(np.abs(res["arm.x"] - native_true_5ms["arm.x"][:n]))
    cont = _run(paper_diagram(model="true"), 3.0)
    # at the communication points (the sampled arm shows x(t_k) there)
    k = np.arange(0, len(cont.t), 5)
    err_cont = np.max(np.abs(cont["arm.x"][k] - native_true_5ms["arm.x"][k]))
    print(f"m2 + 1 %: {err_mass:.1e} m after 1 s; continuous loop vs sampled (h = 5 ms) at communication "
          f"points: {err_cont:.1e} m")
    assert err_mass > 1e-5
    assert 1e-5 < err_cont < 1e-2


def test_one_step_arm_is_the_native_arm_behind_a_hold():
    """Open loop: OneStepArm samples its input itself at t_k (like the FMU block), the continuous
    TwoLinkArm gets it through a ZeroOrderHold; OneStepArm's output recorded at t_k is the continuous
    arm's at t_k, and between communication points it holds that value."""
    h = 0.005

    def tau(t):
        return np.array([40.0 * np.sin(4.0 * t) + 30.0, 160.0 - 30.0 * t])

    outs = {}
    for kind in ("continuous", "one_step"):
        b = blocks.DiagramBuilder("ol")
        arm = TwoLinkArm(name="arm")
        b.add(arm if kind == "continuous" else OneStepArm(arm, h))
        b.add(L.FromFunction(tau, shape=2, name="src"))
        if kind == "continuous":
            b.add(L.ZeroOrderHold(h, shape=2, name="zoh"))
            b.connect("src.y", "zoh.u")
            b.connect("zoh.y", "arm.tau_x")
        else:
            b.connect("src.y", "arm.tau_x")
        outs[kind] = blocks.simulate(b.build(), 0.5, solver="rk4", dt=DT, record=["arm.x", "arm.qdot"])
    cont, step = outs["continuous"], outs["one_step"]
    k = np.flatnonzero(np.isclose(np.round(cont.t / h) * h, cont.t, atol=1e-12, rtol=0))
    diff = max(np.max(np.abs(step[p][k] - cont[p][k])) for p in ("arm.x", "arm.qdot"))
    print(f"OneStepArm vs continuous arm at t_k: {diff:.1e}")
    assert diff <= 1e-12
    held = np.searchsorted(k, np.arange(len(step.t)), side="right") - 1  # the last t_k at or before t
    assert np.array_equal(step["arm.x"], step["arm.x"][k[held]])
    assert np.ptp(cont["arm.x"][:, 0]) > 0.05


def test_replace_arm_keeps_wires_and_exported_ports():
    d = arm_diagram()
    r = replace_arm(d, OneStepArm(d.children["arm"], 0.01))
    assert r.exported_inputs == d.exported_inputs and r.exported_outputs == d.exported_outputs
    p = paper_diagram(model="true")
    wires = sorted(map(str, p.connections))
    assert sorted(map(str, replace_arm(p, OneStepArm(p.children["arm"], 0.01)).connections)) == wires


def test_bad_arguments_get_typed_errors(arm_fmus, tmp_path):
    arm = TwoLinkArm(name="arm")
    with pytest.raises(ParameterError, match="step"):
        OneStepArm(arm, 0.0)
    with pytest.raises(ParameterError, match="TwoLinkArm"):
        OneStepArm(L.Gain(2.0, name="arm"), 0.01)
    with pytest.raises(BlocksError, match="interal_step"):
        OneStepArm(arm, 0.01, interal_step=1e-3)
    with pytest.raises(ParameterError, match="k_w"):
        native_sampled_diagram(0.005, k_ww=10.0)
    with pytest.raises(ParameterError, match="named 'arm'"):
        replace_arm(paper_diagram(model="true"), OneStepArm(arm, 0.01, name="plant"))
    ctx = native_sampled_diagram(0.005, model="true").create_context()
    with pytest.raises(ParameterError, match="singularity"):
        ctx.set_parameter("arm.q0", np.array([1.0, 0.0]))
    joint = fmu.export_fmu(arm_diagram("joint"), tmp_path / "joint.fmu", fmi_version=2, step=DT)
    with pytest.raises(ParameterError, match="tau_x"):
        cosim_diagram(joint, 0.005, model="true")

"""SymbolicModel validation, the fuse() adapter, and export errors (typed, naming the culprit)."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import fmu
from blocks.errors import ParameterError
from fmu import FMUError
from fmu.export.errors import CompilationError, CompilerNotFoundError, InvalidModelError

import _models as M


def _tiny(nx=2, nu=1, ny=1, np_=1):
    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", np_)
    f = ca.Function("f", [t, x, u, p], [ca.vertcat(x[1], -p[0] * x[0] + u[0])])
    g = ca.Function("g", [t, x, u, p], [x[0] + u[0]])
    return f, g


def test_valid_model_tables_coerced():
    f, g = _tiny()
    m = fmu.SymbolicModel("osc", f, g, states=["x", ("v", 1.0, "m/s")], inputs=[{"name": "F"}], outputs=["y"],
                          parameters=[fmu.Parameter("k", 4.0, variability="fixed")])
    assert [s.name for s in m.states] == ["x", "v"] and m.states[1].start == 1.0 and m.states[1].unit == "m/s"
    assert (m.nx, m.nu, m.ny, m.np) == (2, 1, 1, 1)


@pytest.mark.parametrize("kwargs, text", [
    (dict(name="3osc"), "C identifier"),
    (dict(states=["x", "x"]), "unique"),
    (dict(states=["x", "v"], inputs=["bad name"]), "structured name"),
    (dict(parameters=["time"]), "reserved"),
    (dict(states=["x"]), "has 2 elements but the model declares 1"),
    (dict(outputs=["y", "z"]), "returns 1 elements but the model declares 2"),
])
def test_invalid_models_raise_typed_errors(kwargs, text):
    f, g = _tiny()
    args = dict(name="osc", f=f, g=g, states=["x", "v"], inputs=["F"], outputs=["y"], parameters=["k"])
    args.update(kwargs)
    with pytest.raises(InvalidModelError, match=text) as info:
        fmu.SymbolicModel(**args)
    assert isinstance(info.value, FMUError)


def test_non_finite_start_is_parameter_error():
    f, g = _tiny()
    with pytest.raises(ParameterError, match="'k'") as info:
        fmu.SymbolicModel("osc", f, g, states=["x", "v"], inputs=["F"], outputs=["y"],
                          parameters=[fmu.Parameter("k", float("nan"))])
    assert info.value.parameter == "k"


def test_free_symbols_rejected():
    t, x, u, p, c = ca.MX.sym("t"), ca.MX.sym("x", 1), ca.MX.sym("u", 0), ca.MX.sym("p", 0), ca.MX.sym("c")
    f = ca.Function("f", [t, x, u, p], [-c * x], {"allow_free": True})
    g = ca.Function("g", [t, x, u, p], [x])
    with pytest.raises(InvalidModelError, match="free symbols"):
        fmu.SymbolicModel("decay", f, g, states=["x"], outputs=["y"])


def test_structured_names():
    assert fmu.to_structured_name("arm.q[0]") == "arm.q[0]"
    assert fmu.to_structured_name("ctrl.K[0,1]") == "ctrl.K[0,1]"
    for bad in ("sum 1.y", "9lives", "a-b.c", "der(x)"):
        fixed = fmu.to_structured_name(bad)
        assert fixed != bad and fmu.export.model.is_structured_name(fixed), fixed


def test_from_fused_four_argument_namespace():
    f, g = _tiny()
    fz = SimpleNamespace(f=f, g=g, state_names=["osc.x[0]", "osc.x[1]"], input_names=["F"],
                         output_names=["out y"], param_names=["osc.k"], x0=np.array([1.0, 2.0]),
                         u0=np.array([0.5]), p0=np.array([3.0]))
    m = fmu.SymbolicModel.from_fused(fz, "osc", units={"osc.k": "N/m"}, fixed=["osc.k"])
    assert [v.name for v in m.states] == ["osc.x[0]", "osc.x[1]"]
    assert [v.start for v in m.states] == [1.0, 2.0] and m.inputs[0].start == 0.5
    assert m.outputs[0].name == "out_y" and m.source_names["out_y"] == "out y"
    assert m.parameters[0].unit == "N/m" and m.parameters[0].variability == "fixed"
    with pytest.raises(InvalidModelError, match="not parameters"):
        fmu.SymbolicModel.from_fused(fz, "osc", fixed=["nope"])


def test_from_fused_rejects_discrete_states_and_events():
    t, x, z, u, p = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("z", 1), ca.SX.sym("u", 0), ca.SX.sym("p", 0)
    f = ca.Function("f", [t, x, z, u, p], [-x + z])
    g = ca.Function("g", [t, x, z, u, p], [x])
    fz = SimpleNamespace(f=f, g=g, state_names=["a.x"], input_names=[], output_names=["y"], param_names=[],
                         discrete_names=["zoh.z"], x0=np.ones(1), u0=np.zeros(0), p0=np.zeros(0),
                         updates=[], guards=[])
    with pytest.raises(InvalidModelError, match="discrete states"):
        fmu.SymbolicModel.from_fused(fz, "m")
    from blocks.specs import EventSpec

    fz.f, fz.g = ca.Function("f", [t, x, z[:0], u, p], [-x]), ca.Function("g", [t, x, z[:0], u, p], [x])
    fz.discrete_names, fz.args = [], [t, x, z[:0], u, p]
    fz.guards = [("ball", EventSpec("bounce", lambda c: None, reset=lambda c: (None, None)), x[0])]
    with pytest.raises(InvalidModelError, match="reset map") as info:
        fmu.SymbolicModel.from_fused(fz, "m")
    assert info.value.block == "ball"
    fz.guards = [("ball", EventSpec("floor", lambda c: None, terminal=True), x[0])]
    with pytest.raises(InvalidModelError, match="terminal"):
        fmu.SymbolicModel.from_fused(fz, "m")
    fz.guards = [("ball", EventSpec("crossing", lambda c: None), x[0] - 0.5)]  # a witness: exported
    m = fmu.SymbolicModel.from_fused(fz, "m")
    assert m.events == ("ball.crossing",) and float(m.event_indicators(0, 2.0, [], [])) == 1.5


def test_export_option_errors(tmp_path, arm_model):
    with pytest.raises(InvalidModelError, match="fmi_version"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", fmi_version=1)
    with pytest.raises(InvalidModelError, match="method.*'rk44'.*'rk4'"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", method="rk44")
    # 'rk45' is scipy's in blocks.simulate; an FMU's error-controlled method is named for what it is
    with pytest.raises(InvalidModelError, match="scipy's RK45.*method='dopri5'"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", method="rk45")
    with pytest.raises(InvalidModelError, match="step"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", step=0.0)
    with pytest.raises(InvalidModelError, match="default_experiment"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", default_experiment=(1.0, 0.0, 0.1))
    with pytest.raises(InvalidModelError, match="does not exist"):
        fmu.export_fmu(arm_model, tmp_path / "missing" / "a.fmu")
    with pytest.raises(InvalidModelError, match="SymbolicModel"):
        fmu.export_fmu("arm", tmp_path / "a.fmu")
    with pytest.raises(InvalidModelError, match="unknown keyword.*'stepsize'.*Did you mean 'step'"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu", stepsize=1e-3)


def test_missing_compiler_names_cc(tmp_path, monkeypatch, arm_model):
    monkeypatch.setenv("CC", "/nonexistent/bin/cc-missing")
    with pytest.raises(CompilerNotFoundError, match="CC environment variable"):
        fmu.export_fmu(arm_model, tmp_path / "a.fmu")
    assert not (tmp_path / "a.fmu").exists()


def test_compiler_failure_carries_stderr(tmp_path, monkeypatch, arm_model):
    monkeypatch.setenv("CC", "cc -include /nonexistent/forced_header.h")
    with pytest.raises(CompilationError, match="forced_header.h") as info:
        fmu.export_fmu(arm_model, tmp_path / "a.fmu")
    assert "forced_header.h" in info.value.stderr and info.value.command[0] == "cc"


def test_fused_diagram_exports_and_matches_native_simulation(tmp_path):
    """A real blocks diagram -> fuse -> SymbolicModel -> FMU equals blocks.simulate(rk4) at the same step."""
    import blocks
    from blocks.symbolic.fusion import fuse

    from _models import Slave

    d = M.pendulum_diagram()
    model = fmu.SymbolicModel.from_diagram(d, units={"pend.l": "m"})
    assert model.name == "rig" and [v.name for v in model.states] == ["pend.x[0]", "pend.x[1]"]
    assert [v.name for v in model.parameters] == [v.name for v in fmu.SymbolicModel.from_fused(fuse(d), "r").parameters]
    path = fmu.export_fmu(d, tmp_path / "rig.fmu", fmi_version=2, step=1e-3)  # a diagram directly
    from fmpy import extract, read_model_description
    md = read_model_description(path)
    deps = {v.variable.name: sorted(d.name for d in v.dependencies) for v in md.outputs}
    assert deps == {"angles[0]": ["pend.x[0]"], "angles[1]": ["pend.x[1]"], "scaled[0]": ["u[0]"]}
    s = Slave(path, extract(path))
    s.init(values={"u[0]": 0.4})
    t = np.round(np.arange(0, 101) * 0.01, 12)
    xs = [s.get(["pend.x[0]", "pend.x[1]"])]
    for k in range(100):
        s.step(t[k], 0.01)
        xs.append(s.get(["pend.x[0]", "pend.x[1]"]))
    scaled = s.get(["scaled[0]"])[0]
    s.close()
    res = blocks.simulate(d, 1.0, solver="rk4", dt=1e-3, inputs={"u": np.array([0.4])}, record=["angles"])
    native = np.asarray(res["angles"])
    idx = [int(np.argmin(np.abs(res.t - tk))) for tk in t]
    err = np.max(np.abs(np.array(xs) - native[idx]))
    print(f"fused pendulum diagram: FMU vs blocks.simulate rk4: {err:.2e}")
    assert np.allclose(res.t[idx], t, atol=1e-12)
    assert err <= 1e-8 and scaled == pytest.approx(0.8)


def test_model_without_inputs_or_parameters_and_time_dependence(tmp_path):
    """Empty u and p, explicit time: x' = -x + cos t, y = x + t, against the analytic solution."""
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x"), ca.SX.sym("u", 0), ca.SX.sym("p", 0)
    model = fmu.SymbolicModel("forced", ca.Function("f", [t, x, u, p], [-x + ca.cos(t)]),
                              ca.Function("g", [t, x, u, p], [x + t]), states=[("x", 2.0)], outputs=["y"])
    version = 3  # the FMI 3 variant: time is a declared variable and appears in the dependencies
    path = fmu.export_fmu(model, tmp_path / "forced.fmu", fmi_version=version, step=1e-3,
                          default_experiment=(0.0, 3.0, 0.05))
    assert validate_fmu(str(path)) == []
    res = simulate_fmu(path, output=["y", "x"])
    tt = res["time"]
    exact = (np.cos(tt) + np.sin(tt)) / 2 + 1.5 * np.exp(-tt)
    err = np.max(np.abs(res["x"] - exact))
    print(f"FMI {version} forced decay vs analytic: {err:.1e}")
    assert tt[-1] == pytest.approx(3.0) and err < 1e-11
    assert np.allclose(res["y"], res["x"] + tt, atol=1e-14)
    md = read_model_description(path)
    deps = {d.name for d in md.outputs[0].dependencies}
    assert deps == {"x", "time"}


def test_two_link_arm_diagram_fmu_equals_native_block_simulation(tmp_path):
    """bfnn_blocks.TwoLinkArm driven by a sine torque plus an FMU input: the exported FMI 3 FMU
    equals blocks.simulate(rk4) of the same diagram at the same internal step."""
    import blocks
    from blocks import library as L
    from blocks.symbolic.fusion import fuse
    from bfnn_blocks.arm import TwoLinkArm
    from fmpy import extract, read_model_description

    b = blocks.DiagramBuilder(name="armrig")
    b.add(TwoLinkArm(input="joint", name="arm"))
    b.add(L.Sine(amplitude=[20.0, 6.0], frequency=[3.0, 2.0], name="profile"))
    b.add(L.Sum("++", shape=(2,), name="sum"))
    b.connect("profile.y", "sum.u0")
    b.export_input("sum.u1", name="tau_extra")
    b.connect("sum.y", "arm.tau_q")
    b.export_output("arm.q", name="q")
    b.export_output("arm.x", name="tip")
    b.export_output("sum.y", name="tau")
    d = b.build()
    model = fmu.SymbolicModel.from_fused(fuse(d), "armrig")
    names = [v.name for v in model.parameters]
    documented = {v.name: v for v in fmu.SymbolicModel.from_diagram(d).parameters}
    assert documented["arm.l1"].unit == "m" and documented["arm.l1"].description == "length of link 1 [m]"
    assert "arm.m1" in names and not any(n.startswith(("arm.q0", "arm.qdot0")) for n in names)
    path = fmu.export_fmu(model, tmp_path / "armrig.fmu", fmi_version=3, step=1e-3)
    md = read_model_description(path)
    deps = {u.variable.name: {v.name for v in u.dependencies} for u in md.outputs}
    assert deps["tip[0]"] == {"arm.x[0]", "arm.x[1]"} and deps["tau[1]"] == {"tau_extra[1]", "time"}
    s = M.Slave(path, extract(path))
    extra = [1.5, -0.5]
    s.init(values={"tau_extra[0]": extra[0], "tau_extra[1]": extra[1]})
    t = np.round(np.arange(0, 151) * 0.01, 12)
    q = [s.get(["q[0]", "q[1]"])]
    for k in range(150):
        s.step(t[k], 0.01)
        q.append(s.get(["q[0]", "q[1]"]))
    s.close()
    res = blocks.simulate(d, 1.5, solver="rk4", dt=1e-3, inputs={"tau_extra": np.array(extra)}, record=["q"])
    idx = [int(np.argmin(np.abs(res.t - tk))) for tk in t]
    native = np.asarray(res["q"])[idx]
    err = np.max(np.abs(np.array(q) - native))
    print(f"TwoLinkArm diagram: FMU vs native blocks.simulate rk4: {err:.2e} (swing {np.ptp(native):.2f} rad)")
    assert err <= 1e-8 and np.ptp(native) > 0.1


def test_from_fused_drops_parameters_the_model_does_not_use():
    f, g = _tiny(np_=2)  # f uses p[0] only; p[1] plays an initial-state parameter
    fz = SimpleNamespace(f=f, g=g, state_names=["x[0]", "x[1]"], input_names=["F"], output_names=["y"],
                         param_names=["k", "x0"], x0=np.array([1.0, 0.0]), u0=np.zeros(1),
                         p0=np.array([3.0, 1.0]))
    m = fmu.SymbolicModel.from_fused(fz, "osc")
    assert [v.name for v in m.parameters] == ["k"] and m.f.sparsity_in(3).numel() == 1
    x, u = np.array([0.3, -0.2]), np.array([0.5])
    assert np.allclose(np.array(m.f(0.0, x, u, [3.0])).ravel(), np.array(f(0.0, x, u, [3.0, 1.0])).ravel())
    kept = fmu.SymbolicModel.from_fused(fz, "osc", drop_unused_parameters=False)
    assert [v.name for v in kept.parameters] == ["k", "x0"]

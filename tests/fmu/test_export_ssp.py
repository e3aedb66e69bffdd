"""SSP 1.0 archives: the arm FMU and a controller FMU written by ``fmu.export_ssp``, checked against the
standard's schemas, run by FMPy's ``simulate_ssp`` and read back by ``fmu.load_ssp``, with the result of
the diagram they came from."""

from __future__ import annotations

import zipfile
from types import SimpleNamespace

import numpy as np
import pytest

import blocks
import fmu
from bfnn_blocks.cli.export_fmu import arm_diagram

H = 0.01      # communication step [s]
T_END = 1.0
KD = 30.0     # damping gain written into the SSP (the controller FMU's default is 5)
M2 = 1.5      # mass of link 2 written into the SSP (the arm FMU's default differs)


class Damper(blocks.Block):
    """tau = -Kd qdot (joint damping): zero at rest, so a master that starts its connections at 0
    (FMPy's simulate_ssp) and one that starts them at the initial outputs (blocks) agree."""

    symbolic = True

    def __init__(self, name=None):
        super().__init__(name)
        self.declare_input("qdot", 2)
        self.declare_parameter("Kd", 5.0, check=blocks.nonnegative, doc="damping gain [N.m.s/rad]")
        self.declare_output("tau", 2, lambda c: -c.p["Kd"] * c.u["qdot"], feedthrough=("qdot",))


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """(diagram of the two FMU blocks, its context with the SSP's parameter values, ssp path)."""
    root = tmp_path_factory.mktemp("ssp")
    b = blocks.DiagramBuilder("damper")
    b.add(Damper(name="c"))
    b.export_input("c.qdot", name="qdot")
    b.export_output("c.tau", name="tau")
    ctrl = fmu.export_fmu(b.build(), root / "damper.fmu", default_experiment=(0.0, T_END, H))
    arm = fmu.export_fmu(arm_diagram(input="joint"), root / "arm.fmu", default_experiment=(0.0, T_END, H))
    b = blocks.DiagramBuilder("arm_loop")
    b.add(fmu.load_fmu(arm, name="arm", step=H, input_defaults=True))
    b.add(fmu.load_fmu(ctrl, name="ctrl", step=H))
    b.connect("arm.qdot", "ctrl.qdot")
    b.connect("ctrl.tau", "arm.tau_q")
    b.export_output("arm.q", name="q")
    d = b.build()
    ctx = d.create_context()
    ctx.set_parameter("ctrl.c_Kd", KD)
    ctx.set_parameter("arm.arm_m2", M2)
    path = fmu.export_ssp(d, root / "arm_loop.ssp", context=ctx, stop_time=T_END)
    return d, ctx, path


def _native(d, ctx):
    res = blocks.simulate(d, T_END, context=ctx, record=["q"], record_dt=H)
    return res.t, res["q"]


def test_archive_passes_the_ssp_schemas(system, tmp_path):
    from pyssp_standard.ssd import SSD
    from pyssp_standard.ssv import SSV

    _, _, path = system
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path)
    assert {"SystemStructure.ssd", "resources/arm.fmu", "resources/ctrl.fmu", "resources/arm.ssv",
            "resources/ctrl.ssv"} <= names
    ssd = SSD(tmp_path / "SystemStructure.ssd", mode="r")
    ssd.__check_compliance__()  # raises on a schema violation
    assert ssd.check_connections(unconnected_inputs=False, connector_not_in_system=True) == []
    for name in ("arm", "ctrl"):
        SSV(tmp_path / "resources" / f"{name}.ssv", mode="r").__check_compliance__()
    values = {p["name"]: float(p["type_value"].parameter["value"])
              for p in SSV(tmp_path / "resources" / "ctrl.ssv", mode="r").parameters}
    assert values["c.Kd"] == KD


def test_fmpy_simulate_ssp_equals_the_diagram(system):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd

    d, ctx, path = system
    ssd = read_ssd(str(path))
    params = [SimpleNamespace(name=f"{c.name}.{p.name}", value=p.value) for c in ssd.system.elements
              for binding in c.parameterBindings for pset in binding.parameterValues for p in pset.parameters]
    assert any(p.name == "ctrl.c.Kd" and float(p.value) == KD for p in params)
    res = simulate_ssp(str(path), stop_time=T_END, step_size=H, parameter_set=SimpleNamespace(parameters=params))
    t, q = _native(d, ctx)
    # simulate_ssp records after each doStep: its row k (time t_k) holds q(t_{k+1})
    got = np.column_stack([res["arm.q[0]"], res["arm.q[1]"]])
    n = min(len(got), len(q) - 1)
    err = np.max(np.abs(got[:n] - q[1:n + 1]))
    print(f"simulate_ssp vs the diagram of FMU blocks, {n} steps: {err:.1e}")
    assert n >= round(T_END / H) - 1 and err <= 1e-12 and np.ptp(q[:, 0]) > 0.1


def test_load_ssp_gives_the_same_diagram_result(system, tmp_path):
    d, ctx, path = system
    loaded = fmu.load_ssp(path, folder=tmp_path / "unpacked")
    assert set(loaded.flat.leaves) == {"arm", "ctrl"}
    res = blocks.simulate(loaded, T_END, record=["q"], record_dt=H)
    t, q = _native(d, ctx)
    err = np.max(np.abs(res["q"] - q))
    print(f"load_ssp diagram vs the original diagram: {err:.1e}")
    assert np.array_equal(res.t, t) and err == 0.0


def test_a_diagram_with_a_native_block_is_refused(tmp_path):
    from blocks import library as L

    b = blocks.DiagramBuilder("mixed")
    b.add(L.Integrator(x0=0.0, name="i"))
    b.export_output("i.y", name="y")
    b.export_input("i.u", name="u")
    with pytest.raises(fmu.SSPError, match="'i'.*not a co-simulation FMU block") as info:
        fmu.export_ssp(b.build(), tmp_path / "mixed.ssp")
    assert info.value.block == "i" and isinstance(info.value, fmu.FMUError)

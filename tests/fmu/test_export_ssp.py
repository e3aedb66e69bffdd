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


def _rewrite(path, out, edit):
    """A copy of the archive whose SystemStructure.ssd is ``edit(root)`` (lxml), as another tool writes it."""
    from lxml import etree
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "SystemStructure.ssd":
                root = etree.fromstring(data)
                edit(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(item, data)
    return out


SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


def _inline(system_level):
    """Move each component's parameter set file into the .ssd (inline ``ssd:ParameterValues``), at the
    component (the form OMSimulator writes) or at the system with names ``<component>.<variable>``."""
    from lxml import etree

    def edit(root, folder):
        system = root.find(f"{{{SSD}}}System")
        pset = etree.Element(f"{{{SSV_NS}}}ParameterSet", version="1.0", name="inline")
        params = etree.SubElement(pset, f"{{{SSV_NS}}}Parameters")
        for comp in system.iter(f"{{{SSD}}}Component"):
            bindings = comp.find(f"{{{SSD}}}ParameterBindings")
            binding = bindings.find(f"{{{SSD}}}ParameterBinding")
            ssv = etree.parse(str(folder / binding.get("source"))).getroot()
            for p in ssv.iter(f"{{{SSV_NS}}}Parameter"):
                if system_level:
                    p.set("name", f"{comp.get('name')}.{p.get('name')}")
                params.append(p)
            if system_level:
                comp.remove(bindings)
            else:
                del binding.attrib["source"]
                values = etree.SubElement(binding, f"{{{SSD}}}ParameterValues")
                values.append(pset)
                pset = etree.Element(f"{{{SSV_NS}}}ParameterSet", version="1.0", name="inline")
                params = etree.SubElement(pset, f"{{{SSV_NS}}}Parameters")
        if system_level:
            bindings = etree.Element(f"{{{SSD}}}ParameterBindings")
            binding = etree.SubElement(bindings, f"{{{SSD}}}ParameterBinding")
            etree.SubElement(binding, f"{{{SSD}}}ParameterValues").append(pset)
            system.insert([e.tag for e in system].index(f"{{{SSD}}}Elements") + 1, bindings)
    return edit


@pytest.mark.parametrize("system_level", [False, True], ids=["component", "system"])
def test_load_ssp_applies_inline_parameter_values(system, tmp_path, system_level):
    d, ctx, path = system
    files = tmp_path / "files"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(files)
    inline = _rewrite(path, tmp_path / "inline.ssp", lambda root: _inline(system_level)(root, files))
    with zipfile.ZipFile(inline) as zf:
        assert b"ParameterValues" in zf.read("SystemStructure.ssd")
    loaded = fmu.load_ssp(inline, folder=tmp_path / "unpacked")
    res = blocks.simulate(loaded, T_END, record=["q"], record_dt=H)
    t, q = _native(d, ctx)
    assert np.max(np.abs(res["q"] - q)) == 0.0
    default = blocks.simulate(d, T_END, record=["q"], record_dt=H)  # the FMU defaults would differ
    assert np.max(np.abs(default["q"] - q)) > 1e-3


def _transform(tag, **attrib):
    def edit(root):
        for c in root.iter(f"{{{SSD}}}Connection"):
            if c.get("startElement") == "ctrl" and c.get("endElement") == "arm":
                c.append(root.makeelement(f"{{{SSC}}}{tag}", attrib))
    return edit


@pytest.mark.parametrize("factor, offset", [(0.0, 0.0), (2.0, 0.0), (1.0, 0.25)])
def test_load_ssp_applies_a_linear_transformation_of_a_connection(system, tmp_path, factor, offset):
    # the damper's torque reaches the arm as factor * tau + offset (SSP 1.0 LinearTransformation):
    # factor 0 is the arm without torque, factor 2 the damper with twice the gain (exact: tau is linear
    # in Kd and doubling is exact), an offset a constant torque on both joints
    d, ctx, path = system
    out = _rewrite(path, tmp_path / "t.ssp", _transform("LinearTransformation", factor=repr(factor),
                                                        offset=repr(offset)))
    res = blocks.simulate(fmu.load_ssp(out, folder=tmp_path / "u"), T_END, record=["q"], record_dt=H)
    arm = next(blk for p, blk in d.flat.leaves.items() if p == "arm")
    b = blocks.DiagramBuilder("truth")
    b.add(fmu.load_fmu(arm.archive.path, name="arm", step=H, input_defaults=True))
    from blocks import library as L
    if factor == 0.0:
        b.add(L.Constant(np.full(2, offset), name="c"))
        b.connect("c.y", "arm.tau_q")
        truth_ctx = None
    else:
        b.add(fmu.load_fmu(d.flat.leaves["ctrl"].archive.path, name="ctrl", step=H))
        b.connect("arm.qdot", "ctrl.qdot")
        if offset:
            b.add(L.Constant(np.full(2, offset), name="c"))
            b.add(L.Sum("++", shape=(2,), name="s"))
            b.connect("ctrl.tau", "s.u0")
            b.connect("c.y", "s.u1")
            b.connect("s.y", "arm.tau_q")
        else:
            b.connect("ctrl.tau", "arm.tau_q")
    b.export_output("arm.q", name="q")
    truth = b.build()
    tctx = truth.create_context()
    tctx.set_parameter("arm.arm_m2", M2)
    if factor != 0.0:
        tctx.set_parameter("ctrl.c_Kd", KD * factor)
    ref = blocks.simulate(truth, T_END, context=tctx, record=["q"], record_dt=H)
    assert np.max(np.abs(res["q"] - ref["q"])) <= 1e-12
    _, q = _native(d, ctx)
    assert np.max(np.abs(res["q"] - q)) > 1e-4  # the transformation changed the run


@pytest.mark.parametrize("tag", ["BooleanMappingTransformation", "IntegerMappingTransformation",
                                 "EnumerationMappingTransformation"])
def test_load_ssp_refuses_a_mapping_transformation(system, tmp_path, tag):
    _, _, path = system
    out = _rewrite(path, tmp_path / "m.ssp", _transform(tag))
    with pytest.raises(fmu.SSPError, match=tag):
        fmu.load_ssp(out, folder=tmp_path / "u")


def test_system_connectors_are_identifiers_and_the_step_is_where_omsimulator_reads_it(system, tmp_path):
    import re

    from lxml import etree
    _, _, path = system
    with zipfile.ZipFile(path) as zf:
        root = etree.fromstring(zf.read("SystemStructure.ssd"))
    system_el = root.find(f"{{{SSD}}}System")
    names = [c.get("name") for c in system_el.find(f"{{{SSD}}}Connectors")]
    assert names == ["q_0", "q_1"] and all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", n) for n in names)
    oms = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
    master = system_el.find(f"{{{SSD}}}Annotations/{{{SSC}}}Annotation[@type='org.openmodelica']/"
                            f"{{{oms}}}Annotations/{{{oms}}}SimulationInformation/{{{oms}}}FixedStepMaster")
    assert master is not None and float(master.get("stepSize")) == H
    assert etree.tostring(master).startswith(b"<oms:FixedStepMaster")
    exp = root.find(f"{{{SSD}}}DefaultExperiment")
    assert float(exp.get("startTime")) == 0.0 and float(exp.get("stopTime")) == T_END

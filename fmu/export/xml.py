"""``modelDescription.xml`` (FMI 2.0 and 3.0) and ``buildDescription.xml`` from a :class:`Layout`."""

from __future__ import annotations

import datetime
import xml.etree.ElementTree as ET
from typing import Sequence

from blocks.schemes import ERROR_CONTROLLED, FIXED_STEP

from .layout import FmuVariable, Layout, array_groups

__all__ = ["model_description", "build_description"]

_LOG_CATEGORIES = (("logStatusWarning", "Warnings"),
                   ("logStatusDiscard", "Discarded steps (non-finite state, step size underflow)"),
                   ("logStatusError", "Errors, e.g. calls in the wrong state"))


def _num(value: float) -> str:
    return repr(float(value))


def _units(layout: Layout) -> list[str]:
    units = []
    for v in layout.variables:
        if v.unit and v.unit not in units:
            units.append(v.unit)
    return units


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _header(root: ET.Element, layout: Layout, generation_tool: str, description: str) -> None:
    root.set("modelName", layout.model.name)
    if description:
        root.set("description", description)
    root.set("generationTool", generation_tool)
    root.set("generationDateAndTime",
             datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
    root.set("variableNamingConvention", "structured")


def _common_tail(root: ET.Element, layout: Layout, default_experiment: Sequence[float]) -> None:
    units = _units(layout)
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ud, "Unit", name=u)
    lc = ET.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES:
        ET.SubElement(lc, "Category", name=name, description=text)
    start, stop, step = default_experiment
    attrs = {"startTime": _num(start), "stopTime": _num(stop), "stepSize": _num(step)}
    if layout.method in ERROR_CONTROLLED:
        attrs["tolerance"] = _num(layout.variables[layout.vr_rtol].start)
    elif layout.interface == "me":
        attrs["tolerance"] = "1e-06"
    ET.SubElement(root, "DefaultExperiment", attrs)


def _variable_attrs(v: FmuVariable) -> dict[str, str]:
    attrs = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        attrs["description"] = v.description
    attrs["causality"] = v.causality
    attrs["variability"] = v.variability
    if v.initial and v.causality != "parameter":  # parameters: initial="exact" is the only (default) choice
        attrs["initial"] = v.initial
    return attrs


def _fmi2(layout: Layout, token: str, sources: Sequence[str], generation_tool: str, description: str,
          default_experiment: Sequence[float]) -> ET.Element:
    root = ET.Element("fmiModelDescription", fmiVersion="2.0")
    _header(root, layout, generation_tool, description)
    keys = list(root.attrib)
    root.attrib = {k: root.attrib[k] for k in keys[:2]} | {"guid": token} | {k: root.attrib[k] for k in keys[2:]}
    root.set("numberOfEventIndicators", str(len(layout.by_kind("indicator"))))
    common = dict(modelIdentifier=layout.model.name, needsExecutionTool="false",
                  canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="false",
                  canGetAndSetFMUstate="true", canSerializeFMUstate="true", providesDirectionalDerivative="true")
    if layout.interface == "me":
        cs = ET.SubElement(root, "ModelExchange", {**dict(list(common.items())[:2]),
                                                   "completedIntegratorStepNotNeeded": "true",
                                                   **dict(list(common.items())[2:])})
    else:
        cs = ET.SubElement(root, "CoSimulation", {**dict(list(common.items())[:2]),
                                                  "canHandleVariableCommunicationStepSize": "true",
                                                  "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
                                                  "canRunAsynchronuously": "false", **dict(list(common.items())[2:])})
    sf = ET.SubElement(cs, "SourceFiles")
    for s in sources:
        ET.SubElement(sf, "File", name=s)
    _common_tail(root, layout, default_experiment)
    mv = ET.SubElement(root, "ModelVariables")
    # FMI 2 has no time variable here, so the 1-based index of a variable equals its value reference.
    declared = [v for v in layout.variables if v.kind != "time"]
    for v in declared:
        sv = ET.SubElement(mv, "ScalarVariable", _variable_attrs(v))
        real = {}
        if v.start is not None:
            real["start"] = _num(v.start)
        if v.unit:
            real["unit"] = v.unit
        if v.derivative_of is not None:
            real["derivative"] = str(v.derivative_of)
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")

    def deps(vr: int, table: dict[int, list[int]]) -> str:
        return " ".join(str(d) for d in table[vr] if d != 0)

    for tag, kinds, table in (("Outputs", ("output",), layout.step_dependencies),
                              ("Derivatives", ("derivative",), layout.step_dependencies),
                              ("InitialUnknowns", ("derivative", "output"), layout.initial_dependencies)):
        unknowns = sorted(layout.by_kind(*kinds), key=lambda v: v.vr)
        if not unknowns:
            continue
        el = ET.SubElement(ms, tag)
        for v in unknowns:
            ET.SubElement(el, "Unknown", index=str(v.vr), dependencies=deps(v.vr, table))
    return root


def _fmi3(layout: Layout, token: str, generation_tool: str, description: str,
          default_experiment: Sequence[float]) -> ET.Element:
    root = ET.Element("fmiModelDescription", fmiVersion="3.0")
    _header(root, layout, generation_tool, description)
    keys = list(root.attrib)
    root.attrib = ({k: root.attrib[k] for k in keys[:2]} | {"instantiationToken": token}
                   | {k: root.attrib[k] for k in keys[2:]})
    if layout.interface == "me":
        ET.SubElement(root, "ModelExchange", {"modelIdentifier": layout.model.name,
                                              "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                                              "providesDirectionalDerivatives": "true",
                                              "providesAdjointDerivatives": "true",
                                              "needsCompletedIntegratorStep": "false"})
    else:
        cs_attrs = {"modelIdentifier": layout.model.name, "canHandleVariableCommunicationStepSize": "true",
                    "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                    "providesDirectionalDerivatives": "true", "providesAdjointDerivatives": "true",
                    "hasEventMode": "false", "providesIntermediateUpdate": "false",
                    "canReturnEarlyAfterIntermediateUpdate": "false", "maxOutputDerivativeOrder": "0"}
        if layout.method in FIXED_STEP:
            cs_attrs["fixedInternalStepSize"] = _num(layout.variables[layout.vr_h].start)
        ET.SubElement(root, "CoSimulation", cs_attrs)
    _common_tail(root, layout, default_experiment)
    mv = ET.SubElement(root, "ModelVariables")
    arrays = array_groups(layout)
    head_of = {vr: head for head, (_, _, vrs) in arrays.items() for vr in vrs}
    for v in layout.variables:
        if v.vr in head_of and v.vr not in arrays:
            continue  # an element of an array variable, declared with its head
        attrs = _variable_attrs(v)
        dims: tuple[int, ...] = ()
        if v.vr in arrays:
            attrs["name"], dims, vrs = arrays[v.vr]
            starts = [layout.variables[e].start for e in vrs]
            if v.start is not None:
                attrs["start"] = " ".join(_num(x) for x in starts)
        elif v.start is not None:
            attrs["start"] = _num(v.start)
        if v.unit:
            attrs["unit"] = v.unit
        if v.derivative_of is not None:
            attrs["derivative"] = str(v.derivative_of)
        el = ET.SubElement(mv, "Float64", attrs)
        for n in dims:
            ET.SubElement(el, "Dimension", start=str(n))
    ms = ET.SubElement(root, "ModelStructure")

    def deps(vr: int, table: dict[int, list[int]]) -> str:
        elements = arrays[vr][2] if vr in arrays else [vr]
        seen: list[int] = []
        for e in elements:
            for d in table[e]:
                d = head_of.get(d, d)
                if d not in seen:
                    seen.append(d)
        return " ".join(str(d) for d in seen)

    for tag, kinds, table in (("Output", ("output",), layout.step_dependencies),
                              ("ContinuousStateDerivative", ("derivative",), layout.step_dependencies),
                              ("InitialUnknown", ("derivative", "output"), layout.initial_dependencies),
                              ("EventIndicator", ("indicator",), layout.step_dependencies)):
        for v in sorted(layout.by_kind(*kinds), key=lambda v: v.vr):
            if v.vr in head_of and v.vr not in arrays:
                continue
            ET.SubElement(ms, tag, valueReference=str(v.vr), dependencies=deps(v.vr, table))
    return root


def model_description(layout: Layout, *, fmi_version: int, token: str, sources: Sequence[str],
                      generation_tool: str, description: str, default_experiment: Sequence[float]) -> str:
    """Text of ``modelDescription.xml`` for FMI ``fmi_version`` (2 or 3)."""
    if fmi_version == 2:
        root = _fmi2(layout, token, sources, generation_tool, description, default_experiment)
    else:
        root = _fmi3(layout, token, generation_tool, description, default_experiment)
    return _to_text(root)


def build_description(layout: Layout, sources: Sequence[str]) -> str:
    """Text of FMI 3 ``sources/buildDescription.xml`` (read by ``fmpy.build.build_platform_binary``)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=layout.model.name)
    sfs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for s in sources:
        ET.SubElement(sfs, "SourceFile", name=s)
    ET.SubElement(bc, "Library", name="m", description="C math library (libm)")
    return _to_text(root)

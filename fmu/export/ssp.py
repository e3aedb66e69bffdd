"""SSP 1.0 archives (System Structure and Parameterization) of diagrams of co-simulation FMU blocks.

:func:`export_ssp` writes a diagram whose blocks are all co-simulation FMU blocks
(:func:`fmu.load_fmu`) as an ``.ssp`` archive: ``SystemStructure.ssd`` (components, their
connectors, the connections, the diagram's exported inputs and outputs as system connectors),
the FMUs under ``resources/``, and one parameter set (``resources/<component>.ssv``) per
component with the parameter values of the diagram's context, bound to the component.
:func:`load_ssp` reads such an archive back into a diagram of FMU blocks. The files are
written and read with the ``pyssp-standard`` package (which also checks them against the
standard's schemas).

The communication step of each FMU block is kept in a system annotation of type
``org.bfnn-cosim.communication-steps`` (SSP 1.0 has no field for it); the shortest of them is also
written as the fixed step of OMSimulator's master (annotation ``org.openmodelica``). System
connectors of a port of several elements are named ``<port>_<i>`` (valid identifiers). Reading,
:func:`load_ssp` applies parameter sets in files and inline (``ssd:ParameterValues``, of the
components or of the system) and linear connection transformations; it refuses Boolean, Integer
and enumeration mappings and parameter mappings with :class:`SSPError`.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FMUExportError

__all__ = ["export_ssp", "load_ssp", "SSPError"]

_STEPS = "org.bfnn-cosim.communication-steps"
_NS = "{urn:bfnn-cosim:ssp}"  # an annotation holds one element, in a namespace of its own
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"


class SSPError(FMUExportError):
    """A diagram cannot be written as an SSP archive, or an archive cannot be read into a diagram."""


def _pyssp() -> Any:
    try:
        import pyssp_standard
        import pyssp_standard.ssd
        import pyssp_standard.ssp
        import pyssp_standard.ssv
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise SSPError("SSP support needs the pyssp-standard package (pip install pyssp-standard).") from exc
    return pyssp_standard


def _fmu_leaves(diagram: Any) -> dict[str, Any]:
    from ..importer.base import FMUBlockBase

    leaves = dict(diagram.flat.leaves)
    for path, block in leaves.items():
        if not isinstance(block, FMUBlockBase) or block.kind != "cs":
            raise SSPError(f"Block '{path}' ({type(block).__name__}) is not a co-simulation FMU block; an SSP "
                           f"archive holds FMUs only. Export the block as an FMU (fmu.export_fmu) and add it with "
                           f"fmu.load_fmu(..., kind='cs').", block=path)
    if not leaves:
        raise SSPError("The diagram has no blocks; an SSP archive needs at least one FMU.")
    return leaves


def _component_names(paths: list[str]) -> dict[str, str]:
    names: dict[str, str] = {}
    for path in paths:
        name = path.replace(".", "_")
        if name in names.values():
            raise SSPError(f"Blocks '{path}' and another one both become SSP component '{name}'; rename one.",
                           block=path)
        names[path] = name
    return names


def export_ssp(diagram: Any, path: str | os.PathLike, *, context: Any = None, start_time: float = 0.0,
               stop_time: float = 1.0) -> Path:
    """Write a diagram of co-simulation FMU blocks as an SSP 1.0 archive.

    Parameters
    ----------
    diagram : blocks.Diagram
        Every leaf block is a co-simulation FMU block (:func:`fmu.load_fmu`); nested diagrams are
        flattened (component names are the block paths with ``.`` replaced by ``_``).
    path : str or os.PathLike
        The ``.ssp`` file to write; its folder must exist.
    context : blocks.Context, optional
        Source of the parameter values written to the parameter sets (default: the diagram's
        defaults).
    start_time, stop_time : float
        The ``DefaultExperiment`` of the system [s].

    Returns
    -------
    pathlib.Path
        The written archive.

    Raises
    ------
    SSPError
        A block is not a co-simulation FMU block, two blocks map to one component name, or the
        output folder does not exist.
    """
    ps = _pyssp()
    from pyssp_standard.common_content_ssc import Annotation
    from pyssp_standard.ssd import Component, Connection, Connector, DefaultExperiment, ParameterBinding, System

    out = Path(path)
    if not out.parent.is_dir():
        raise SSPError(f"Folder {str(out.parent)!r} of the output SSP does not exist.")
    leaves = _fmu_leaves(diagram)
    names = _component_names(list(leaves))
    ctx = context if context is not None else diagram.create_context()
    flat = diagram.flat
    system = System(name=str(diagram.name or "system"))
    with tempfile.TemporaryDirectory(prefix="bfnn_ssp_") as tmp:
        if out.exists():
            out.unlink()
        with ps.ssp.SSP(out, mode="w") as archive:
            steps = Annotation(_STEPS)
            from lxml import etree

            step_list = etree.Element(_NS + "CommunicationSteps")
            steps.add_element(step_list)
            for bpath, block in leaves.items():
                comp = Component()
                comp.name, comp.component_type = names[bpath], _FMU_TYPE
                comp.source = f"resources/{comp.name}.fmu"
                # an unconnected input keeps its start value and gets no connector: importers such as
                # FMPy's simulate_ssp would otherwise feed it from whatever connection they saw last
                wired = [p for p in block.input_ports if (bpath, p) in flat.sources or (bpath, p) in flat.external]
                for port, kind in [(p, "input") for p in wired] + [(p, "output") for p in block.output_ports]:
                    comp.connectors += [Connector(name=v, kind=kind) for v in block.port_variables[port]]
                ssv_file = Path(tmp) / f"{comp.name}.ssv"
                with ps.ssv.SSV(ssv_file, mode="w") as ssv:
                    ssv.name = comp.name
                    for pname, fmu_names in block.parameter_variables.items():
                        values = np.asarray(ctx.params[bpath][pname], dtype=float).reshape(-1)
                        for v, value in zip(fmu_names, values):
                            comp.connectors.append(Connector(name=v, kind="parameter"))
                            ssv.parameters.append(_real(v, float(value)))
                archive.add_resource(ssv_file)
                comp.parameter_bindings = [ParameterBinding(source=f"resources/{comp.name}.ssv")]
                fmu_copy = Path(tmp) / f"{comp.name}.fmu"
                shutil.copyfile(block.archive.path, fmu_copy)
                archive.add_resource(fmu_copy)
                etree.SubElement(step_list, _NS + "Step", component=comp.name, value=repr(float(block.step)))
                system.elements.append(comp)
            for (dst, dport), (src, sport) in flat.sources.items():
                for a, b in zip(leaves[src].port_variables[sport], leaves[dst].port_variables[dport]):
                    system.connections.append(Connection(start_element=names[src], start_connector=a,
                                                         end_element=names[dst], end_connector=b))
            for (dst, dport), ext in flat.external.items():
                for i, b in enumerate(leaves[dst].port_variables[dport]):
                    connector = _system_connector(ext, i, len(leaves[dst].port_variables[dport]))
                    if connector not in [c.name for c in system.connectors]:
                        system.connectors.append(Connector(name=connector, kind="input"))
                    system.connections.append(Connection(start_connector=connector, end_element=names[dst],
                                                         end_connector=b))
            for ext, (src, sport) in flat.outputs.items():
                variables = leaves[src].port_variables[sport]
                for i, a in enumerate(variables):
                    connector = _system_connector(ext, i, len(variables))
                    system.connectors.append(Connector(name=connector, kind="output"))
                    system.connections.append(Connection(start_element=names[src], start_connector=a,
                                                         end_connector=connector))
            system.annotations.add_annotation(steps)
            system.annotations.add_annotation(_oms_annotation(min(float(blk.step) for blk in leaves.values())))
            with archive.system_structure as ssd:
                ssd.name, ssd.version, ssd.system = system.name, "1.0", system
                ssd.default_experiment = DefaultExperiment()
                ssd.default_experiment.start_time, ssd.default_experiment.stop_time = start_time, stop_time
    return out


def _real(name: str, value: float) -> dict:
    from pyssp_standard.parameter_types import ParameterType

    ptype = ParameterType("Real", {"value": repr(value)})
    ptype.parameter = {k: v for k, v in ptype.parameter.items() if v is not None}  # no unit="None" attribute
    return {"name": name, "type_name": "Real", "type_value": ptype}


def _system_connector(name: str, i: int, n: int) -> str:
    # a valid identifier: OMSimulator refuses "u[0]" as a system connector name
    return name if n == 1 else f"{name}_{i}"


def _oms_annotation(step: float) -> Any:
    """The system annotation OMSimulator reads its fixed communication step from."""
    from lxml import etree
    from pyssp_standard.common_content_ssc import Annotation

    annotation = Annotation("org.openmodelica")
    tree = etree.Element(etree.QName(_OMS, "Annotations"), nsmap={"oms": _OMS})
    info = etree.SubElement(tree, etree.QName(_OMS, "SimulationInformation"))
    etree.SubElement(info, etree.QName(_OMS, "FixedStepMaster"), description="oms-ma", stepSize=repr(float(step)))
    annotation.add_element(tree)
    return annotation


_EXTRACTED: list[str] = []


def _cleanup() -> None:  # pragma: no cover - runs at interpreter exit
    for folder in _EXTRACTED:
        shutil.rmtree(folder, ignore_errors=True)


atexit.register(_cleanup)


def load_ssp(path: str | os.PathLike, *, folder: str | os.PathLike | None = None) -> Any:
    """Read an SSP archive of co-simulation FMUs into a diagram of FMU blocks.

    Each component becomes a :func:`fmu.load_fmu` block named after it, with the communication
    step the archive records (else the FMU's default step); the values of its bound parameter
    set are written to the FMU before initialization (as ``start_values``, so those parameters
    are not block parameters), connections become diagram connections, and system connectors
    become the diagram's exported inputs and outputs (elements ``u[0]``, ``u[1]`` as one port
    ``u`` of shape ``(2,)`` when they connect to one port).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.ssp`` archive.
    folder : str or os.PathLike, optional
        Where the FMUs are unpacked (kept for the diagram's lifetime); default: a temporary
        folder removed when the interpreter exits.

    Returns
    -------
    blocks.Diagram
        The system as a diagram.

    Raises
    ------
    SSPError
        The archive is missing, has no system, or holds a component that is not an FMU.
    """
    import blocks

    from ..importer.load import load_fmu

    ps = _pyssp()
    src = Path(path)
    if not src.is_file():
        raise SSPError(f"SSP file '{src}' does not exist; check the path.")
    target = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="bfnn_ssp_"))
    if folder is None:
        _EXTRACTED.append(str(target))
    target.mkdir(parents=True, exist_ok=True)
    import zipfile

    with zipfile.ZipFile(src) as zf:
        zf.extractall(target)
    ssd = ps.ssd.SSD(target / "SystemStructure.ssd", mode="r")
    if ssd.system is None:
        raise SSPError(f"'{src}' has no <System> in SystemStructure.ssd.")
    system = ssd.system
    steps = _steps(system)
    # a binding of the system itself names its parameters "<component>.<variable>"; the component's
    # own bindings take precedence
    system_values = _binding_values(system.parameter_bindings or [], target, src, system.name or "system")
    transforms = _transformations(target / "SystemStructure.ssd", src)
    b = blocks.DiagramBuilder(system.name or src.stem)
    blocks_by_name: dict[str, Any] = {}
    for comp in system.elements:
        if getattr(comp, "component_type", _FMU_TYPE) not in (None, _FMU_TYPE) or not getattr(comp, "source", None):
            raise SSPError(f"Component '{getattr(comp, 'name', '?')}' of '{src}' is not an FMU; load_ssp reads "
                           f"systems of FMUs only.", block=getattr(comp, "name", None))
        values = _binding_values(comp.parameter_bindings or [], target, src, comp.name)
        for name, value in system_values.items():
            head, _, rest = name.partition(".")
            if head == comp.name and rest:
                values.setdefault(rest, value)
        from fmpy import read_model_description

        md = read_model_description(str(target / comp.source), validate=False)
        tunable = [v.name for v in md.modelVariables if v.causality == "parameter" and v.name not in values
                   and v.type in ("Real", "Float64")]
        block = load_fmu(target / comp.source, name=comp.name, kind="cs", step=steps.get(comp.name),
                         parameters=tunable, start_values=values, input_defaults=True)
        blocks_by_name[comp.name] = b.add(block)
    port_of: dict[tuple[str, str], tuple[str, int]] = {}
    for name, block in blocks_by_name.items():
        for port, variables in block.port_variables.items():
            for i, v in enumerate(variables):
                port_of[(name, v)] = (port, i)
    wired: dict[tuple[str, str, str, str], list[tuple[int, int, float, float]]] = {}
    inputs: dict[str, list[str]] = {}
    outputs: dict[str, tuple[str, str]] = {}

    def base(element: str, connector: str, system_connector: str) -> str:
        # "u[1]" or "u_1" feeding element 1 of a port of several elements is element 1 of system port "u"
        port, i = port_of[(element, connector)]
        if len(blocks_by_name[element].port_variables[port]) > 1:
            for suffix in (f"[{i}]", f"_{i}"):
                if system_connector.endswith(suffix):
                    return system_connector[: -len(suffix)]
        return system_connector

    for c in system.connections:
        for element, connector in ((c.start_element, c.start_connector), (c.end_element, c.end_connector)):
            if element and (element, connector) not in port_of:
                raise SSPError(f"Connection {c} of '{src}' names connector '{connector}' of component '{element}', "
                               f"which its FMU has no input or output for.", block=element)
        factor, offset = transforms.get((c.start_element or "", c.start_connector, c.end_element or "",
                                         c.end_connector), (1.0, 0.0))
        if c.start_element and c.end_element:
            (sp, si), (dp, di) = port_of[(c.start_element, c.start_connector)], port_of[(c.end_element,
                                                                                           c.end_connector)]
            wired.setdefault((c.start_element, sp, c.end_element, dp), []).append((si, di, factor, offset))
        elif (factor, offset) != (1.0, 0.0):
            raise SSPError(f"Connection {c} of '{src}' has a transformation on a system connector; load_ssp "
                           f"applies transformations between components only.", block=c.end_element or c.start_element)
        elif c.end_element:
            dp, _ = port_of[(c.end_element, c.end_connector)]
            name = base(c.end_element, c.end_connector, c.start_connector)
            target_port = f"{c.end_element}.{dp}"
            if target_port not in inputs.setdefault(name, []):
                inputs[name].append(target_port)
        elif c.start_element:
            sp, _ = port_of[(c.start_element, c.start_connector)]
            outputs[base(c.start_element, c.start_connector, c.end_connector)] = (c.start_element, sp)
    for (se, sp, de, dp), links in wired.items():
        _connect(b, blocks_by_name, (se, sp), (de, dp), links, src)
    for name, targets in inputs.items():
        b.export_input(targets if len(targets) > 1 else targets[0], name=name)
    for name, (element, port) in outputs.items():
        b.export_output(f"{element}.{port}", name=name)
    return b.build()


def _binding_values(bindings: list, folder: Path, src: Path, owner: str) -> dict[str, float]:
    """Values of parameter bindings: a parameter set file (``source``) or inline ``ssd:ParameterValues``."""
    from pyssp_standard.ssv import SSV

    values: dict[str, float] = {}
    for binding in bindings:
        if binding.parameter_mapping is not None:
            raise SSPError(f"The parameter binding of '{owner}' in '{src}' has a parameter mapping; load_ssp reads "
                           f"parameter values by their own names only. Rename them in the parameter set instead.",
                           block=owner)
        if binding.source:
            parameters = SSV(folder / binding.source, mode="r").parameters
        elif binding.ssv is not None:
            parameters = binding.ssv.parameters
        else:
            continue
        prefix = binding.prefix or ""
        for p in parameters:
            kind, raw = p["type_name"], p["type_value"].parameter.get("value")
            if kind not in ("Real", "Float64", "Integer", "Boolean") or raw is None:
                raise SSPError(f"Parameter '{p['name']}' of '{owner}' in '{src}' is of type {kind}; load_ssp sets "
                               f"Real, Integer and Boolean values only.", block=owner, parameter=p["name"])
            value = (1.0 if str(raw).lower() in ("true", "1") else 0.0) if kind == "Boolean" else float(raw)
            values[prefix + p["name"]] = value
    return values


def _transformations(ssd_file: Path, src: Path) -> dict[tuple[str, str, str, str], tuple[float, float]]:
    """(factor, offset) of each connection of the top system with a ``ssc:LinearTransformation``.

    pyssp-standard does not read transformations; they are taken from the XML. The mappings of
    Boolean, Integer and enumeration values are refused: the FMU blocks' ports are real-valued.
    """
    from lxml import etree

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    out: dict[tuple[str, str, str, str], tuple[float, float]] = {}
    root = etree.parse(str(ssd_file)).getroot()
    for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", ns):
        key = (c.get("startElement") or "", c.get("startConnector"), c.get("endElement") or "", c.get("endConnector"))
        for t in c:
            tag = etree.QName(t).localname
            if tag == "LinearTransformation":
                out[key] = (float(t.get("factor", "1.0")), float(t.get("offset", "0.0")))
            elif tag.endswith("MappingTransformation"):
                raise SSPError(f"Connection {key[0]}.{key[1]} -> {key[2]}.{key[3]} of '{src}' has a {tag}; the FMU "
                               f"blocks' ports carry real values, so load_ssp applies linear transformations only. "
                               f"Remove the mapping or map the values inside the FMU.", block=key[2] or key[0])
    return out


def _connect(b: Any, blocks_by_name: dict[str, Any], start: tuple[str, str], end: tuple[str, str],
             links: list[tuple[int, int, float, float]], src: Path) -> None:
    """Wire port ``start`` to port ``end``: element i to element i, through ``factor * u + offset`` blocks."""
    from blocks import library as L

    (se, sp), (de, dp) = start, end
    n = len(blocks_by_name[de].port_variables[dp])
    if sorted(di for _, di, _, _ in links) != list(range(n)) or any(si != di for si, di, _, _ in links) or \
            len(blocks_by_name[se].port_variables[sp]) != n:
        raise SSPError(f"The connections from {se}.{sp} to {de}.{dp} in '{src}' do not join element i to element "
                       f"i of ports of the same size; load_ssp wires whole ports.", block=de)
    factor, offset = np.ones(n), np.zeros(n)
    for _, di, f, o in links:
        factor[di], offset[di] = f, o
    if np.all(factor == 1.0) and np.all(offset == 0.0):
        b.connect(f"{se}.{sp}", f"{de}.{dp}")
        return
    shape = blocks_by_name[de].input_ports[dp].shape
    name = f"{se}_{sp}_to_{de}_{dp}"
    if shape == ():
        gain = b.add(L.Gain(float(factor[0]), shape=(), name=name + "_factor"))
    elif len(shape) == 1:
        gain = b.add(L.Gain(np.diag(factor), name=name + "_factor"))
    else:
        raise SSPError(f"Port {de}.{dp} of shape {shape}: load_ssp transforms scalar and vector ports only.",
                       block=de)
    b.connect(f"{se}.{sp}", f"{gain.name}.u")
    out = f"{gain.name}.y"
    if np.any(offset != 0.0):
        bias = b.add(L.Constant(float(offset[0]) if shape == () else offset, name=name + "_offset"))
        add = b.add(L.Sum("++", shape=shape, name=name + "_sum"))
        b.connect(out, f"{add.name}.u0")
        b.connect(f"{bias.name}.y", f"{add.name}.u1")
        out = f"{add.name}.y"
    b.connect(out, f"{de}.{dp}")


def _steps(system: Any) -> dict[str, float]:
    steps: dict[str, float] = {}
    root = system.annotations.element()
    for annotation in root:
        if annotation.get("type") == _STEPS:
            for item in annotation.iter(_NS + "Step"):
                steps[item.get("component")] = float(item.get("value"))
    return steps

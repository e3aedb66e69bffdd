"""Export a :class:`fmu.SymbolicModel` as a native, Python-free FMU (FMI 2.0 or 3.0, co-simulation or
model exchange)."""

from __future__ import annotations

import math
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Literal, Sequence

from blocks.errors import BlocksError, OutputFileError, suggest
from blocks.files import atomic_write, output_error
from blocks.schemes import ERROR_CONTROLLED, FIXED_STEP, SCHEMES
from blocks.toolchain import c_compiler  # CC is read one way for every compile path

from .errors import (CompilationError, CompilerNotFoundError, FMUExportError, FMUWriteError, InvalidModelError,
                     NoOutputsError)
from .c_sources import C_DIR, casadi_source, model_data_header, model_step_header, model_token
from .layout import build_layout
from .xml import build_description, model_description
from .model import SymbolicModel

__all__ = ["export_fmu", "binary_platform"]

_CORE_SOURCES = ("core.c", "step.c", "state.c")
#: The standard's headers, kept verbatim under ``c/vendor/fmiN/`` and copied flat into ``sources/``.
_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
            3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}


def binary_platform(fmi_version: int) -> tuple[str, str]:
    """``(binaries/ folder name, shared-library suffix)`` of this machine for FMI 2 or 3.

    Raises
    ------
    FMUExportError
        On a platform for which the FMI standard names no binary folder that we can build.
    """
    system, machine = platform.system(), platform.machine().lower()
    arch = {"x86_64": "x86_64", "amd64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}.get(machine)
    if system == "Linux" and arch:
        if fmi_version == 2:
            if arch != "x86_64":
                raise FMUExportError("FMI 2.0 defines no binary folder for Linux on aarch64; export "
                                        "with fmi_version=3 (aarch64-linux).")
            return "linux64", ".so"
        return f"{arch}-linux", ".so"
    if system == "Darwin" and arch:
        return ("darwin64" if fmi_version == 2 else f"{arch}-darwin"), ".dylib"
    raise FMUExportError(f"Building FMU binaries on {system}/{machine} is not supported by export_fmu; "
                            f"the sources/ folder of an FMU built elsewhere can be compiled there with "
                            f"fmpy.build.build_platform_binary.")


def _is_diagram(obj: Any) -> bool:
    try:
        from blocks import Diagram
    except ImportError:  # pragma: no cover - blocks is part of this distribution
        return False
    return isinstance(obj, Diagram)


def _compiler() -> list[str]:
    try:
        return c_compiler()
    except BlocksError as exc:
        raise CompilerNotFoundError(str(exc)) from None


def _compile(sources: Sequence[Path], include: Path, output: Path) -> None:
    command = _compiler() + ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-I", str(include)]
    command += [str(s) for s in sources] + ["-o", str(output), "-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, timeout=300)
    except OSError as exc:
        raise CompilerNotFoundError(f"Could not run the C compiler {command[0]!r} ({exc}); set the CC "
                                    f"environment variable to a working C compiler.") from exc
    if proc.returncode != 0:
        raise CompilationError(f"The C compiler failed (exit {proc.returncode}) building {output.name}:\n"
                               f"{proc.stderr.strip()[-4000:]}", stderr=proc.stderr, command=command)


def _check_options(model: SymbolicModel, fmi_version: int, step: float, method: str, rtol: float,
                   atol: float, default_experiment: Sequence[float] | None,
                   kind: str) -> tuple[float, float, float]:
    if not isinstance(model, SymbolicModel):
        raise InvalidModelError(f"export_fmu needs a fmu.SymbolicModel or a blocks.Diagram, got "
                                f"{type(model).__name__}; build one with fmu.SymbolicModel(...) or "
                                f"fmu.SymbolicModel.from_diagram(diagram).")
    if kind not in ("cs", "me"):
        raise InvalidModelError(f"kind must be 'cs' (co-simulation) or 'me' (model exchange), got {kind!r}."
                                f"{suggest(str(kind), ['cs', 'me'])}", block=model.name)
    if model.ny == 0:
        raise NoOutputsError(f"Model '{model.name}' has no outputs, so its FMU would show nothing to an importer; "
                             f"export the signals of interest first (DiagramBuilder.export_output(...), or the "
                             f"outputs= table of fmu.SymbolicModel).", block=model.name)
    if fmi_version not in (2, 3):
        raise InvalidModelError(f"fmi_version must be 2 or 3, got {fmi_version!r}.", block=model.name)
    if method not in SCHEMES:
        hint = (" 'rk45' is scipy's RK45 in blocks.simulate, which an FMU does not contain; the FMU's own "
                "error-controlled method is method='dopri5' (Dormand-Prince 5(4)).") if method == "rk45" else \
            suggest(str(method), list(SCHEMES))
        raise InvalidModelError(f"method must be a fixed-step scheme ({', '.join(FIXED_STEP)}) or an "
                                f"error-controlled one ({', '.join(ERROR_CONTROLLED)}), got {method!r}.{hint}",
                                block=model.name)
    for label, value in (("step", step), ("rtol", rtol), ("atol", atol)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InvalidModelError(f"{label} must be a finite number > 0, got {value!r}.", block=model.name)
    if default_experiment is None:
        return 0.0, 10.0, float(step)
    try:
        start, stop, dt = (float(v) for v in default_experiment)
    except (TypeError, ValueError) as exc:
        raise InvalidModelError(f"default_experiment must be (start, stop, step) in seconds, got "
                                f"{default_experiment!r}.", block=model.name) from exc
    if not (math.isfinite(start) and math.isfinite(stop) and stop > start and dt > 0):
        raise InvalidModelError(f"default_experiment (start, stop, step) needs stop > start and step > 0, got "
                                f"{default_experiment!r}.", block=model.name)
    return start, stop, dt


def export_fmu(model: Any, path: str | os.PathLike, *, fmi_version: Literal[2, 3] = 2,
               step: float = 1e-3, method: str = "rk4", rtol: float = 1e-8,
               atol: float = 1e-10, description: str | None = None,
               default_experiment: Sequence[float] | None = None,
               generation_tool: str = "bfnn-cosim fmu.export_fmu", kind: Literal["cs", "me"] = "cs",
               arrays: bool = False, **unknown: Any) -> Path:
    """Write a native FMU of ``model`` (co-simulation or model exchange); the binary needs only libc and libm.

    With ``kind="me"`` the FMU is a model-exchange FMU: the importer integrates the states
    (``fmi2GetDerivatives`` / ``fmi3GetContinuousStateDerivatives``) and watches the event
    indicators, one per declared witness event of the model (``SymbolicModel.events``); ``step``,
    ``method``, ``rtol`` and ``atol`` do not apply. The rest of this paragraph is about co-simulation.

    Inside ``doStep`` the inputs are held constant and the ODE is integrated with a fixed-step
    scheme of :mod:`blocks.schemes` (``"rk4"`` by default; ``"euler"``, ``"heun"``,
    ``"ralston3"``, ``"rk38"``: the same step as ``blocks.simulate(solver=...)``) at the fixed
    internal step ``step`` (parameter ``fixedInternalStepSize``, whole steps and one short last
    step per communication step), or with ``method="dopri5"`` by Dormand-Prince 5(4) with error
    control (parameters ``maxInternalStepSize``, ``relativeTolerance``, ``absoluteTolerance``).
    States are exposed as local variables with ``initial="exact"``
    (settable before initialization), together with their derivatives ``der(...)``. With dopri5 a
    tolerance passed to ``fmi2SetupExperiment`` / ``fmi3EnterInitializationMode`` replaces
    ``relativeTolerance``. Witness events do not change the trajectory and are stepped over inside
    ``doStep``, as the engine's fixed-step solvers do. A diagram with periodic updates (sample
    times: holds, discrete transfer functions) exports its held outputs and discrete states as
    local discrete variables: the updates due at the start time run when initialization ends, and
    ``doStep`` splits its integration at the hits inside it and runs their updates there, so the
    outputs at a communication point are those after its updates, as in the engine's results.

    The FMU enforces the parameter checks the model declares (``Parameter.check``,
    ``SymbolicModel.positive_definite``; from a diagram: the blocks' ``blocks.positive``,
    ``blocks.nonnegative`` and ``blocks.positive_definite`` checks): a value that breaks one is
    refused by ``fmi2SetReal`` / ``fmi3SetFloat64`` with Error and a log message naming the
    parameter. After any Error return the instance accepts only what the standard allows in its
    error state (getters, FMU-state functions, reset, free); after Fatal nothing.

    Parameters
    ----------
    model : SymbolicModel or blocks.Diagram
        The model (names, start values, units, f and g); a diagram of symbolic-capable blocks is
        converted with :meth:`SymbolicModel.from_diagram` (FMU named after the diagram).
    path : str or os.PathLike
        Output ``.fmu`` file; its folder must exist.
    fmi_version : {2, 3}
        FMI 2.0 (binaries/linux64) or FMI 3.0 (binaries/x86_64-linux) co-simulation.
    step : float
        Internal step [s] (fixed for a fixed-step scheme, maximal for dopri5).
    method : str
        Integrator inside ``doStep``: a name of :data:`blocks.schemes.SCHEMES` (a fixed-step scheme,
        ``"rk4"`` by default, or the error-controlled ``"dopri5"``).
    rtol, atol : float
        Tolerances of dopri5 (start values of its tolerance parameters).
    description : str, optional
        Model description (default: the model's own).
    default_experiment : (start, stop, step), optional
        DefaultExperiment [s]; default ``(0, 10, step)``.
    generation_tool : str
        Written into ``generationTool``.
    kind : {"cs", "me"}
        Co-simulation (integrator inside ``doStep``) or model exchange.

    arrays : bool
        FMI 3 only: each vector or matrix input and output port is one ``Float64`` array variable
        with ``<Dimension>`` (``tau`` of 2 elements, not ``tau[0]``, ``tau[1]``); states, derivatives
        and parameters stay scalars. Default False (scalars, as FMI 2 needs).
    Returns
    -------
    pathlib.Path
        The written FMU.

    Raises
    ------
    InvalidModelError
        Bad options (including unknown keyword arguments).
    NoOutputsError
        The model has no outputs (an FMU without outputs shows nothing).
    CompilerNotFoundError
        No C compiler (set ``CC``).
    CompilationError
        The compiler failed; the message contains its stderr.
    FMUWriteError
        The ``.fmu`` (or the temporary folder it is built in) cannot be written: a full or read-only disk, no
        permission. The file is written whole or not at all: nothing is left at ``path``.
    """
    if unknown:
        accepted = ["fmi_version", "step", "method", "rtol", "atol", "description", "default_experiment",
                    "generation_tool", "kind", "arrays"]
        bad = sorted(unknown)
        raise InvalidModelError(f"export_fmu: unknown keyword argument(s) {', '.join(map(repr, bad))}."
                                f"{suggest(bad[0], accepted)}")
    if _is_diagram(model):
        model = SymbolicModel.from_diagram(model)
    start, stop, dt = _check_options(model, fmi_version, step, method, rtol, atol, default_experiment, kind)
    out = Path(path)
    if not out.parent.is_dir():
        raise InvalidModelError(f"Folder {str(out.parent)!r} of the output FMU does not exist.", block=model.name)
    folder, suffix = binary_platform(fmi_version)
    if arrays and fmi_version != 3:
        raise InvalidModelError("export_fmu: arrays=True needs fmi_version=3 (FMI 2 has scalar variables only).",
                                block=model.name)
    layout = build_layout(model, method=method, step=float(step), rtol=float(rtol), atol=float(atol),
                          interface=kind)
    layout.arrays = bool(arrays)
    try:
        with tempfile.TemporaryDirectory(prefix="bfnn_fmu_") as tmp:
            _build(model, Path(tmp), out, layout, fmi_version, folder, suffix, generation_tool, description,
                   (start, stop, dt))
    except OutputFileError as exc:  # the final file: written whole or not at all (blocks.files.atomic_write)
        raise FMUWriteError(f"FMU '{model.name}': {exc}", path=exc.path, errno=exc.errno) from None
    except OSError as exc:  # the temporary build folder (a full or read-only temporary disk)
        err = output_error(exc, exc.filename or tempfile.gettempdir(), "temporary build file")
        raise FMUWriteError(f"FMU '{model.name}': {err} (set TMPDIR to a folder with room)", path=err.path,
                            errno=exc.errno) from None
    return out


def _build(model: SymbolicModel, tmp: Path, out: Path, layout: Any, fmi_version: int, folder: str, suffix: str,
           generation_tool: str | None, description: str | None, experiment: tuple[float, float, float]) -> None:
    """Sources, binary and zip in ``tmp``, then the ``.fmu`` written atomically at ``out``."""
    root = tmp / "fmu"
    src = root / "sources"
    src.mkdir(parents=True)
    casadi_file, work = casadi_source(layout, src)
    token, layout_hash = model_token(layout, (src / casadi_file).read_text())
    (src / "model_data.h").write_text(model_data_header(layout, work, token, layout_hash))
    (src / "model_step.h").write_text(model_step_header(layout))
    wrapper = f"fmi{fmi_version}.c"
    for name in (*_CORE_SOURCES, wrapper, "core.h"):
        shutil.copyfile(C_DIR / name, src / name)
    for name in _HEADERS[fmi_version]:
        shutil.copyfile(C_DIR / "vendor" / f"fmi{fmi_version}" / name, src / name)
    sources = [casadi_file, *_CORE_SOURCES, wrapper]
    text = model_description(layout, fmi_version=fmi_version, token=token, sources=sources,
                             generation_tool=generation_tool,
                             description=model.description if description is None else description,
                             default_experiment=experiment)
    (root / "modelDescription.xml").write_text(text, encoding="utf-8")
    if fmi_version == 3:
        (src / "buildDescription.xml").write_text(build_description(layout, sources), encoding="utf-8")
    binary = root / "binaries" / folder / (model.name + suffix)
    binary.parent.mkdir(parents=True)
    _compile([src / s for s in sources], src, binary)
    tmp_fmu = tmp / "out.fmu"
    with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for file in sorted(p for p in root.rglob("*") if p.is_file()):
            zf.write(file, file.relative_to(root).as_posix())
    # never shutil.copyfile onto the target: a full disk would leave a truncated, unreadable .fmu there
    with open(tmp_fmu, "rb") as fh:
        atomic_write(out, lambda dst: shutil.copyfileobj(fh, dst, 1 << 20))

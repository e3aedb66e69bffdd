"""fmu: native FMU export from symbolic models (and FMU import as diagram blocks).

Export::

    import fmu
    model = fmu.SymbolicModel(name="pendulum", f=f, g=g, states=[...], inputs=[...], outputs=[...],
                              parameters=[...])
    fmu.export_fmu(model, "pendulum.fmu", fmi_version=3, step=1e-3)
    fmu.export_fmu(diagram, "loop.fmu")    # a diagram of symbolic-capable blocks, via fuse()
    fmu.export_fmu(diagram, "loop_me.fmu", kind="me")    # model exchange

Import::

    plant = builder.add(fmu.load_fmu("arm.fmu", name="arm"))   # co-simulation or model exchange (alias fmu.FMUBlock)

Co-simulation of several FMUs::

    res = fmu.cosimulate(diagram, 10.0, cosim_order="gauss_seidel", extrapolation={"mass1.F": "linear"},
                         step_control=fmu.StepControl(rtol=1e-4, atol=1e-6))
"""

from .export.model import Parameter, SymbolicModel, Variable, to_structured_name
from .export.export import export_fmu
from .errors import FMUError
from .export.errors import CompilationError, CompilerNotFoundError, FMUExportError, FMUWriteError, InvalidModelError
from .export.errors import NoOutputsError
from .export.ssp import SSPError, export_ssp, load_ssp
from .importer.base import FMUBlockBase
from .importer.load import FMUBlock, load_fmu
from .importer.cs import CoSimulationFMUBlock
from .importer.me import ModelExchangeFMUBlock
from .importer.scheduled import ScheduledFMUBlock
from .master import CosimError, CosimLoopError, CosimStepError, StepControl, cosimulate
from .importer.errors import (FMUCallError, FMUImportError, FMUStateError, FMUTerminatedError, FMUThreadError,
                            InvalidModelDescriptionError,
                            MissingModelDescriptionError, NoBinaryError, NotAnFMUError, UnknownVariableError,
                            UnsupportedFMIVersionError, UnsupportedFMUError)

__all__ = [
    "Parameter", "SymbolicModel", "Variable", "to_structured_name", "export_fmu",
    "CompilationError", "CompilerNotFoundError", "FMUExportError", "FMUWriteError", "InvalidModelError",
    "FMUError", "NoOutputsError", "SSPError", "export_ssp", "load_ssp",
    "FMUBlock", "load_fmu", "FMUBlockBase", "CoSimulationFMUBlock", "ModelExchangeFMUBlock",
    "ScheduledFMUBlock",
    "FMUCallError", "FMUImportError", "FMUStateError", "FMUTerminatedError", "FMUThreadError",
    "InvalidModelDescriptionError",
    "MissingModelDescriptionError", "NoBinaryError", "NotAnFMUError", "UnknownVariableError",
    "UnsupportedFMIVersionError", "UnsupportedFMUError",
    "cosimulate", "StepControl", "CosimError", "CosimLoopError", "CosimStepError",
]

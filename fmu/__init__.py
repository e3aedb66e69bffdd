"""fmu: native FMU export from symbolic models (and FMU import as diagram blocks).

Export::

    import fmu
    model = fmu.SymbolicModel(name="pendulum", f=f, g=g, states=[...], inputs=[...], outputs=[...],
                              parameters=[...])
    fmu.export_fmu(model, "pendulum.fmu", fmi_version=3, step=1e-3)
"""

from .model import Parameter, SymbolicModel, Variable, to_structured_name
from .export import export_fmu
from .errors import CompilationError, CompilerNotFoundError, FMUExportError, InvalidModelError

"""The FMU variable table of an exported model: value references, causalities, dependencies.

One :class:`Layout` is computed from a :class:`fmu.SymbolicModel` and the solver options;
both the generated C (``model_data.h``) and ``modelDescription.xml`` are written from it.

Value references (identical in FMI 2 and FMI 3): 0 time, then the states x, their
derivatives der(x), the inputs u, the outputs y, the parameters p, then the solver
parameters (co-simulation) or the event indicators (model exchange), then the discrete
states z (co-simulation). Time is declared only
in FMI 3 (FMI 2 has no independent variable requirement, and libcosimpy warns about one
without a start value).
"""

from __future__ import annotations

import re

from dataclasses import dataclass, field

import casadi
import numpy as np

from blocks.schemes import SCHEMES

from .errors import InvalidModelError
from .model import SymbolicModel

__all__ = ["FmuVariable", "Layout", "build_layout", "KINDS"]

#: Kind codes shared with core.h (BFNN_KIND_*).
KINDS = {"time": 0, "state": 1, "derivative": 2, "input": 3, "output": 4, "fixed": 5, "tunable": 6, "indicator": 7,
         "discrete": 8}
#: Element-wise check codes shared with core.h (BFNN_CHECK_*).
CHECKS = {"": 0, "positive": 1, "nonnegative": 2}


@dataclass
class FmuVariable:
    """One scalar Float64/Real variable of the FMU."""

    vr: int
    name: str
    kind: str
    causality: str
    variability: str
    initial: str | None
    start: float | None
    unit: str = ""
    description: str = ""
    derivative_of: int | None = None  # value reference of the state, for der(x)
    check: str = ""                   # element-wise check enforced when set (see CHECKS)


@dataclass
class Layout:
    """Variables by value reference and the structural dependencies from CasADi sparsity.

    Attributes
    ----------
    variables : list of FmuVariable
        Index = value reference.
    step_dependencies : dict
        vr of an output or derivative -> sorted vrs of inputs, states (and time) it depends on
        in Step Mode.
    initial_dependencies : dict
        Same, plus the parameters (the knowns during initialization).
    groups : list of (first value reference, n, name)
        Parameter matrices (n x n, consecutive value references) kept positive definite.
    interface : {"cs", "me"}
        Co-simulation (integrator inside doStep) or model exchange (event indicators instead).
    """

    model: SymbolicModel
    method: str
    interface: str = "cs"
    groups: list[tuple[int, int, str]] = field(default_factory=list)
    variables: list[FmuVariable] = field(default_factory=list)
    step_dependencies: dict[int, list[int]] = field(default_factory=dict)
    initial_dependencies: dict[int, list[int]] = field(default_factory=dict)
    vr_x: int = 1
    vr_dx: int = 0
    vr_u: int = 0
    vr_y: int = 0
    vr_p: int = 0
    vr_h: int = 0
    vr_rtol: int = -1
    vr_atol: int = -1
    vr_z: int = 0
    vr_d: int = 0

    #: FMI 3 only: inputs and outputs of one port as one array variable (see :func:`array_groups`)
    arrays: bool = False

    def by_kind(self, *kinds: str) -> list[FmuVariable]:
        """Variables of the given kinds, in value-reference order."""
        return [v for v in self.variables if v.kind in kinds]


def _derivative_unit(unit: str) -> str:
    if not unit:
        return ""
    if unit.endswith("/s"):
        return unit + "2"
    return unit + "/s"


def _columns(sp: casadi.Sparsity) -> list[list[int]]:
    """For each row of a Jacobian sparsity, the structurally nonzero columns."""
    rows, cols = sp.get_triplet()
    out: list[list[int]] = [[] for _ in range(sp.size1())]
    for r, c in zip(rows, cols):
        out[r].append(c)
    return out


def build_layout(model: SymbolicModel, *, method: str, step: float, rtol: float, atol: float,
                 interface: str = "cs") -> Layout:
    """Assign value references and compute the dependencies of outputs, derivatives and indicators.

    Parameters
    ----------
    model : SymbolicModel
        The model to lay out.
    method : str
        Integrator inside doStep (co-simulation only): a scheme of :mod:`blocks.schemes`.
    step : float
        Fixed (fixed-step scheme) or maximal (error-controlled scheme) internal step [s].
    rtol, atol : float
        Tolerances of an error-controlled scheme (unused otherwise).
    interface : {"cs", "me"}
        Co-simulation or model exchange.

    Returns
    -------
    Layout
        The variable table.
    """
    nx, nu, ny, np_ = model.nx, model.nu, model.ny, model.np
    lay = Layout(model=model, method=method if interface == "cs" else "none", interface=interface)
    lay.vr_x = 1
    lay.vr_dx = lay.vr_x + nx
    lay.vr_u = lay.vr_dx + nx
    lay.vr_y = lay.vr_u + nu
    lay.vr_p = lay.vr_y + ny
    lay.vr_h = lay.vr_p + np_
    v = lay.variables
    v.append(FmuVariable(0, "time", "time", "independent", "continuous", None, None, "s", "Simulation time"))
    for i, s in enumerate(model.states):
        v.append(FmuVariable(lay.vr_x + i, s.name, "state", "local", "continuous", "exact", float(s.start),
                             s.unit, s.description))
    for i, s in enumerate(model.states):
        v.append(FmuVariable(lay.vr_dx + i, f"der({s.name})", "derivative", "local", "continuous", "calculated",
                             None, _derivative_unit(s.unit), f"Time derivative of {s.name}",
                             derivative_of=lay.vr_x + i))
    for i, s in enumerate(model.inputs):
        v.append(FmuVariable(lay.vr_u + i, s.name, "input", "input", "continuous", None, float(s.start),
                             s.unit, s.description))
    for i, s in enumerate(model.outputs):
        v.append(FmuVariable(lay.vr_y + i, s.name, "output", "output", "continuous", "calculated", None,
                             s.unit, s.description))
    for i, s in enumerate(model.parameters):
        v.append(FmuVariable(lay.vr_p + i, s.name, s.variability, "parameter", s.variability, "exact",
                             float(s.start), s.unit, s.description, check=s.check))
    names = [s.name for s in model.parameters]
    for group in model.positive_definite:
        n = round(len(group) ** 0.5)
        lay.groups.append((lay.vr_p + names.index(group[0]), n, group[0].rsplit("[", 1)[0]))
    if interface == "me":
        lay.vr_z = lay.vr_h
        for i, e in enumerate(model.events):
            v.append(FmuVariable(lay.vr_z + i, e, "indicator", "local", "continuous", "calculated", None, "",
                                 "Event indicator (guard of a witness event)"))
    elif not SCHEMES[method].error_controlled:
        v.append(FmuVariable(lay.vr_h, "fixedInternalStepSize", "fixed", "parameter", "fixed", "exact",
                             float(step), "s", f"Step of the {SCHEMES[method].title} inside doStep; "
                             "communication steps are split into whole steps and one short last step",
                             check="positive"))
    else:
        v.append(FmuVariable(lay.vr_h, "maxInternalStepSize", "fixed", "parameter", "fixed", "exact",
                             float(step), "s", f"Largest step of the {SCHEMES[method].title} inside doStep",
                             check="positive"))
        lay.vr_rtol, lay.vr_atol = lay.vr_h + 1, lay.vr_h + 2
        v.append(FmuVariable(lay.vr_rtol, "relativeTolerance", "fixed", "parameter", "fixed", "exact",
                             float(rtol), "", "Relative error tolerance of the internal step control",
                             check="positive"))
        v.append(FmuVariable(lay.vr_atol, "absoluteTolerance", "fixed", "parameter", "fixed", "exact",
                             float(atol), "", "Absolute error tolerance of the internal step control",
                             check="positive"))

    if model.nd and interface == "me":
        raise InvalidModelError(f"Model '{model.name}' has {model.nd} discrete states (periodic updates: held "
                                f"outputs, discrete controllers); a model-exchange FMU of it would need clocks. "
                                f"Export it for co-simulation (kind='cs'), which applies the updates at their "
                                f"hits inside doStep.", block=model.name)
    lay.vr_d = len(v)
    for i, s in enumerate(model.discrete):
        v.append(FmuVariable(lay.vr_d + i, s.name, "discrete", "local", "discrete", "exact", float(s.start),
                             s.unit, s.description or "Discrete state (a held output or a discrete block's "
                             "state), updated at its hits"))

    functions = [(model.g, ny, lay.vr_y), (model.f, nx, lay.vr_dx)]
    if interface == "me" and model.event_indicators is not None:
        functions.append((model.event_indicators, model.ni, lay.vr_z))
    for fun, n_out, vr0 in functions:
        if n_out == 0:
            continue
        dep_t = _columns(fun.jac_sparsity(0, 0))
        dep_x = _columns(fun.jac_sparsity(0, 1))
        dep_u = _columns(fun.jac_sparsity(0, 2))
        dep_p = _columns(fun.jac_sparsity(0, 3))
        for i in range(n_out):
            step_deps = ([0] if dep_t[i] else []) + [lay.vr_x + j for j in dep_x[i]] + \
                        [lay.vr_u + j for j in dep_u[i]]
            lay.step_dependencies[vr0 + i] = sorted(step_deps)
            lay.initial_dependencies[vr0 + i] = sorted(step_deps + [lay.vr_p + j for j in dep_p[i]])
    return lay


_INDEXED = re.compile(r"^(?P<base>.+)\[(?P<idx>[0-9]+(?:,[0-9]+)*)\]$")


def array_groups(layout: Layout) -> dict[int, tuple[str, tuple[int, ...], list[int]]]:
    """FMI 3 array variables of an export with ``arrays=True``: head value reference -> (name, shape, vrs).

    Consecutive inputs (or outputs) named ``base[i]`` (``base[i,j]``) whose indices form the complete
    row-major grid from 0 become one variable ``base`` of that shape, with the value reference of its
    first element; the elements keep their value references inside the FMU. Empty without arrays.
    """
    if not layout.arrays:
        return {}
    out: dict[int, tuple[str, tuple[int, ...], list[int]]] = {}
    for kind in ("input", "output"):
        run: list[tuple[str, tuple[int, ...], int]] = []
        for v in sorted(layout.by_kind(kind), key=lambda v: v.vr) + [None]:
            m = _INDEXED.match(v.name) if v is not None else None
            item = (m.group("base"), tuple(int(i) for i in m.group("idx").split(",")), v.vr) if m else None
            if run and (item is None or item[0] != run[0][0] or item[2] != run[-1][2] + 1
                        or len(item[1]) != len(run[0][1])):
                base = run[0][0]
                idx = [r[1] for r in run]
                shape = tuple(max(i[d] for i in idx) + 1 for d in range(len(idx[0])))
                grid = [tuple(int(k) for k in np.unravel_index(n, shape)) for n in range(int(np.prod(shape)))]
                if idx == grid:
                    out[run[0][2]] = (base, shape, [r[2] for r in run])
                run = []
            if item is not None:
                run.append(item)
    return out

"""``fmu.load_fmu`` (alias ``fmu.FMUBlock``): open an FMU file and build the block of its kind.

Why a function and not a class that builds its subclasses: the interface kind (co-simulation
or model exchange) is only known after the file is opened and its binaries are listed, and the
two kinds are different blocks (a discrete block stepping ``doStep`` and a continuous block
whose states the diagram integrates) with different constructor arguments. A plain factory
opens the file once, chooses the kind, and hands the opened archive to the chosen class's
ordinary constructor; nothing is passed around behind ``__init__``. Both classes derive from
:class:`~fmu.importer.base.FMUBlockBase`, the type to use in ``isinstance`` checks.

Modules point one way: ``load`` -> ``cs``, ``me`` -> ``base`` -> ``archive``, ``instance``,
``variables``, ``errors``.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

from .archive import open_archive
from .base import FMUBlockBase, choose_kind
from .cs import CoSimulationFMUBlock
from .me import ModelExchangeFMUBlock

__all__ = ["load_fmu", "FMUBlock"]


def load_fmu(path: str | os.PathLike, *, name: str | None = None, kind: str | None = None,
             step: float | None = None, parameters: Sequence[str] | None = None,
             outputs: Sequence[str] | None = None, start_values: Mapping[str, Any] | None = None,
             input_defaults: bool = False, tolerance: float | None = None, validate: bool = True,
             debug_logging: bool = False, **unknown: Any) -> FMUBlockBase:
    """An FMU (FMI 2.0 or 3.0, co-simulation or model exchange) as a diagram block.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.
    name : str, optional
        Block name; default: the FMU's model name made an identifier.
    kind : {"cs", "me"}, optional
        Interface to use. Default: co-simulation if the FMU has a binary for it (as
        ``fmpy.simulate_fmu`` does), else model exchange.
    step : float, optional
        Co-simulation only: the communication step h [s]. Default: the FMU's
        ``DefaultExperiment stepSize``.
    parameters : sequence of str, optional
        FMU parameters (causality ``parameter``, variability ``fixed`` or ``tunable``) exposed
        as block parameters; default: all numeric ones. Names are FMU names or block names.
    outputs : sequence of str, optional
        FMU outputs exposed as output ports; default: all numeric outputs.
    start_values : mapping of str to float or array, optional
        Values written to FMU variables before initialization on every run (e.g. states with
        ``initial="exact"`` or parameters that are not exposed).
    input_defaults : bool
        Give every input port the FMU's start value as its default (so it may be left
        unconnected). Default False: every input must be wired.
    tolerance : float, optional
        Passed to the FMU at initialization (``setupExperiment`` / ``enterInitializationMode``).
    validate : bool
        Validate ``modelDescription.xml`` against the FMI schema when opening.
    debug_logging : bool
        Switch the FMU's debug logging on (``loggingOn``); messages are collected and shown in
        :class:`~fmu.importer.errors.FMUCallError`.
    **unknown
        Rejected with a suggestion (a misspelt keyword is an error, not ignored).

    Returns
    -------
    CoSimulationFMUBlock or ModelExchangeFMUBlock
        A co-simulation block (see :class:`~fmu.importer.cs.CoSimulationFMUBlock` for its
        timing) or a model-exchange block (:class:`~fmu.importer.me.ModelExchangeFMUBlock`),
        both :class:`~fmu.importer.base.FMUBlockBase`.

    Raises
    ------
    fmu.importer.errors.FMUImportError
        A typed subclass for every defect of the file (see :mod:`fmu.importer.errors`).
    UnknownVariableError
        A name in ``parameters``, ``outputs`` or ``start_values`` is not in the FMU.

    Examples
    --------
    >>> plant = fmu.load_fmu("arm.fmu", name="arm", step=1e-3)       # doctest: +SKIP
    >>> b = blocks.DiagramBuilder(name="loop")                        # doctest: +SKIP
    >>> b.add(plant); b.add(controller)                               # doctest: +SKIP
    >>> b.connect("ctrl.tau", "arm.tau"); b.connect("arm.q", "ctrl.q")  # doctest: +SKIP
    >>> res = blocks.simulate(b.build(), 2.0, dt=1e-3, params={"arm.m1": 1.5})  # doctest: +SKIP
    >>> s = plant.get_state(); ctx = res.context                      # doctest: +SKIP
    >>> plant.set_state(s); blocks.simulate(d, 4.0, context=ctx)      # doctest: +SKIP
    """
    archive = open_archive(path, validate=validate)
    chosen = choose_kind(archive, kind)
    cls = CoSimulationFMUBlock if chosen == "cs" else ModelExchangeFMUBlock
    return cls(archive, name=name, kind=chosen, step=step, parameters=parameters, outputs=outputs,
               start_values=start_values, input_defaults=input_defaults, tolerance=tolerance,
               validate=validate, debug_logging=debug_logging, **unknown)


#: ``fmu.FMUBlock(path, ...)``: the name the package has always used for :func:`load_fmu`.
FMUBlock = load_fmu

"""The two-mass oscillator co-simulation benchmark (force/displacement coupling), as native diagrams.

Two masses on springs to the wall (``c1``, ``c2``) and dampers (``d1``, ``d2``), coupled by a spring
``ck`` and a damper ``dk``. Split as in the co-simulation literature: subsystem 1 is mass 1 driven by
the coupling force ``F`` (input) and shows its displacement and velocity ``xv1 = (x1, v1)``
(outputs of its state, no feedthrough); subsystem 2 is mass 2 with the coupling element, driven by
``xv1`` and showing ``F = ck (x2 - x1) + dk (v2 - v1)`` (direct feedthrough from ``xv1``).

The monolithic system (:func:`monolithic_diagram`, the two subsystems wired in one native diagram)
is linear, ``x' = A x`` with ``x = (x1, v1, x2, v2)``: :func:`exact` is ``expm(A t) x0``.
"""

from __future__ import annotations

import control as ct
import numpy as np
from scipy.linalg import expm

import blocks
from blocks import library as L

M1, M2, C1, C2, CK, D1, D2, DK = 1.0, 1.0, 10.0, 100.0, 100.0, 0.1, 0.1, 1.0
X0 = np.array([0.1, 0.0, 0.0, 0.0])


def mass1_block(name: str = "m1") -> L.StateSpace:
    return L.StateSpace(ct.ss([[0, 1], [-C1 / M1, -D1 / M1]], [[0], [1 / M1]], np.eye(2), np.zeros((2, 1))),
                        x0=X0[:2], name=name)


def mass2_block(name: str = "m2") -> L.StateSpace:
    return L.StateSpace(ct.ss([[0, 1], [-(C2 + CK) / M2, -(D2 + DK) / M2]], [[0, 0], [CK / M2, DK / M2]],
                              [[CK, DK]], [[-CK, -DK]]), x0=X0[2:], name=name)


def mass1_diagram() -> blocks.Diagram:
    """Subsystem 1 for export: input ``F`` (1,), output ``xv1`` (2,)."""
    b = blocks.DiagramBuilder("mass1")
    b.add(mass1_block())
    b.export_input("m1.u", name="F")
    b.export_output("m1.y", name="xv1")
    return b.build()


def mass2_diagram() -> blocks.Diagram:
    """Subsystem 2 for export: input ``xv1`` (2,), output ``F`` (1,) with direct feedthrough."""
    b = blocks.DiagramBuilder("mass2")
    b.add(mass2_block())
    b.export_input("m2.u", name="xv1")
    b.export_output("m2.y", name="F")
    return b.build()


def monolithic_diagram() -> blocks.Diagram:
    """Both subsystems wired directly in one native diagram (the reference)."""
    b = blocks.DiagramBuilder("two_mass")
    b.add(mass1_block("mass1"))
    b.add(mass2_block("mass2"))
    b.connect("mass1.y", "mass2.u")
    b.connect("mass2.y", "mass1.u")
    return b.build()


def system_matrix() -> np.ndarray:
    return np.array([[0, 1, 0, 0],
                     [-(C1 + CK) / M1, -(D1 + DK) / M1, CK / M1, DK / M1],
                     [0, 0, 0, 1],
                     [CK / M2, DK / M2, -(C2 + CK) / M2, -(D2 + DK) / M2]])


def exact(t: np.ndarray) -> np.ndarray:
    """``x(t) = expm(A t) x0`` at the times ``t``, shape (n, 4)."""
    a = system_matrix()
    return np.array([expm(a * s) @ X0 for s in np.atleast_1d(t)])

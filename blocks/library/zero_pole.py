"""Zero-pole-gain blocks: ZeroPole (continuous) and DiscreteZeroPole, realised as transfer functions.

``H(s) = gain * prod(s - z_i) / prod(s - p_j)`` (``z`` for the discrete block): python-control's
``zpk`` gives the transfer function, simulated as a :class:`~blocks.library.TransferFunction`, so the
blocks run on every path and ``linearize`` returns ``H`` exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..block import Block
from ..errors import ParameterError
from ._common import numeric
from .linear import TransferFunction, _ct, _discrete_system

__all__ = ["ZeroPole", "DiscreteZeroPole"]


def _zpk(block: Any, zeros: Any, poles: Any, gain: Any, dt: Any) -> Any:
    z = np.atleast_1d(np.asarray(zeros, dtype=complex)) if np.size(zeros) else np.zeros(0, dtype=complex)
    p = np.atleast_1d(np.asarray(poles, dtype=complex)) if np.size(poles) else np.zeros(0, dtype=complex)
    k = float(numeric(block, "gain", gain))
    for what, roots in (("zeros", z), ("poles", p)):
        if not np.all(np.isfinite(roots)):
            raise ParameterError(f"{type(block).__name__} '{block.name}': {what} must be finite", block=block.name,
                                 parameter=what)
        if not np.allclose(np.sort_complex(roots), np.sort_complex(np.conj(roots))):
            raise ParameterError(f"{type(block).__name__} '{block.name}': complex {what} must come in conjugate "
                                 f"pairs, got {roots.tolist()}", block=block.name, parameter=what)
    if z.size > p.size:
        raise ParameterError(f"{type(block).__name__} '{block.name}': {z.size} zeros and {p.size} poles is improper; "
                             f"give at least as many poles as zeros", block=block.name, parameter="zeros")
    num, den = k * np.real(np.poly(z)) if z.size else np.array([k]), np.real(np.poly(p)) if p.size else np.ones(1)
    return _ct().tf(num, den, dt)


class ZeroPole(TransferFunction):
    """``H(s) = gain prod_i (s - z_i) / prod_j (s - p_j)`` (Simulink's Zero-Pole).

    Parameters
    ----------
    zeros, poles : array_like
        The zeros and poles (complex ones in conjugate pairs), ``len(zeros) <= len(poles)``.
    gain : float, default 1.0
        The gain ``k``.
    x0 : array_like, optional
        Initial state of the realisation; default zeros.
    name : str, optional
        Block name.

    Ports: ``u``, ``y`` of ``(1,)``; direct feedthrough when ``len(zeros) == len(poles)``. Sample time:
    continuous.
    """

    def __init__(self, zeros: Any, poles: Any, gain: Any = 1.0, x0: Any = None, *, name: str | None = None) -> None:
        Block.__init__(self, name)
        TransferFunction.__init__(self, _zpk(self, zeros, poles, gain, 0), x0, name=self.name)


class DiscreteZeroPole(TransferFunction):
    """``H(z) = gain prod_i (z - z_i) / prod_j (z - p_j)`` at period ``dt`` (Simulink's Discrete Zero-Pole).

    Parameters
    ----------
    zeros, poles : array_like
        The zeros and poles in the z-plane (complex ones in conjugate pairs), ``len(zeros) <= len(poles)``.
    gain : float
        The gain ``k``.
    dt : float
        Sample period [s], > 0.
    x0 : array_like, optional
        Initial state of the realisation; default zeros.
    offset : float, default 0.0
        Time of the first hit [s].
    name : str, optional
        Block name.

    Ports: ``u``, ``y`` of ``(1,)``, held between hits. Sample time: discrete ``(dt, offset)``.
    """

    def __init__(self, zeros: Any, poles: Any, gain: Any, dt: float, x0: Any = None, *, offset: float = 0.0,
                 name: str | None = None) -> None:
        Block.__init__(self, name)
        tf = _discrete_system(self, lambda: _zpk(self, zeros, poles, gain, dt), dt)
        TransferFunction.__init__(self, tf, x0, offset=offset, name=self.name)

"""Frequency responses of a diagram, from its exact linearization, as python-control data."""

from __future__ import annotations

from typing import Any, Sequence

from ..context import Context
from ..keywords import reject_unknown_keywords
from .linearization import linearize

__all__ = ["frequency_response"]


@reject_unknown_keywords
def frequency_response(diagram: Any, input: str | Sequence[str], output: str | Sequence[str], omega: Any = None,
                       context: Context | None = None, *, openings: str | Sequence[str] | None = None,
                       x0: Any = None, u0: Any = None, t: float | None = None,
                       params: dict[str, Any] | None = None, period: float | None = None):
    """The frequency response from ``input`` to ``output`` of the diagram linearized at an operating point.

    Parameters
    ----------
    diagram : Diagram
        A diagram of symbolic blocks.
    input : str or list of str
        Top-level inputs or signals (analysis points), with components, as for
        :func:`blocks.linearize` ``inputs=``.
    output : str or list of str
        Top-level outputs or signals, with components (``outputs=``).
    omega : array_like, optional
        Angular frequencies [rad/s], shape ``(nfreq,)``; default: python-control's choice from the
        poles and zeros.
    context : Context or OperatingPoint, optional
        The operating point (see :func:`blocks.linearize`).
    openings : str or list of str, optional
        Signals at which loops are cut (see :func:`blocks.linearize`).
    x0, u0, t, params, period : optional
        As for :func:`blocks.linearize` (a discrete or sampled-data diagram gives the response of its
        discrete-time linearization, up to the Nyquist frequency).

    Returns
    -------
    control.FrequencyResponseData
        python-control's frequency response: ``.omega`` [rad/s], ``.complex`` (the complex response),
        ``.magnitude`` (absolute value, not dB) and ``.phase`` [rad], each of shape
        ``(nfreq,)`` for a SISO response and ``(noutputs, ninputs, nfreq)`` otherwise; inputs and
        outputs carry the labels of :func:`blocks.linearize`. ``.plot()`` draws the Bode plot,
        ``control.nyquist_plot(resp)`` the Nyquist plot.

    Examples
    --------
    >>> import numpy as np, blocks
    >>> from blocks import library as L
    >>> b = blocks.DiagramBuilder()
    >>> _ = b.add(L.Integrator(name="i")); _ = b.add(L.Sum("+-", name="e"))
    >>> _ = b.export_input("e.u0", name="r"); b.connect("i.y", "e.u1"); b.connect("e.y", "i.u")
    >>> resp = blocks.frequency_response(b.build(), "r", "i.y", [1.0])    # 1 / (s + 1) at s = j
    >>> complex(np.round(resp.complex[0], 12))
    (0.5-0.5j)
    """
    import control

    sys = linearize(diagram, context, inputs=input, outputs=output, openings=openings, x0=x0, u0=u0, t=t,
                    params=params, period=period)
    return control.frequency_response(sys, omega)

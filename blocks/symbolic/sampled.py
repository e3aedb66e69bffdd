"""The exact linear discretisation of a sampled-data (hybrid or discrete) diagram over one period.

The state ``s = (x, z)`` (continuous states, then discrete states and held outputs) is taken just
before the discrete work of ``t_k``; the inputs are held over the period (as ``control.c2d(...,
"zoh")`` holds them). One period is the composition, in time order, of

* at each instant with hits: the discrete work of the instant (outputs of the rates that hit,
  computed and held in the sorted order, then their updates), linearized: ``z+ = Hx x + Hz z + Hu u``;
* between instants: the linearized flow ``x' = A x + Bz z + Bu u`` with ``z`` held, integrated
  exactly over the interval (matrix exponential).

The outputs are measured at ``t_k`` after its discrete work, so ``y_k = C s_k + D u_k`` is
python-control's discrete-time convention. States that nothing depends on (a hold's value,
overwritten at every hit before it is read) are removed, so a ZOH in a loop adds no state.
The Jacobians are taken at one point: linearize at an equilibrium of the sampled-data system.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

import casadi as ca

from ..errors import LinearizationError

__all__ = ["discretize", "default_period", "hit_expression"]


def _events(fs: Any) -> list[tuple[int, float, float]]:
    return [(k, float(per), float(off)) for k, (per, off, _path, _expr) in enumerate(fs.updates)]


def default_period(fs: Any) -> float:
    """The period of the whole schedule: the least common multiple of the update periods [s]."""
    lcm = Fraction(0)
    for _, per, _ in _events(fs):
        f = Fraction(per).limit_denominator(10**9)
        lcm = f if not lcm else Fraction(math.lcm(lcm.numerator * f.denominator, f.numerator * lcm.denominator),
                                         lcm.denominator * f.denominator)
    return float(lcm)


def _instants(fs: Any, t0: float, period: float) -> list[tuple[float, list[int]]]:
    """Instants in ``[t0, t0 + period)`` with hits, and the updates (flag indices) due at each."""
    eps = 1e-9 * period
    due: dict[float, list[int]] = {}
    for k, per, off in _events(fs):
        ratio = period / per
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise LinearizationError(f"period={period} is not a multiple of the sample period {per} of the "
                                     f"diagram's update of block '{fs.updates[k][2]}'; choose a common multiple",
                                     block=fs.updates[k][2])
        n = max(0, int(np.ceil((t0 - off) / per - 1e-9)))
        while off + n * per < t0 + period - eps:
            tau = off + n * per
            key = next((t for t in due if abs(t - tau) <= eps), tau)
            due.setdefault(key, []).append(k)
            n += 1
    return sorted(due.items())


def hit_expression(fs: Any, flagged: list[int]) -> Any:
    """``z`` after the discrete work of an instant at which the updates ``flagged`` are due (SX in the fused symbols)."""
    if fs.hit is not None:
        flags = np.zeros(len(fs.updates))
        flags[flagged] = 1.0
        return fs.hit(fs.t, fs.x, fs.z, fs.u, fs.p, ca.DM(flags))
    zn = fs.z  # updates without discrete rates: each sets its own slots from the values before any of them
    for k in flagged:
        zn = zn + (fs.updates[k][3] - fs.z)
    return zn


def discretize(fs: Any, t0: float, period: float, x: np.ndarray, z: np.ndarray, u: np.ndarray,
               y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A, B, C, D`` of the diagram over one period from ``t0``, and the indices of the states kept.

    Parameters
    ----------
    fs : FusedSystem
        The fused diagram (its ``updates`` and ``hit`` map).
    t0 : float
        Start of the period [s].
    period : float
        The period [s], a multiple of every update period.
    x, z, u : ndarray
        The operating point (flat continuous state, discrete state and held outputs, inputs).
    y : casadi.SX
        The outputs, in the fused symbols.

    Returns
    -------
    A, B, C, D : ndarray
        Of the state ``(x, z)`` restricted to the kept indices.
    kept : ndarray of int
        Indices into ``(x, z)`` of the states kept.
    """
    nx, nz, nu = fs.x.numel(), fs.z.numel(), fs.u.numel()
    n = nx + nz
    point = [t0, x, z, u, fs.p0]
    jf = ca.Function("flow", fs.args, [ca.jacobian(fs.xdot, v) for v in (fs.x, fs.z, fs.u)])
    Ax, Az, Au = (np.array(m.full()).reshape(nx, k) for m, k in zip(jf(*point), (nx, nz, nu)))
    instants = _instants(fs, t0, period)

    def hit(tau: float, flagged: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zn = hit_expression(fs, flagged)
        jh = ca.Function("hit_jac", fs.args, [ca.jacobian(zn, v) for v in (fs.x, fs.z, fs.u)])
        return tuple(np.array(m.full()).reshape(nz, k) for m, k in zip(jh(tau, x, z, u, fs.p0), (nx, nz, nu)))

    def hit_map(parts: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        Hx, Hz, Hu = parts
        Hs = np.eye(n)
        Hs[nx:, :nx], Hs[nx:, nx:] = Hx, Hz
        Hb = np.zeros((n, nu))
        Hb[nx:] = Hu
        return Hs, Hb

    def flow_map(dt: float) -> tuple[np.ndarray, np.ndarray]:
        M = np.zeros((n + nu, n + nu))
        M[:nx, :nx], M[:nx, nx:n], M[:nx, n:] = Ax, Az, Au
        import scipy.linalg  # here, not at import: a warm start of a compiled loop never needs it
        E = scipy.linalg.expm(M * dt)
        Fs = np.eye(n)
        Fs[:nx, :] = E[:nx, :n]
        Fb = np.zeros((n, nu))
        Fb[:nx] = E[:nx, n:]
        return Fs, Fb

    S, Sb = np.eye(n), np.zeros((n, nu))
    first = None
    times = [tau for tau, _ in instants] + [t0 + period]
    if not instants or times[0] > t0:
        Fs, Fb = flow_map(times[0] - t0)
        S, Sb = Fs @ S, Fs @ Sb + Fb
    for j, (tau, flagged) in enumerate(instants):
        parts = hit(tau, flagged)
        if j == 0 and abs(tau - t0) <= 1e-9 * period:
            first = parts
        Hs, Hb = hit_map(parts)
        S, Sb = Hs @ S, Hs @ Sb + Hb
        Fs, Fb = flow_map(times[j + 1] - tau)
        S, Sb = Fs @ S, Fs @ Sb + Fb

    ny = y.numel()
    jy = ca.Function("out_jac", fs.args, [ca.jacobian(y, v) for v in (fs.x, fs.z, fs.u)])
    Cx, Cz, Du = (np.array(m.full()).reshape(ny, k) for m, k in zip(jy(*point), (nx, nz, nu)))
    Hs, Hb = hit_map(first) if first is not None else (np.eye(n), np.zeros((n, nu)))
    Cs = np.hstack([Cx, Cz]) @ Hs
    D = Du + np.hstack([Cx, Cz]) @ Hb

    kept = np.arange(n)
    while True:  # states nothing reads: their columns in A and C are exactly zero
        cols = np.concatenate([S[np.ix_(kept, kept)], Cs[:, kept]], axis=0)
        unused = [i for i, c in enumerate(cols.T) if not np.any(c)]
        if not unused:
            break
        kept = np.delete(kept, unused)
    return S[np.ix_(kept, kept)], Sb[kept], Cs[:, kept], D, kept

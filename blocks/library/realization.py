"""State-space realisation of SISO and MIMO python-control transfer functions without slycot.

python-control's ``tf2ss`` handles MIMO systems only through slycot, which is not a
dependency of this project. A MIMO transfer matrix is therefore realised element by
element: each nonzero entry ``G_ij`` gets its own (controllable canonical) SISO
realisation, driven by input ``j`` and summed into output ``i``. The result is exact
(same transfer matrix) but in general not minimal: poles shared by entries are
repeated. A SISO transfer function uses ``control.tf2ss`` directly, which is minimal
when numerator and denominator are coprime.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["is_proper", "realize"]


def _trim(poly: np.ndarray) -> np.ndarray:
    poly = np.atleast_1d(np.asarray(poly, dtype=float))
    nz = np.flatnonzero(poly)
    return poly[nz[0]:] if nz.size else np.zeros(1)


def is_proper(tf: Any) -> list[tuple[int, int]]:
    """Return the (output, input) index pairs of the entries with deg(num) > deg(den)."""
    bad = []
    for i in range(tf.noutputs):
        for j in range(tf.ninputs):
            num, den = _trim(tf.num[i][j]), _trim(tf.den[i][j])
            if np.any(num != 0) and num.size > den.size:
                bad.append((i, j))
    return bad


def realize(tf: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Matrices ``(A, B, C, D)`` with ``C (sI - A)^-1 B + D = tf(s)`` (or ``z`` for discrete time).

    Parameters
    ----------
    tf : control.TransferFunction
        Proper, SISO or MIMO, continuous or discrete.

    Returns
    -------
    A : ndarray, (n, n)
    B : ndarray, (n, ninputs)
    C : ndarray, (noutputs, n)
    D : ndarray, (noutputs, ninputs)
    """
    import control as ct  # heavy (scipy.signal, matplotlib): imported when a transfer function is realised
    from scipy.linalg import block_diag
    p, m = tf.noutputs, tf.ninputs
    if p == 1 and m == 1:
        ss = ct.tf2ss(tf)
        return (np.asarray(ss.A, float), np.asarray(ss.B, float), np.asarray(ss.C, float), np.asarray(ss.D, float))
    blocks_a, cols_b, rows_c = [], [], []
    D = np.zeros((p, m))
    for i in range(p):
        for j in range(m):
            num, den = _trim(tf.num[i][j]), _trim(tf.den[i][j])
            if not np.any(num != 0):
                continue
            ss = ct.tf2ss(ct.tf(num, den, tf.dt))
            D[i, j] = float(np.asarray(ss.D).squeeze())
            k = ss.nstates
            if k == 0:
                continue
            blocks_a.append(np.asarray(ss.A, float))
            b = np.zeros((k, m))
            b[:, j] = np.asarray(ss.B, float)[:, 0]
            c = np.zeros((p, k))
            c[i, :] = np.asarray(ss.C, float)[0, :]
            cols_b.append(b)
            rows_c.append(c)
    if not blocks_a:
        return np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D
    return block_diag(*blocks_a), np.vstack(cols_b), np.hstack(rows_c), D

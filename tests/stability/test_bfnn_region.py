"""Regions of attraction of the paper's loops proven by blocks.stability, against the loops' own analysis."""

import numpy as np
import scipy.linalg

import blocks
from bfnn_blocks.blf import blf_phi
from bfnn_blocks.stability.region import certified_region, regulation_diagram


def test_the_outer_loop_is_proven_up_to_the_barrier_and_the_arm_loop_refuted_beyond_a_small_level():
    r = certified_region()
    # outer loop z1' = -K1 phi(z1): linearization -K1/2, so P = K1^-1 and Vdot = 0 first on the barrier
    # of the faster axis, at V = mu^2 / k1_y
    rho_star = 0.5 ** 2 / 60.0
    assert 0.999 * rho_star <= r.kinematic.rho <= rho_star
    assert r.kinematic.proof.status == "proven"
    assert any(abs(v - rho_star) < 1e-9 for v in r.kinematic.equilibria_V)   # (0, +-mu) are equilibria
    # the BLF (18) as V: Vdot = -sum k1 rho phi, negative inside the barrier (checked here on a grid)
    assert r.barrier.verdict == "proven"
    z = np.linspace(-0.499, 0.499, 301)
    phi = np.array([blf_phi(blocks.backend.NUMPY, zi, 0.5) for zi in z], dtype=float)
    assert np.all((z * phi)[z != 0] > 0)
    assert np.all(r.barrier_reach < 0.5) and np.all(r.barrier_reach > 0.47)
    # the arm loop: a state with V <= 1e-3 and Vdot >= 0, checked with the fused model and python-control's
    # linearization, independently of blocks.stability
    a = r.arm
    assert a.verdict == "counterexample"
    d = regulation_diagram()
    fs = blocks.fuse(d)
    A = blocks.linearize(d).A
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(4))
    e = a.counterexample.x - fs.x0
    xdot = np.asarray(fs.f(0.0, a.counterexample.x, fs.z0, fs.u0, fs.p0)).ravel()
    assert e @ P @ e <= 1e-3 * (1 + 1e-6) and 2 * e @ P @ xdot >= 0
    assert np.abs(np.asarray(fs.f(0.0, fs.x0, fs.z0, fs.u0, fs.p0))).max() == 0.0   # the set point is exact
    text = r.format()
    assert "proven" in text and "counterexample" in text

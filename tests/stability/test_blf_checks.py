"""BLF checks (18)-(21) pass on bfnn_blocks.blf and fail on deliberately wrong barrier functions."""

import numpy as np

from bfnn_blocks import blf
from bfnn_blocks.stability.blf import check_blf_barrier, check_blf_quadratic_limit, check_blf_rho_phi


def wrong_value(xp, z, mu):  # factor 2 missing in the argument of tan
    return mu * mu / xp.pi * xp.tan(xp.pi * z * z / (mu * mu))


def quadratic(xp, z, mu):  # no barrier at all
    return 0.5 * z * z


def test_checks_hold_on_the_library_blf():
    for r in (check_blf_quadratic_limit(), check_blf_rho_phi(), check_blf_barrier()):
        assert r.holds and r.kind == "property", r


def test_taylor_coefficients_are_the_analytic_ones():
    r = check_blf_quadratic_limit()
    z = np.array([0.05, 0.2, 0.5, 1.0])
    np.testing.assert_allclose(r.details["symbolic_limit"], z ** 2 / 2, rtol=1e-14)
    np.testing.assert_allclose(r.details["tail_coefficients"], np.pi ** 2 * z ** 6 / 24, rtol=1e-12)


def test_wrong_blf_fails():
    assert not check_blf_quadratic_limit(wrong_value).holds
    assert not check_blf_rho_phi(wrong_value).holds
    assert not check_blf_barrier(quadratic).holds


def test_wrong_phi_fails_the_product_identity():
    def phi_without_half(xp, z, mu):
        return 2.0 * blf.blf_phi(xp, z, mu)
    r = check_blf_rho_phi(phi=phi_without_half)
    assert not r.holds and r.where["identity"] == "product"

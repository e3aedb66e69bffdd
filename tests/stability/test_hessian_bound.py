"""The negative-definiteness test of the ball near the equilibrium, against eigenvalues of members."""

import numpy as np

from blocks.stability.bnb import _negative_definite


def test_the_bound_holds_for_every_sampled_member_and_is_tight_for_a_diagonal_box():
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 5):
        for _ in range(100):
            A = rng.normal(size=(n, n))
            H = -(A @ A.T) - 0.05 * np.eye(n)
            r = np.abs(rng.normal(size=(n, n))) * 0.01
            r = 0.5 * (r + r.T)
            ok, M = _negative_definite((H - r)[None], (H + r)[None])
            for _ in range(5):
                E = rng.uniform(-1, 1, size=(n, n)) * r
                member = H + 0.5 * (E + E.T)
                lam = np.linalg.eigvalsh(member).max()
                assert not ok[0] or lam <= M[0]
    # diag(-1, -2) +- 0.1 entrywise: members have lambda_max <= -1 + 0.2 (Weyl with the radius's 2-norm)
    H, r = np.diag([-1.0, -2.0]), np.full((2, 2), 0.1)
    ok, M = _negative_definite((H - r)[None], (H + r)[None])
    assert ok[0] and -1.0 < M[0] <= -0.7
    # an indefinite member in the box: never called negative definite
    ok, _ = _negative_definite((H - 1.5)[None], (H + 1.5)[None])
    assert not ok[0]

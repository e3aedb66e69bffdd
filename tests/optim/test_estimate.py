"""blocks.estimate: m, k, c of a mass-spring-damper from simulated data against the truth, the standard errors
against a Monte Carlo over noise seeds, two experiments with an unknown initial state, NaN back-off, IPOPT."""

from __future__ import annotations

import numpy as np
import pytest

import blocks

from .models import msd

TRUTH = {"msd.m": 1.0, "msd.k": 4.0, "msd.c": 0.5}
GUESS = {"msd.m": 2.0, "msd.k": 2.0, "msd.c": 1.0}
T = np.linspace(0.0, 10.0, 201)
SIGMA = 0.01


def _clean(d, **params):
    res = blocks.simulate(d, 10.0, dt=0.01, params=params or None, record=["msd.y"], solver="rk4")
    return res["msd.y"][::5]


def test_noise_free_data_give_the_truth():
    d = msd()
    est = blocks.estimate(d, {"msd.y": (T, _clean(d))}, GUESS, simulate_fit=False)
    assert est.stats["converged"]
    for name, value in TRUTH.items():
        assert abs(est.values[name] - value) <= 1e-8 * value, (name, est.values[name])


def test_noisy_estimates_lie_within_three_standard_errors_and_the_errors_match_a_monte_carlo():
    d = msd()
    y0 = _clean(d)
    rng = np.random.default_rng(0)
    y = y0 + SIGMA * rng.standard_normal(T.size)
    est = blocks.estimate(d, {"msd.y": (T, y)}, GUESS, noise=SIGMA)
    for name, value in TRUTH.items():
        assert abs(est.values[name] - value) <= 3 * est.std_errors[name], (name, est.values, est.std_errors)
    # the fitted run is the data plus the residuals (times the noise level)
    np.testing.assert_allclose(est.result["msd.y"][::5].ravel(), y + est.residuals * SIGMA, atol=1e-12)
    assert set(est.params) == set(TRUTH) and est.fisher_condition > 1
    np.testing.assert_allclose(np.diag(est.correlation), 1.0)
    # 40 noise seeds through the one compiled function: the spread of the estimates is the standard error
    values = []
    for seed in range(40):
        y = y0 + SIGMA * np.random.default_rng(100 + seed).standard_normal(T.size)
        e = blocks.estimate(d, {"msd.y": (T, y)}, TRUTH, noise=SIGMA, simulate_fit=False)
        assert e.stats["compile_s"] == 0.0
        values.append([e.values[n] for n in TRUTH])
    spread = np.std(values, axis=0, ddof=1)
    ratio = spread / np.array([est.std_errors[n] for n in TRUTH])
    assert np.all((0.8 <= ratio) & (ratio <= 1.25)), ratio


def test_two_experiments_with_different_inputs_and_an_unknown_initial_state():
    d = msd()
    x0s = [np.array([0.3, -0.2]), np.array([-0.5, 0.4])]
    exps = []
    for k, (amp, x0) in enumerate(zip((1.0, 3.0), x0s)):
        ctx = blocks.Context.default(d)
        ctx.set_parameter("f.amplitude", amp)
        ctx.x[:] = x0
        y = blocks.simulate(d, 10.0, dt=0.01, context=ctx, record=["msd.y"])["msd.y"][::5]
        exps.append(blocks.Experiment({"msd.y": (T, y)}, params={"f.amplitude": amp}))
    est = blocks.estimate(d, exps, GUESS, x0_free=["msd"], simulate_fit=False)
    for name, value in TRUTH.items():
        assert abs(est.values[name] - value) <= 1e-8 * value
    for k in range(2):
        np.testing.assert_allclose(est.x0[k]["msd"], x0s[k], atol=1e-8)
        assert f"msd.x[0]@{k}" in est.std_errors


def test_an_iterate_whose_run_is_not_finite_is_backed_off():
    """Without the log scale, steps from a far guess take m near or below 0, where the run overflows. The
    solve rejects such trials (a larger damping, a shorter step) and still reaches the truth."""
    d = msd()
    est = blocks.estimate(d, {"msd.y": (T, _clean(d))}, {"msd.m": 0.05, "msd.k": 10.0, "msd.c": 0.5},
                          log_scale=False, simulate_fit=False)
    assert est.stats["rejected_nonfinite"] >= 1
    assert abs(est.values["msd.m"] - 1.0) <= 1e-8


def test_ipopt_with_the_exact_hessian_agrees_with_levenberg_marquardt():
    d = msd()
    t = T[:61]  # 3 s: IPOPT evaluates the symbolic graph
    y = _clean(d)[:61] + SIGMA * np.random.default_rng(3).standard_normal(t.size)
    lm = blocks.estimate(d, {"msd.y": (t, y)}, GUESS, noise=SIGMA, simulate_fit=False)
    ip = blocks.estimate(d, {"msd.y": (t, y)}, GUESS, noise=SIGMA, method="ipopt", simulate_fit=False)
    assert ip.stats["converged"], ip.stats
    for name in TRUTH:
        assert abs(ip.values[name] - lm.values[name]) <= 1e-6 * lm.std_errors[name], name
        assert abs(ip.std_errors[name] - lm.std_errors[name]) <= 1e-6 * lm.std_errors[name]


def test_huber_loss_shrugs_off_outliers():
    d = msd()
    y = _clean(d) + SIGMA * np.random.default_rng(4).standard_normal(T.size)
    y[::20] += 0.5  # eleven gross outliers
    l2 = blocks.estimate(d, {"msd.y": (T, y)}, GUESS, noise=SIGMA, simulate_fit=False)
    hub = blocks.estimate(d, {"msd.y": (T, y)}, GUESS, noise=SIGMA, loss="huber", simulate_fit=False)
    err = lambda e: max(abs(e.values[n] - v) / v for n, v in TRUTH.items())
    assert err(hub) < 0.2 * err(l2)


def test_bad_input_is_a_typed_error():
    d = msd()
    with pytest.raises(blocks.errors.UnknownNameError, match="msd.m"):
        blocks.estimate(d, {"msd.y": (T, T)}, {"msd.mm": 1.0})
    with pytest.raises(blocks.errors.UnknownNameError):
        blocks.estimate(d, {"msd.yy": (T, T)}, GUESS)
    with pytest.raises(blocks.errors.SolverConfigError, match="loss"):
        blocks.estimate(d, {"msd.y": (T, T)}, GUESS, loss="l1")
    with pytest.raises(blocks.errors.ParameterError, match="lower bound"):
        blocks.estimate(d, {"msd.y": (T, T)}, {"msd.m": (2.0, 1.0)})

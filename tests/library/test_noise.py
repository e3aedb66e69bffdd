"""Seeded noise: the same samples interpreted, fused and in a batch sweep; the declared statistics."""

import numpy as np
import pytest

import blocks
import blocks.library as L
from blocks.errors import ParameterError
from blocks.library.noise import uniform_stream


def noise_diagram(block):
    b = blocks.DiagramBuilder()
    b.add(block)
    b.add(L.Integrator(name="acc"))           # something continuous driven by the noise
    b.connect(f"{block.name}.y", "acc.u")
    return b.build()


def test_white_noise_same_samples_interpreted_fused_and_batch():
    d = noise_diagram(L.WhiteNoise(0.5, period=1e-2, seed=7, name="w"))
    a = blocks.simulate(d, 2.0, dt=1e-2)
    f = blocks.simulate(d, 2.0, dt=1e-2, fused=True)
    np.testing.assert_allclose(f["w.y"], a["w.y"], rtol=0, atol=1e-15)
    batch = blocks.batch_simulate(d, [{"w.seed": 7.0}, {"w.seed": 8.0}], 2.0, dt=1e-2)
    np.testing.assert_allclose(batch[0]["w.y"], a["w.y"], rtol=0, atol=1e-15)
    b8 = blocks.simulate(d, 2.0, dt=1e-2, params={"w.seed": 8.0})
    np.testing.assert_allclose(batch[1]["w.y"], b8["w.y"], rtol=0, atol=1e-15)
    assert not np.allclose(b8["w.y"], a["w.y"])
    assert a.params["w.seed"] == 7.0


def test_uniform_samples_are_the_documented_generator():
    d = noise_diagram(L.RandomSource("uniform", low=-1.0, high=3.0, period=0.1, seed=3, name="r"))
    res = blocks.simulate(d, 1.0, dt=0.1)
    draws = uniform_stream(3, 11)
    np.testing.assert_array_equal(res["r.y"], -1.0 + 4.0 * draws)    # one draw per sample, held: exact


def test_sample_statistics_match_the_declared_power():
    n = 20000
    T = 1e-3
    d = noise_diagram(L.BandLimitedWhiteNoise(0.02, period=T, seed=11, name="w"))
    y = blocks.simulate(d, (n - 1) * T, dt=T, fused=True, record=["w.y"])["w.y"]
    var = 0.02 / T
    # sample variance of n Gaussian samples: standard error var * sqrt(2 / n); 4 sigma
    assert abs(np.var(y) - var) < 4 * var * np.sqrt(2.0 / n)
    assert abs(np.mean(y)) < 4 * np.sqrt(var / n)
    lag1 = np.corrcoef(y[:-1], y[1:])[0, 1]
    assert abs(lag1) < 4 / np.sqrt(n)
    u = blocks.simulate(noise_diagram(L.RandomSource("uniform", period=T, seed=5, name="r")), 5.0, dt=T,
                        fused=True, record=["r.y"])["r.y"]
    assert abs(np.mean(u) - 0.5) < 4 * np.sqrt(1 / 12 / u.size) and 0.0 < u.min() and u.max() < 1.0


def test_vector_noise_has_independent_elements_and_errors():
    d = noise_diagram(L.WhiteNoise(1.0, period=1e-3, seed=1, shape=3, name="w"))
    y = blocks.simulate(d, 4.0, dt=1e-3, fused=True, record=["w.y"])["w.y"]
    c = np.corrcoef(y.T)
    assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 4 / np.sqrt(y.shape[0]))
    with pytest.raises(ParameterError, match="seed' must be a non-negative integer"):
        L.WhiteNoise(seed=1.5)
    with pytest.raises(ParameterError, match="parameter 'std' must be >= 0"):
        L.WhiteNoise(-1.0)


def two_default_noises():
    """A process noise and a sensor noise left at their default seeds (BandLimitedWhiteNoise and WhiteNoise)."""
    b = blocks.DiagramBuilder()
    b.add(L.BandLimitedWhiteNoise(1e-3, period=1e-3, name="process"))
    b.add(L.WhiteNoise(1.0, period=1e-3, name="sensor"))
    b.add(L.Sum("++", name="s"))
    b.add(L.Integrator(name="acc"))
    b.connect("process.y", "s.u0")
    b.connect("sensor.y", "s.u1")
    b.connect("s.y", "acc.u")
    return b.build()


def test_default_noise_streams_are_independent_and_reproducible():
    from blocks.library.noise import path_seed
    n, T = 100_000, 1e-3
    d = two_default_noises()
    rec = ["process.y", "sensor.y"]
    f = blocks.simulate(d, (n - 1) * T, dt=T, fused=True, record=rec)
    p, s = f["process.y"], f["sensor.y"]
    assert p.size == s.size == n
    assert abs(np.corrcoef(p, s)[0, 1]) < 0.01  # 4 standard errors of a zero correlation are 0.013
    # the seeds come from the blocks' paths: recorded with the result, the same in a new diagram and process
    assert f.params["process.seed"] == path_seed("process") and f.params["sensor.seed"] == path_seed("sensor")
    again = blocks.simulate(two_default_noises(), (n - 1) * T, dt=T, fused=True, record=rec)
    np.testing.assert_array_equal(again["sensor.y"], s)
    np.testing.assert_array_equal(again["process.y"], p)
    interp = blocks.simulate(d, 1999 * T, dt=T, record=rec)  # the interpreted engine draws the same
    np.testing.assert_allclose(interp["sensor.y"], s[:2000], rtol=0, atol=1e-15)
    draws = uniform_stream(path_seed("sensor"), 2)  # and it is the documented generator at that seed
    assert interp["sensor.y"][0] == pytest.approx(np.sqrt(-2 * np.log(draws[0])) * np.cos(2 * np.pi * draws[1]),
                                                  rel=1e-14)


def test_seed_overrides_the_path_seed_and_nesting_changes_it():
    from blocks.library.noise import path_seed
    b = blocks.DiagramBuilder("inner")
    b.add(L.WhiteNoise(1.0, period=0.1, name="w"))
    b.export_output("w.y", "y")
    inner = b.build()
    top = blocks.DiagramBuilder("top")
    top.add(inner)
    top.add(L.WhiteNoise(1.0, period=0.1, seed=5, name="fixed"))
    d = top.build()
    res = blocks.simulate(d, 1.0, dt=0.1)
    assert res.params["inner.w.seed"] == path_seed("inner.w") != path_seed("w")
    assert res.params["fixed.seed"] == 5.0
    same = blocks.simulate(noise_diagram(L.WhiteNoise(1.0, period=0.1, seed=5, name="fixed")), 1.0, dt=0.1)
    np.testing.assert_array_equal(res["fixed.y"], same["fixed.y"])
    over = blocks.simulate(d, 1.0, dt=0.1, params={"inner.w.seed": 5.0})  # a parameter override as before
    np.testing.assert_array_equal(over["inner.w.y"], same["fixed.y"])

"""Seeded random sources: RandomSource (uniform or Gaussian), WhiteNoise, BandLimitedWhiteNoise.

The generator is L'Ecuyer's combined multiplicative congruential generator (1988; period
about 2.3e18), written in floating-point arithmetic that is exact in IEEE doubles
(every product is below 2^53, ``fmod`` is exact), so the interpreted engine, the fused C
loop, the batch kernel and exported FMUs draw bit-identical uniforms; Gaussian samples use
Box-Muller (``sqrt(-2 ln u1) cos(2 pi u2)``), equal to the last rounding of ``log``/``cos``.
Each element of the output has its own stream, started from ``numpy.random.SeedSequence
([seed, element])``; the seed is a declared parameter, so a sweep over seeds is a sweep
like any other and every run records its seed in ``res.params``.

Without ``seed=`` a block's default seed is :func:`path_seed` of its path in the simulated
diagram (``"plant.noise"``): two noise blocks left at their defaults draw independent streams
(a process noise and a sensor noise must not be one signal twice), and a rerun, the fused
loop, the batch kernel and a fresh process draw the same ones. ``seed=`` (or the parameter
override ``params={"noise.seed": 7}``) fixes it.

The blocks are discrete (:class:`blocks.SampleTime`): at each hit ``t_k = k period`` the
output is the k-th draw of the stream (the first at ``t = 0``), held until the next hit;
the update then advances the generator.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from typing import Any

import numpy as np

from ..block import Block, LocalContext, SampleTime
from ..errors import DeclarationError, ParameterError
from ..checks import nonnegative, ordered, positive
from ._common import declare_shaped, fmod, scalar, shape_is_open
from .feedthrough import Param

__all__ = ["RandomSource", "WhiteNoise", "BandLimitedWhiteNoise", "path_seed", "uniform_stream"]

_M1, _A1 = 2147483563.0, 40014.0
_M2, _A2 = 2147483399.0, 40692.0


def _advance(xp: Any, s1: Any, s2: Any) -> tuple[Any, Any, Any]:
    s1 = fmod(xp, _A1 * s1, _M1)
    s2 = fmod(xp, _A2 * s2, _M2)
    d = s1 - s2
    d = d + (_M1 - 1.0) * (d < 1.0) if xp.symbolic else np.where(d < 1.0, d + (_M1 - 1.0), d)
    return s1, s2, d / _M1


def _seed_state(seed: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    s1, s2 = np.empty(n), np.empty(n)
    for i in range(n):
        a, b = np.random.SeedSequence([int(seed), i]).generate_state(2, dtype=np.uint64)
        s1[i] = 1.0 + float(int(a) % int(_M1 - 1))
        s2[i] = 1.0 + float(int(b) % int(_M2 - 1))
    return s1, s2


def uniform_stream(seed: int, count: int, element: int = 0) -> np.ndarray:
    """The first ``count`` uniforms in (0, 1) of the stream of ``element`` for ``seed`` (for tests and docs).

    Parameters
    ----------
    seed : int
        The block's seed.
    count : int
        Number of draws.
    element : int, default 0
        Flat index of the output element.
    """
    s1, s2 = _seed_state(seed, element + 1)
    a, b = s1[element:element + 1], s2[element:element + 1]
    from ..backend import NUMPY
    out = np.empty(count)
    for k in range(count):
        a, b, u = _advance(NUMPY, a, b)
        out[k] = u[0]
    return out


def path_seed(path: str) -> int:
    """The default seed of a noise block at ``path`` in the simulated diagram: 48 bits of SHA-256 of the path.

    Parameters
    ----------
    path : str
        The block's hierarchical path (``"plant.noise"``).

    Returns
    -------
    int
        In ``[0, 2**48)``: the same in every process and version, different for different paths.
    """
    return int.from_bytes(hashlib.sha256(path.encode()).digest()[:6], "big")


def _seed_check(value: np.ndarray) -> str | None:
    v = float(value)
    if v < 0 or v != int(v) or v >= 2 ** 53:
        return "must be a non-negative integer"
    return None


class RandomSource(Block):
    """Random samples, uniform on ``[low, high)`` or Gaussian ``N(mean, std^2)``, drawn every ``period``.

    Parameters
    ----------
    distribution : {"gaussian", "uniform"}, default "gaussian"
    mean, std : array_like, default 0.0, 1.0
        Gaussian parameters (unit of ``y``); ``std >= 0``.
    low, high : array_like, default 0.0, 1.0
        Uniform bounds, ``low <= high``.
    period : float, default 1e-3
        Sample period [s].
    seed : int, optional
        Seed; a declared parameter (sweepable, recorded with every result). Default:
        :func:`path_seed` of the block's path in the simulated diagram (independent default streams).
    shape, name
        Shape of ``y`` (independent elements); default from the arguments, or from the wiring; and the block's name.

    Ports: y : output, ``shape``; no inputs. Sample time: discrete, ``period`` (held between draws).
    """

    def __init__(self, distribution: str = "gaussian", *, mean: Any = 0.0, std: Any = 1.0, low: Any = 0.0,
                 high: Any = 1.0, period: float = 1e-3, seed: int | None = None, shape: Any = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        if distribution not in ("gaussian", "uniform"):
            raise DeclarationError(f"{type(self).__name__} '{self.name}': distribution must be 'gaussian' or "
                                   f"'uniform', got {distribution!r}", block=self.name, parameter="distribution")
        self.distribution = distribution
        self.period = scalar(self, "period", period, positive)
        self._path_seeded = seed is None  # the default seed comes from the block's path (parameters_at)
        values = ({"mean": Param(mean, "mean"), "std": Param(std, "standard deviation", nonnegative)}
                  if distribution == "gaussian" else
                  {"low": Param(low, "lower bound"), "high": Param(high, "upper bound", ordered("low", "high"))})
        values = {"seed": Param(0.0 if seed is None else seed, "generator seed (default: from the block's path in "
                                "the diagram)", _seed_check, scalar=True), **values}
        shp = declare_shaped(self, shape, values, ())
        self._shape = shp
        n = self._n = int(np.prod(shp)) if shp else 1
        self.declare_sample_time(SampleTime.discrete(self.period))
        self.declare_discrete_state((2 * n,), initial=self._initial_streams)
        self.declare_output("y", shp, self.calc_y, feedthrough=())
        self.declare_update(self.update)
        if shape_is_open(shape, values):
            self.declare_inferred_shape()

    def _initial_streams(self, p: dict[str, np.ndarray]) -> np.ndarray:
        # a method, not a closure: the block pickles
        s1, s2 = _seed_state(float(p["seed"]), self._n)
        return np.concatenate([s1, s2])

    def parameters_at(self, path: str) -> dict[str, Any]:
        """The parameters, with the default seed :func:`path_seed` ``(path)`` unless ``seed=`` was given.

        Parameters
        ----------
        path : str
            The block's path in the simulated diagram.
        """
        params = self.parameters
        if self._path_seeded:
            params["seed"] = replace(params["seed"], default=np.array(float(path_seed(path))))
        return params

    def _draw(self, ctx: LocalContext) -> tuple[Any, Any, Any]:
        xp, z, n, p = ctx.xp, ctx.z, self._n, ctx.p
        s1, s2 = z[:n], z[n:2 * n]
        s1, s2, u1 = _advance(xp, s1, s2)
        if self.distribution == "uniform":
            lo, hi = self._flat(xp, p["low"]), self._flat(xp, p["high"])
            return s1, s2, lo + (hi - lo) * u1
        s1, s2, u2 = _advance(xp, s1, s2)
        g = xp.sqrt(-2.0 * xp.log(u1)) * xp.cos(2.0 * np.pi * u2)
        return s1, s2, self._flat(xp, p["mean"]) + self._flat(xp, p["std"]) * g

    def _flat(self, xp: Any, v: Any) -> Any:
        if len(self._shape) == 2:
            return xp.reshape(v, (self._n,))
        return v

    def update(self, ctx: LocalContext) -> Any:
        """The generator state after this hit's draw."""
        s1, s2, _ = self._draw(ctx)
        return ctx.xp.concat([s1, s2])

    def calc_y(self, ctx: LocalContext) -> Any:
        y = self._draw(ctx)[2]
        if self._shape == ():
            return y[0]
        return y if len(self._shape) == 1 else ctx.xp.reshape(y, self._shape)


class WhiteNoise(RandomSource):
    """Discrete Gaussian white noise: independent ``N(mean, std^2)`` samples every ``period``, held.

    Parameters
    ----------
    std : array_like, default 1.0
        Standard deviation of each sample (unit of ``y``).
    mean : array_like, default 0.0
        Mean.
    period : float, default 1e-3
        Sample period [s].
    seed : int, optional
        Seed (a declared parameter); default :func:`path_seed` of the block's path (independent streams).
    shape, name
        Shape of ``y``; default from the arguments, or from the wiring; and the block's name.

    Ports: y : output, ``shape``. Sample time: discrete, ``period``.
    """

    def __init__(self, std: Any = 1.0, *, mean: Any = 0.0, period: float = 1e-3, seed: int | None = None,
                 shape: Any = None, name: str | None = None) -> None:
        super().__init__("gaussian", mean=mean, std=std, period=period, seed=seed, shape=shape, name=name)


class BandLimitedWhiteNoise(RandomSource):
    """Simulink's Band-Limited White Noise: samples of variance ``power / period``, every ``period``.

    Continuous white noise of power spectral density ``power`` [unit^2 s] seen through a
    zero-order hold of period ``T`` has samples of variance ``power / T``; choose ``T``
    about 1/100 of the smallest time constant of the system it drives.

    Parameters
    ----------
    power : array_like, default 0.1
        Noise power (PSD height) [unit^2 s], >= 0.
    period : float, default 0.1
        Sample period [s].
    seed : int, optional
        Seed (a declared parameter); default :func:`path_seed` of the block's path (independent streams).
    shape, name
        Shape of ``y``; default from ``power``, or from the wiring; and the block's name.

    Ports: y : output, ``shape``. Sample time: discrete, ``period``.

    Notes
    -----
    The parameter is ``std = sqrt(power / period)`` (declared as ``std``, the block's
    ``power`` attribute keeps the argument).
    """

    def __init__(self, power: Any = 0.1, *, period: float = 0.1, seed: int | None = None, shape: Any = None,
                 name: str | None = None) -> None:
        pw = np.asarray(power, dtype=float)
        if np.any(pw < 0):
            raise ParameterError(f"BandLimitedWhiteNoise '{name}': power must be >= 0, got {power!r}", block=name,
                                 parameter="power")
        self.power = pw
        per = float(period) if np.ndim(period) == 0 and float(period) > 0 else period
        super().__init__("gaussian", std=np.sqrt(pw / per), period=period, seed=seed, shape=shape, name=name)

"""Random well-posed diagrams of the library's symbolic blocks, and the execution paths that run them.

:func:`random_diagram` draws, from one seed, a diagram of one to three independent loops. Each loop
is a source (smooth, or switching at times on or off the step grid), optionally sampled by a hold,
into ``e = r - y``, a gain, a Saturation or a DeadZone or neither, a discrete block (a
DiscreteIntegrator of any method or a UnitDelay, at a multiple of the step) or none, a TransportDelay
of a multiple of the step or none, and a continuous block whose state breaks the loop (an
Integrator or a first-order lag) giving ``y``. Every ``y`` is an output of the diagram.

:func:`run_paths` runs one diagram on every path (interpreted, fused, a batch of several parameter
sets, an exported co-simulation FMU run by FMPy, the same FMU re-imported as a block) and
:func:`disagreements` compares every pair.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import blocks
from blocks import library as L

DT = 0.01       #: the step of every path [s]
T_END = 1.0     #: the horizon [s]
RTOL = 1e-9     #: every pair of paths agrees to this, relative to the signal's peak (at least 1)

SWITCHING = ("step", "pulse", "square", "data")
SMOOTH = ("sine", "constant")


class _Builder:
    """A DiagramBuilder that also writes the Python that builds the same diagram (the reproducer)."""

    def __init__(self, name: str) -> None:
        self.b = blocks.DiagramBuilder(name)
        self.code = [f"b = blocks.DiagramBuilder({name!r})"]

    def add(self, expr: str) -> None:
        import control as ct
        self.b.add(eval(expr, {"L": L, "ct": ct, "np": np}))
        self.code.append(f"b.add({expr})")

    def connect(self, src: str, dst: str) -> None:
        self.b.connect(src, dst)
        self.code.append(f"b.connect({src!r}, {dst!r})")

    def export_output(self, src: str, name: str) -> str:
        self.code.append(f"b.export_output({src!r}, {name!r})")
        return self.b.export_output(src, name)


@dataclass
class Drawn:
    """A drawn diagram: the diagram, its outputs, the parameter sets of the batch, what was drawn."""

    seed: int
    diagram: Any
    outputs: list[str]
    batch: list[dict[str, float]]
    recipe: list[dict[str, Any]] = field(default_factory=list)
    code: list[str] = field(default_factory=list)


def _time(rng: np.random.Generator, on_grid: bool, lo: float = 0.05, hi: float = 0.9) -> float:
    """A time in [lo, hi]: a multiple of DT, or one well off the grid."""
    k = int(rng.integers(round(lo / DT), round(hi / DT)))
    return k * DT if on_grid else (k + float(rng.uniform(0.2, 0.8))) * DT


def _source(rng, i: str, kind: str, on_grid: bool) -> tuple[str, dict]:
    """The constructor call of a source (as code) and what was drawn."""
    name = f"src{i}"
    if kind == "sine":
        a, w, ph = float(rng.uniform(0.5, 3.0)), float(rng.uniform(1.0, 8.0)), float(rng.uniform(0, 3))
        return f"L.Sine({a!r}, {w!r}, {ph!r}, name={name!r})", {"amplitude": a, "frequency": w}
    if kind == "constant":
        c = float(rng.uniform(-2, 2))
        return f"L.Constant({c!r}, name={name!r})", {"value": c}
    if kind == "step":
        st, a, b = _time(rng, on_grid), float(rng.uniform(-1, 1)), float(rng.uniform(-3, 3))
        return f"L.Step({st!r}, {a!r}, {b!r}, name={name!r})", {"step_time": st}
    if kind == "pulse":
        period = (int(rng.integers(10, 40)) * DT) if on_grid else _time(rng, False, 0.1, 0.4)
        duty = 0.5 if on_grid else float(rng.uniform(0.2, 0.8))
        delay = _time(rng, on_grid, 0.0 + DT, 0.3)
        a = float(rng.uniform(0.5, 2))
        return (f"L.Pulse({a!r}, period={period!r}, duty={duty!r}, delay={delay!r}, name={name!r})",
                {"period": period, "duty": duty, "delay": delay})
    if kind == "square":
        f = 1.0 / (2 * int(rng.integers(10, 40)) * DT) if on_grid else float(rng.uniform(1.1, 3.3))
        a = float(rng.uniform(0.5, 2))
        return f"L.Square({a!r}, frequency={f!r}, name={name!r})", {"frequency": f}
    if kind == "data":
        n = int(rng.integers(3, 6))
        tt = np.sort(np.array([_time(rng, on_grid, 0.05, 0.95) for _ in range(n)]))
        tt = tt[np.concatenate([[True], np.diff(tt) > 1e-9])]
        if tt.size < 2:
            tt = np.array([0.2, 0.6])
        vv = rng.uniform(-2, 2, tt.size)
        return f"L.FromData({tt.tolist()!r}, {vv.tolist()!r}, method='hold', name={name!r})", {"t": tt.tolist()}
    raise ValueError(kind)


def random_diagram(seed: int, switch_into_continuous: bool = False, smooth_only: bool = False) -> Drawn:
    """The diagram of ``seed`` (one to three loops).

    Parameters
    ----------
    seed : int
        Seed of the generator (the diagram is a function of it).
    switch_into_continuous : bool
        Let a switching source reach the continuous part directly (not only through a hold).
    smooth_only : bool
        Draw smooth sources only (Sine, Constant) and no TransportDelay (whose ``t = delay`` is a
        known switch time): the switches are then the Saturation's and DeadZone's corners and the
        discrete blocks' hits.
    """
    return packed([seed], switch_into_continuous, smooth_only)


def packed(seeds: list[int], switch_into_continuous: bool = False, smooth_only: bool = False) -> Drawn:
    """The diagrams of ``seeds`` side by side in one diagram (one compilation per path for all of them).

    The loops of seed ``s`` are named ``s{s}_...`` and its outputs ``s{s}_y0, ...``.
    """
    b = _Builder(f"fuzz{seeds[0]}" + (f"_{len(seeds)}" if len(seeds) > 1 else ""))
    outputs, recipe, gains = [], [], []
    for seed in seeds:
        o, r, g = _add_loops(b, seed, switch_into_continuous, smooth_only)
        outputs += o
        recipe += r
        gains += g
    batch = [{name: value * f for name, value in gains} for f in (1.0, 0.7, 1.3)]
    return Drawn(seeds[0], b.b.build(), outputs, batch, recipe, b.code + [f"batch = {batch!r}"])


def _add_loops(b: _Builder, seed: int, switch_into_continuous: bool, smooth_only: bool) -> tuple[list[str], list[dict], list[tuple[str, float]]]:
    rng = np.random.default_rng(seed)
    outputs, recipe, gains = [], [], []
    for j in range(int(rng.integers(1, 4))):
        i = f"s{seed}_{j}"
        kind = str(rng.choice(SMOOTH if smooth_only else SWITCHING + SMOOTH))
        on_grid = bool(rng.integers(0, 2))
        src, info = _source(rng, i, kind, on_grid)
        b.add(src)
        r = f"src{i}.y"
        held = kind in SWITCHING and (not switch_into_continuous or bool(rng.integers(0, 2)))
        if held or rng.random() < 0.2:
            m = int(rng.integers(1, 6))
            b.add(f"L.ZeroOrderHold({m * DT!r}, name='zoh{i}')")
            b.connect(r, f"zoh{i}.u")
            r = f"zoh{i}.y"
        b.add(f"L.Sum('+-', name='e{i}')")
        b.connect(r, f"e{i}.u0")
        k = float(rng.uniform(0.5, 5.0))
        b.add(f"L.Gain({k!r}, name='k{i}')")
        gains.append((f"k{i}.K", k))
        b.connect(f"e{i}.y", f"k{i}.u")
        sig = f"k{i}.y"
        nonlin = str(rng.choice(["saturation", "deadzone", "none"]))
        if nonlin == "saturation":
            lim = float(rng.uniform(0.3, 1.5))
            b.add(f"L.Saturation({-lim!r}, {lim!r}, name='n{i}')")
        elif nonlin == "deadzone":
            lim = float(rng.uniform(0.05, 0.5))
            b.add(f"L.DeadZone({-lim!r}, {lim!r}, name='n{i}')")
        if nonlin != "none":
            b.connect(sig, f"n{i}.u")
            sig = f"n{i}.y"
        disc = str(rng.choice(["forward_euler", "backward_euler", "trapezoidal", "unit_delay", "none", "none"]))
        if disc != "none":
            m = int(rng.integers(1, 6))
            if disc == "unit_delay":
                b.add(f"L.UnitDelay({m * DT!r}, name='d{i}')")
            else:
                b.add(f"L.DiscreteIntegrator({float(rng.uniform(0.5, 3.0))!r}, period={m * DT!r}, method={disc!r}, "
                      f"name='d{i}')")
            b.connect(sig, f"d{i}.u")
            sig = f"d{i}.y"
        delay = int(rng.integers(0, 4))
        if smooth_only:  # a TransportDelay's t = delay is a known switch time too
            delay = 0
        if delay:
            b.add(f"L.TransportDelay({delay * 5 * DT!r}, period={DT!r}, name='td{i}')")
            b.connect(sig, f"td{i}.u")
            sig = f"td{i}.y"
        plant = str(rng.choice(["integrator", "lag"]))
        if plant == "integrator":
            b.add(f"L.Integrator(name='p{i}')")
        else:
            b.add(f"L.TransferFunction(ct.tf([1.0], [{float(rng.uniform(0.2, 1.0))!r}, 1.0]), name='p{i}')")
        b.connect(sig, f"p{i}.u")
        b.connect(f"p{i}.y", f"e{i}.u1")
        outputs.append(b.export_output(f"p{i}.y", f"y{i}"))
        recipe.append({"seed": seed, "source": kind, "on_grid": on_grid, "source_info": info,
                       "held": r.startswith("zoh"), "nonlinearity": nonlin, "discrete": disc,
                       "delay_steps": delay * 5, "plant": plant})
    return outputs, recipe, gains


def run_paths(drawn: Drawn, fmu_dir: Path | None = None, simd: bool = False) -> dict[str, np.ndarray]:
    """``{path: outputs (n_samples, n_outputs)}`` for the first parameter set, and ``batch[j]`` for the others.

    ``interpreted`` and ``fused`` (RK4, dt = DT), ``batch0..`` (the compiled batch, one per
    parameter set, with ``interpreted_p{j}`` the interpreted run of set ``j``), and with ``fmu_dir``
    ``fmpy`` (the exported co-simulation FMU run by FMPy) and ``reimported`` (that FMU as a block).
    ``simd`` runs the batch in SIMD lanes (a kernel of its own to compile; by default the batch
    driver runs the scalar kernel the fused path compiled).
    """
    from blocks import batch_simulate
    d, outs = drawn.diagram, drawn.outputs
    kw = dict(solver="rk4", dt=DT, record=outs)
    runs: dict[str, np.ndarray] = {}

    def cols(res):
        return np.column_stack([np.asarray(res[o], dtype=float).reshape(len(res.t)) for o in outs])

    runs["interpreted"] = cols(blocks.simulate(d, T_END, **kw))
    runs["fused"] = cols(blocks.simulate(d, T_END, fused=True, **kw))
    for j, res in enumerate(batch_simulate(d, drawn.batch, T_END, dt=DT, record=outs, simd=simd)):
        if isinstance(res, Exception):
            raise res
        runs[f"batch{j}"] = cols(res)
        if j:
            runs[f"interpreted_p{j}"] = cols(blocks.simulate(d, T_END, params=drawn.batch[j], **kw))
    if fmu_dir is not None:
        import fmu
        from fmpy import simulate_fmu
        path = fmu.export_fmu(d, Path(fmu_dir) / f"fuzz{drawn.seed}.fmu", step=DT)
        out = simulate_fmu(str(path), stop_time=T_END, output_interval=DT)
        names = out.dtype.names
        fmi = [o if o in names else f"{o}[0]" for o in outs]  # a lag's output is a vector of one
        runs["fmpy"] = np.column_stack([out[o] for o in fmi])
        b = blocks.DiagramBuilder()
        m = b.add(fmu.load_fmu(path, name="m", step=DT))
        for o in outs:
            b.export_output(f"m.{o}", o)
        runs["reimported"] = cols(blocks.simulate(b.build(), T_END, **kw))
    return runs


def disagreements(runs: dict[str, np.ndarray], rtol: float = RTOL) -> list[tuple[str, str, int, float]]:
    """Every pair of runs of one parameter set that differs by more than ``rtol`` (relative to the peak).

    Parameter set 0: ``interpreted, fused, batch0, fmpy, reimported``; set ``j``: ``interpreted_p{j},
    batch{j}``. Returns ``(path a, path b, output index, worst relative difference)`` per output.
    """
    groups = [[k for k in ("interpreted", "fused", "batch0", "fmpy", "reimported") if k in runs]]
    j = 1
    while f"batch{j}" in runs:
        groups.append([f"interpreted_p{j}", f"batch{j}"])
        j += 1
    bad = []
    for group in groups:
        for ia, a in enumerate(group):
            for b in group[ia + 1:]:
                A, B = runs[a], runs[b]
                if A.shape != B.shape:
                    bad.append((a, b, -1, np.inf))
                    continue
                scale = np.maximum(1.0, np.max(np.abs(A), axis=0))
                err = np.max(np.abs(A - B) / scale, axis=0) if A.size else np.zeros(0)
                for o in np.flatnonzero(~(err <= rtol)):
                    bad.append((a, b, int(o), float(err[o])))
    return bad


def reproducer(drawn: Drawn, bad: list, error: str | None = None, with_fmu: bool = False) -> str:
    """A self-contained script that builds the diagram and runs it on every path (no generator needed)."""
    head = (f"Paths that disagree on random diagram {drawn.seed} ({len(bad)} pairs x outputs beyond "
            f"{RTOL:g} relative)" if error is None else f"A path failed on random diagram {drawn.seed}: {error}")
    lines = ['"""' + head + ".", "", "Drawn: " + json.dumps(drawn.recipe), "Disagreements (a, b, output, "
             "relative difference): " + repr(bad)[:2000], '"""', "import numpy as np", "import control as ct",
             "import blocks", "from blocks import library as L", "from blocks import batch_simulate",
             "", *drawn.code, "d = b.build()", f"outs = {drawn.outputs!r}",
             f"kw = dict(solver='rk4', dt={DT!r}, record=outs)",
             f"a = blocks.simulate(d, {T_END!r}, **kw)", f"f = blocks.simulate(d, {T_END!r}, fused=True, **kw)",
             f"runs = batch_simulate(d, batch, {T_END!r}, dt={DT!r}, record=outs)",
             "for o in outs:",
             "    print(o, 'fused - interpreted', np.max(np.abs(np.asarray(f[o]) - np.asarray(a[o]))),",
             "          'batch - interpreted', np.max(np.abs(np.asarray(runs[0][o]) - np.asarray(a[o]))))"]
    if with_fmu:
        lines += ["import fmu", "from fmpy import simulate_fmu",
                  f"path = fmu.export_fmu(d, 'repro.fmu', step={DT!r})",
                  f"out = simulate_fmu(str(path), stop_time={T_END!r}, output_interval={DT!r})",
                  "for o in outs:",
                  "    col = out[o] if o in out.dtype.names else out[o + '[0]']",
                  "    print(o, 'fmpy - interpreted', np.max(np.abs(col - np.asarray(a[o]).reshape(len(col)))))"]
    lines.append("")
    return "\n".join(lines)

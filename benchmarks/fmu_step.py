"""Benchmark: the per-step cost of a co-simulation ``FMUBlock`` against FMPy's own master loop.

One FMU (the two-link arm exported by :func:`fmu.export_fmu`, FMI 2 and 3, one internal RK4 step per
communication step h = 1 ms, so the FMU's own work is small and the coupling dominates), 2000
communication steps with a constant torque, measured three ways in one process:

1. FMPy's loop: ``setReal``/``setFloat64`` of the inputs, ``doStep``, ``getReal``/``getFloat64`` of the
   four outputs, on FMPy's ``FMU2Slave``/``FMU3Slave`` (the baseline);
2. ``blocks.simulate`` of a diagram ``Constant -> FMUBlock`` (fixed step h, the FMU outputs recorded);
3. the same diagram with a native ``ZeroOrderHold`` in place of the FMU: the engine's own cost of a
   discrete block updated every step (the floor of 2).

Reported: microseconds per step, ``ours_over_fmpy`` = 2 / 1 and the FMU block's own cost above the
engine's floor, ``(2 - 3) / 1``. Best CPU time of ``repeat`` runs each. The benchmarks page of the guide
carries the figures.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import blocks
import fmu
from blocks import library as L

H, N = 1e-3, 2000
TAU = np.array([1.0, 0.5])


def _arm_model():
    here = Path(__file__).resolve().parent.parent / "tests" / "fmu"
    sys.path.insert(0, str(here))
    import _models  # the export tests' two-link arm (a SymbolicModel)
    return _models.arm_model()


def fmpy_loop(path: str, version: int):
    """A function running FMPy's set/doStep/get loop for N steps on a fresh initialization."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(path)
    s = (FMU2Slave if version == 2 else FMU3Slave)(guid=md.guid, unzipDirectory=extract(path),
                                                   modelIdentifier=md.coSimulation.modelIdentifier,
                                                   instanceName="bench")
    s.instantiate() if version == 2 else s.instantiate(eventModeUsed=False, earlyReturnAllowed=False)
    names = {v.name: v.valueReference for v in md.modelVariables}
    vin = [names["tau[0]"], names["tau[1]"]]
    vout = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    n_out = sum(int(np.prod(v.shape)) if getattr(v, "shape", None) else 1
                for v in md.modelVariables if v.causality == "output")
    tau = TAU.tolist()

    def run():
        s.reset()
        if version == 2:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        else:
            s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        t = 0.0
        if version == 2:
            for k in range(N):
                s.setReal(vin, tau)
                s.doStep(t, H)
                s.getReal(vout)
                t = (k + 1) * H
        else:
            for k in range(N):
                s.setFloat64(vin, tau)
                s.doStep(t, H)
                s.getFloat64(vout, n_out)
                t = (k + 1) * H
    return run


def diagram(block) -> blocks.Diagram:
    b = blocks.DiagramBuilder(name="bench")
    b.add(L.Constant(TAU, name="c"))
    b.add(block)
    b.connect("c.y", f"{block.name}.{'tau' if isinstance(block, fmu.FMUBlockBase) else 'u'}")
    return b.build()


def best_of(fns, repeat):
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t0)
    return best


def main(repeat: int = 5) -> dict:
    figures = {}
    with tempfile.TemporaryDirectory(prefix="fmu_step_") as tmp:
        model = _arm_model()
        for version in (2, 3):
            path = str(fmu.export_fmu(model, Path(tmp) / f"arm{version}.fmu", fmi_version=version, step=H,
                                      default_experiment=(0.0, 1.0, H)))
            arm = fmu.load_fmu(path, name="arm", step=H)
            rec = [f"arm.{n}" for n in arm.output_ports]
            d_fmu = diagram(arm)
            d_zoh = diagram(L.ZeroOrderHold(H, shape=(2,), name="zoh"))
            t_end = N * H
            ours = lambda: blocks.simulate(d_fmu, t_end, dt=H, record=rec)  # noqa: E731
            floor = lambda: blocks.simulate(d_zoh, t_end, dt=H, record=["zoh.y"])  # noqa: E731
            base = fmpy_loop(path, version)
            ours(), floor(), base()  # warm up (first compilation, first instantiation)
            t_base, t_ours, t_floor = best_of([base, ours, floor], repeat)
            us = lambda t: t / N * 1e6  # noqa: E731
            f = {"fmpy_loop_us_per_step": us(t_base), "fmublock_us_per_step": us(t_ours),
                 "engine_floor_us_per_step": us(t_floor), "ours_over_fmpy": t_ours / t_base,
                 "block_above_floor_over_fmpy": (t_ours - t_floor) / t_base}
            figures[f"fmi{version}"] = f
            print(f"fmu_step FMI {version}: {N} steps of h = 1 ms (best CPU time of {repeat})")
            print(f"  FMPy set/doStep/get loop : {f['fmpy_loop_us_per_step']:7.1f} us/step   (baseline)")
            print(f"  FMUBlock in simulate     : {f['fmublock_us_per_step']:7.1f} us/step   ratio "
                  f"{f['ours_over_fmpy']:5.2f} x")
            print(f"  engine floor (a ZOH)     : {f['engine_floor_us_per_step']:7.1f} us/step   FMU block above "
                  f"it: {f['block_above_floor_over_fmpy']:5.2f} x the FMPy loop")
            arm.close()
    return figures


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)

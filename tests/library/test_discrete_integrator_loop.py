"""DiscreteIntegrator (every method) in a feedback loop, added before or after its source, on every path:
interpreted, fused, batch and an exported co-simulation FMU, against the hand recursion of the loop."""

from __future__ import annotations

import numpy as np
import pytest

import blocks
import fmu
from blocks import library as L
from blocks import batch_simulate

K, TS, T_END = 2.0, 0.1, 2.0
C = {"forward_euler": 0.0, "backward_euler": 1.0, "trapezoidal": 0.5}


def loop(method: str, integrator_first: bool) -> blocks.Diagram:
    """``r - x`` into the discrete integrator, its output drives ``x' = y`` (r = 1)."""
    b = blocks.DiagramBuilder("diloop")
    parts = [lambda: b.add(L.DiscreteIntegrator(K, period=TS, method=method, name="di")),
             lambda: b.add(L.Constant(1.0, name="r")), lambda: b.add(L.Sum("+-", name="e")),
             lambda: b.add(L.Integrator(name="x"))]
    for add in (parts if integrator_first else parts[::-1]):
        add()
    b.connect("r.y", "e.u0"); b.connect("x.y", "e.u1"); b.connect("e.y", "di.u"); b.connect("di.y", "x.u")
    b.export_output("x.y", "y")
    return b.build()


def recursion(method: str) -> np.ndarray:
    """``x`` at the hits: y_k = z_k + c T K e_k held over [t_k, t_k+1), x_{k+1} = x_k + T y_k, z_{k+1} = z_k + T K e_k."""
    c, x, z, out = C[method], 0.0, 0.0, [0.0]
    for _ in range(round(T_END / TS)):
        e = 1.0 - x
        y = z + c * TS * K * e
        x, z = x + TS * y, z + TS * K * e
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("method", sorted(C))
def test_every_path_runs_the_loop_as_the_recursion(method, tmp_path):
    want = recursion(method)
    runs = {}
    for first in (True, False):
        d = loop(method, first)
        runs[f"interpreted{int(first)}"] = blocks.simulate(d, T_END, solver="rk4", dt=0.01, record=["y"],
                                                           record_dt=TS)["y"]
        runs[f"fused{int(first)}"] = blocks.simulate(d, T_END, solver="rk4", dt=0.01, fused=True, record=["y"],
                                                     record_dt=TS)["y"]
    d = loop(method, True)
    runs["batch"] = batch_simulate(d, [{}, {}], T_END, dt=0.01, record=["y"], record_dt=TS)[1]["y"]
    from fmpy import simulate_fmu
    path = fmu.export_fmu(d, tmp_path / "di.fmu", step=0.01)
    runs["fmu"] = simulate_fmu(str(path), stop_time=T_END, output_interval=TS, output=["y"])["y"]
    for name, y in runs.items():
        np.testing.assert_allclose(y, want, rtol=0, atol=1e-12, err_msg=name)

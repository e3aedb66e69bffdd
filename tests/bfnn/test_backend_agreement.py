"""Every function of every block gives the same numbers on numpy and on CasADi SX (to 1e-13).

Both with numeric parameters and with parameters as CasADi symbols (as a parametric
fusion or a sensitivity analysis would pass them).
"""

import numpy as np
import pytest

from bfnn_blocks import (BLFVirtualControl, ControlLaw, CoriolisEstimator, DesiredTrajectory, FixedTarget,
                         GravityEstimator, ImpedanceReference, InertiaEstimator, TwoLinkArm, Wall)

from .helpers import casadi_eval, num_ctx, same

RNG = np.random.default_rng(17)


def _random_inputs(block):
    u = {}
    for name, port in block.input_ports.items():
        u[name] = RNG.normal(size=port.shape) * 0.3 if port.shape else float(RNG.normal())
    for name in ("q",):
        if name in u:
            u[name] = np.array([1.8, -1.8]) + 0.2 * RNG.normal(size=2)
    for name in ("x", "x_r"):
        if name in u and isinstance(block, BLFVirtualControl):
            u[name] = np.array([1.0, 1.0]) + 0.1 * RNG.normal(size=2)
    return u


def _grow(est, ctx, n_points=4):
    n = sum(k for _, k in est.in_ports)
    xi = np.concatenate([ctx.u[p] for p, _ in est.in_ports])
    for _ in range(n_points):
        xi = xi + 0.7
        k = 0
        for p, size in est.in_ports:
            ctx.u[p] = xi[k:k + size]
            k += size
        ctx.z = np.asarray(est.grow_nodes(ctx), float).copy()
    ctx.x = RNG.normal(size=ctx.x.shape)
    assert n > 0


BLOCKS = [
    ("arm", lambda: TwoLinkArm(), {"x": np.array([1.8, -1.7, 0.3, -0.4])}),
    ("arm_joint", lambda: TwoLinkArm(input="joint"), {"x": np.array([1.2, 0.9, -0.3, 0.2])}),
    ("wall_in", lambda: Wall(), {"u": {"x": np.array([1.25, 0.9])}}),
    ("wall_out", lambda: Wall(), {"u": {"x": np.array([0.95, 0.9])}}),
    ("traj", lambda: DesiredTrajectory(), {"t": 1.3}),
    ("target", lambda: FixedTarget(point=(1.2, 1.0)), {}),
    ("imp", lambda: ImpedanceReference(D_m=np.array([[0.2, 0.03], [0.03, 0.1]])), {"x": np.array([0.8, 1.0, 0.1, 0.2])}),
    ("blf", lambda: BLFVirtualControl(), {}),
    ("blf_zero", lambda: BLFVirtualControl(), {"u": "zero_error"}),
    ("ctrl", lambda: ControlLaw(), {}),
    ("ctrl_tanh", lambda: ControlLaw(sign="tanh", eps=0.05), {}),
    ("ctrl_true", lambda: ControlLaw(model="true"), {}),
    ("est_D", lambda: InertiaEstimator(N_max=8), {"grow": True}),
    ("est_C", lambda: CoriolisEstimator(N_max=8), {"grow": True}),
    ("est_G", lambda: GravityEstimator(N_max=8), {"grow": True}),
]


def _functions(block):
    fns = {f"out:{n}": port.calc for n, port in block.output_ports.items()}
    if block.state_shape is not None:
        fns["derivatives"] = block.derivatives
    for ev in block.events:
        fns[f"guard:{ev.name}"] = ev.guard
    for k, up in enumerate(block.periodic_updates):
        fns[f"update:{k}"] = up.update
    return fns


@pytest.mark.parametrize("symbolic_params", [False, True])
@pytest.mark.parametrize("key,make,setup", BLOCKS, ids=[b[0] for b in BLOCKS])
def test_numpy_and_casadi_agree(key, make, setup, symbolic_params):
    block = make()
    u = _random_inputs(block)
    if setup.get("u") == "zero_error":
        u["x_r"] = u["x"].copy()
    elif "u" in setup:
        u.update(setup["u"])
    ctx = num_ctx(block, t=setup.get("t", 0.7), x=setup.get("x"), u=u)
    if setup.get("grow"):
        _grow(block, ctx)
    worst = 0.0
    for name, fn in _functions(block).items():
        a = np.asarray(fn(ctx), dtype=float)
        b = casadi_eval(block, fn, ctx, symbolic_params=symbolic_params)
        assert a.size == b.size, name
        err = same(a, b) / (1.0 + np.abs(a).max())
        assert err < 1e-13, (name, err)
        worst = max(worst, err)
    print(f"{key}: worst relative numpy/CasADi difference {worst:.1e}")

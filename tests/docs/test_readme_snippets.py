"""The code blocks of the README and the guide run as printed, each checked against an independent answer.

Each test takes the code block after a heading of README.md or a guide page and runs it, adding only what the README
leaves to the reader (a diagram it names, a stimulus), then compares with a closed form or python-control.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import control as ct
import matplotlib
import numpy as np

matplotlib.use("Agg")

import blocks  # noqa: E402
from blocks import library as L  # noqa: E402

ROOT = Path(__file__).parents[2]
README = ROOT / "README.md"
GUIDE = ROOT / "docs" / "guide"


def _block(after: str, n: int = 0, page: Path = README) -> str:
    """The ``n``-th python code block of ``page`` after the first line containing ``after``."""
    text = page.read_text()
    return re.findall(r"```python\n(.*?)```", text[text.index(after):], re.S)[n]


def _run(code: str, **given) -> dict:
    ns = {"np": np, "ct": ct, "blocks": blocks, "L": L, **given}
    exec(compile(code, "README.md", "exec"), ns)
    return ns


def test_writing_a_block_leak_is_a_first_order_lag():
    Leak = _run(_block("Writing a block:"))["Leak"]
    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="c")); b.add(Leak(a=2.0, name="leak"))
    b.connect("c.y", "leak.u")
    res = blocks.simulate(b.build(), 3.0, solver="rk45", rtol=1e-10, atol=1e-12)
    assert abs(res["leak.y"][-1] - (1 - math.exp(-6.0)) / 2) < 1e-9  # x' = -2 x + 1, x(0) = 0


def test_a_discrete_block_in_its_own_code_is_forward_euler():
    DiscreteIntegrator = _run(_block("A discrete block in its own code:", page=GUIDE / "sampled-data.md"))["DiscreteIntegrator"]
    b = blocks.DiagramBuilder()
    b.add(L.Constant(2.0, name="c")); b.add(DiscreteIntegrator(0.1, name="di"))
    b.connect("c.y", "di.u")
    res = blocks.simulate(b.build(), 1.05, solver="rk4", dt=0.05)
    # y_k = x_k = 0.1 * 2 * k, held between the hits t_k = 0.1 k
    expected = 0.2 * np.floor(res.t / 0.1 + 1e-9)
    np.testing.assert_allclose(res["di.y"], expected, rtol=0, atol=1e-12)


def test_linearization_snippet_matches_python_control():
    ns = _run(_block("# Linearization and operating points", page=GUIDE / "linearization.md"))
    P, C = ns["P"], ns["C"]
    w = np.logspace(-2, 2, 7)
    closed = ct.feedback(C * P, 1)
    np.testing.assert_allclose(ct.frequency_response(ns["T"], w).complex.ravel(),
                               ct.frequency_response(closed, w).complex.ravel(), rtol=1e-9)
    np.testing.assert_allclose(ct.frequency_response(ns["Lc"], w).complex.ravel(),
                               ct.frequency_response(C * P, w).complex.ravel(), rtol=1e-9)
    assert abs(ns["pm"] - ct.stability_margins(C * P)[1]) < 1e-6
    np.testing.assert_allclose(ns["resp"].complex.ravel()[:3],
                               ct.frequency_response(closed, np.logspace(-2, 2, 200)[:3]).complex.ravel(),
                               rtol=1e-9)


def test_trim_snippet_holds_the_arm_with_its_gravity_torques():
    from bfnn_blocks import TwoLinkArm, arm_model
    b = blocks.DiagramBuilder()
    b.add(TwoLinkArm(input="joint", name="arm"))
    b.export_input("arm.tau_q", name="tau")
    ns = _run(_block("`.states`, `.inputs`, `.outputs`, `.derivatives` and `.residual`", page=GUIDE / "linearization.md"), arm_diagram=b.build())
    p, q = arm_model.TABLE_I, np.array([0.7, -1.1])
    g, m1, m2, l1, l2 = p["g"], p["m1"], p["m2"], p["l1"], p["l2"]
    G2 = m2 * g * l2 / 2 * math.cos(q[0] + q[1])  # uniform links, centre of mass at l/2
    G1 = (m1 * l1 / 2 + m2 * l1) * g * math.cos(q[0]) + G2
    np.testing.assert_allclose(ns["op"].inputs["tau"], [G1, G2], rtol=1e-12, atol=1e-10)
    assert ns["sys"].nstates == 4
    assert np.max(np.abs(ns["res"]["arm.q"] - q)) < 1e-8  # "stays there"


def test_pid_with_dead_time_snippet_is_four_blocks_four_wires_and_settles():
    ns = _run(_block("four blocks and four wires:", page=GUIDE / "library.md"))
    d = ns["d"]
    from blocks.shapes import ShapeCast
    assert len([c for c in d.children.values() if not isinstance(c, ShapeCast)]) == 4
    res = blocks.simulate(d, 40.0, solver="rk4", dt=1e-3, record=["lag.y", "pid.u"], fused=True)  # dead: 1 ms refresh
    before = res.t < 1.0 - 1e-9
    assert np.all(res["lag.y"][before] == 0.0)        # nothing reaches the lag before the dead time
    assert abs(res["lag.y"][-1] - 1.0) < 1e-3        # integral action: no steady-state error
    assert res["pid.u"].max() <= 1.5 + 1e-12 and res["pid.u"].min() >= -0.5 - 1e-12  # output limits


def _estimation_models():
    import importlib.util
    spec = importlib.util.spec_from_file_location("estimation_example", ROOT / "examples" / "estimation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_estimation_example_recovers_m_k_c_within_three_standard_errors():
    mod = _estimation_models()
    msd = mod.msd()
    t = np.linspace(0.0, 10.0, 201)
    y = blocks.simulate(msd, 10.0, dt=0.01, record=["msd.y"])["msd.y"][::5]
    y = y + 0.01 * np.random.default_rng(1).standard_normal(t.size)
    ns = _run(_block("## Estimating parameters", page=GUIDE / "estimation.md"), msd=msd, t=t, y=y)
    est = ns["est"]
    for name, truth in {"msd.m": 1.0, "msd.k": 4.0, "msd.c": 0.5}.items():
        assert abs(est.values[name] - truth) <= 3 * est.std_errors[name]
    np.testing.assert_allclose(ns["again"]["msd.y"][::5], ns["fitted"]["msd.y"][::5], atol=1e-14)


def test_the_tuning_example_meets_five_percent_overshoot_by_python_control():
    loop = _estimation_models().pid_loop()
    des = _run(_block("## Tuning a controller", page=GUIDE / "estimation.md"), loop=loop)["des"]
    P, I, D = (float(np.ravel(des.params[k])[0]) for k in ("pid.P", "pid.I", "pid.D"))
    C = ct.tf([P + 20 * D, 20 * P + I, 20 * I], [1.0, 20.0, 0.0])
    assert ct.step_info(ct.feedback(C * ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), 1))["Overshoot"] <= 5.0

"""The generated evaluator of a large diagram: a small frame at any size, and the chain's closed form.

A chain ``Constant(1) -> (Integrator -> Gain(0.5)) x n`` has ``x_k(t) = 0.5^k t^(k+1) / (k+1)!``
(stage ``k`` from 0), which RK4 integrates exactly up to degree 4. The evaluator's names are globals of
its generated function, not closure cells: CPython copies every free variable into the frame at each
call, and a frame of thousands of them (hundreds of blocks) crossed the interpreter's frame-stack
chunks, so that, from some call depths, every block call mapped and unmapped a new chunk.
"""

import math

import numpy as np

import blocks
from blocks import library as L
from blocks.sim.evaluator import Evaluator

N_STAGES = 300  # 600 blocks: about 2,400 names in the generated code


def _chain(n):
    b = blocks.DiagramBuilder()
    b.add(L.Constant(1.0, name="src"))
    prev = "src.y"
    for i in range(n):
        b.add(L.Integrator(x0=0.0, name=f"i{i}"))
        b.add(L.Gain(0.5, name=f"g{i}"))
        b.connect(prev, f"i{i}.u")
        b.connect(f"i{i}.y", f"g{i}.u")
        prev = f"g{i}.y"
    return b.build()


def _deep(depth, fn):
    return fn() if depth == 0 else _deep(depth - 1, fn)


def test_frame_of_generated_evaluation_does_not_grow_with_the_diagram():
    d = _chain(N_STAGES)
    ev = Evaluator(d, d.create_context())
    for fn in (ev.eval_all, ev.eval_deriv):
        code = fn.__code__
        assert code.co_freevars == () and code.co_cellvars == ()
        assert code.co_nlocals <= 4 and code.co_stacksize <= 8
        assert len(fn.__globals__) > 3 * N_STAGES  # the names live there instead


def test_chain_matches_closed_form_from_any_call_depth():
    d = _chain(N_STAGES)
    rec = [f"i{k}.y" for k in range(4)] + [f"g{N_STAGES - 1}.y"]
    t_final = 0.02
    runs = [_deep(depth, lambda: blocks.simulate(d, t_final, solver="rk4", dt=1e-3, record=rec))
            for depth in (0, 37)]
    for res in runs:
        t = res.t
        for k in range(4):  # degree k + 1 <= 4: RK4 is exact up to rounding
            exact = 0.5 ** k * t ** (k + 1) / math.factorial(k + 1)
            np.testing.assert_allclose(res[f"i{k}.y"], exact, rtol=1e-12, atol=1e-300)
    np.testing.assert_array_equal(runs[0][rec[-1]], runs[1][rec[-1]])

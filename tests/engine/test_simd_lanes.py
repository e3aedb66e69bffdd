"""The SIMD rewrite of CasADi's generated step (blocks.compiled.simd_lanes) reads a closed list of
statement forms; this fails when CasADi stops writing a step in those forms (the batch kernel would
silently fall back to scalar code), and checks every form is met and rewritten as before."""

import casadi as ca
import numpy as np

import blocks
from blocks.compiled import simd_lanes as S
from blocks.compiled.compile import generate_c
from blocks.compiled.kernel import flat_step
from blocks.symbolic.fusion import fuse

TARGET = (4, "_ZGVdN4v_", "-mavx2")


def every_form():
    """One SX function with each kind of operation the fused steps use."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    y = ca.vertcat(ca.sin(x[0]) + ca.cos(x[1]) * ca.exp(x[2]) - ca.log(1 + x[0] ** 2),
                   x[1] ** 2 + 2.5 * p[0] / (x[2] - 3.0),
                   ca.if_else(x[0] > p[1], x[1], 0.0) + ca.fmax(x[0], x[1]) - ca.fmin(x[1], p[0]),
                   ca.fabs(x[2]) + ca.logic_not(x[0]) + (x[0] <= x[1]) + (x[0] == p[0]) + ca.tanh(x[2]),
                   1.25)
    return ca.Function("step", [x, p], [y])


def test_casadi_writes_a_step_in_the_forms_the_rewrite_reads_and_each_form_occurs():
    src = generate_c(every_form())
    forms = S.statement_forms(src)
    assert forms is not None, "a statement of CasADi's C has a form the SIMD rewrite does not know"
    assert set(forms) == set(S.FORMS), sorted(set(S.FORMS) - set(forms))
    lanes = S.lane_source(src, TARGET)
    assert lanes is not None and "_ZGVdN4v_sin((__m256d)" in lanes and "for (l=0; l<BFNN_W; ++l)" in lanes


def test_a_statement_of_no_known_form_keeps_the_scalar_kernel():
    src = generate_c(every_form())
    assert S.lane_source(src.replace("=arg[0]? arg[0][0] : 0;", "=casadi_read(arg, 0);", 1), TARGET) is None
    assert S.lane_source(src.replace("static int casadi_f0(", "static int casadi_f1(") + src, TARGET) is None


def test_a_real_fused_step_is_rewritten_whole():
    b = blocks.DiagramBuilder()
    lib = blocks.library
    b.add(lib.Integrator(x0=[1.0, 0.0], name="i"))
    b.add(lib.Gain(np.array([[0.0, 1.0], [-4.0, -0.3]]), name="k"))
    b.add(lib.Sine(amplitude=1.0, frequency=1.3, name="s"))
    b.add(lib.Sum("++", shape=(2,), name="sum"))
    b.connect("i.y", "k.u"); b.connect("k.y", "sum.u0"); b.connect("s.y", "sum.u1"); b.connect("sum.y", "i.u")
    fn, _ = flat_step(fuse(b.build()), "rk4", [0, 1])
    src = generate_c(fn)
    assert S.statement_forms(src) is not None and S.lane_source(src, TARGET) is not None

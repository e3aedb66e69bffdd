"""The compiled kernel's C interface comes from one table: prototype, ctypes signature and call checks."""

import ctypes

import numpy as np
import pytest

import blocks
from blocks import errors as E
from blocks import library as L
from blocks.compiled import abi
from blocks.compiled.batch_driver import DRIVER, LANE_DRIVER
from blocks.compiled.kernel import batch_kernel


def test_both_drivers_are_written_against_the_table_prototype():
    proto = abi.BATCH.prototype()
    assert proto in DRIVER and proto in LANE_DRIVER
    assert proto.count(",") == len(abi.BATCH.args) - 1
    assert "const int* term" in proto and "long long* first_bad" in proto and "double* XS" in proto


def test_the_loaded_function_has_the_table_signature_and_calls_are_checked():
    b = blocks.DiagramBuilder()
    b.add(L.Integrator(x0=1.0, name="i"))
    b.add(L.Gain(-1.0, name="k"))
    b.connect("i.y", "k.u")
    b.connect("k.y", "i.u")
    kernel = batch_kernel(b.build(), "rk4", simd=False)
    assert kernel.fn.argtypes == [ctypes.c_longlong] * 9 + [ctypes.c_void_p] * 15
    with pytest.raises(E.BlocksError, match="missing arguments \\['P', 'S', 'X0'.*; unknown arguments \\['dt'\\]"):
        abi.call(kernel.fn, abi.BATCH, r0=0, r1=1, dt=0.1)
    good = dict(r0=0, r1=1, n_cols=2, nx=1, nz=0, np_=kernel.constants.size1_out(0), nup=0, nrow=kernel.n_rows,
                ng=0, times=np.array([0.0, 0.1]), hs=np.array([0.1, 0.0]), flags=np.zeros(1),
                term=np.zeros(1, dtype=np.intc), X0=np.ones(1), Z0=np.zeros(0),
                P=np.array(kernel.constants([], [1.0, -1.0]), dtype=float).reshape(1, -1),
                S=np.empty((2, kernel.n_rows)), XS=None, ZS=None, x_last=np.empty(1), z_last=np.empty(0),
                x_bad=np.empty(1), n_done=np.zeros(1, dtype=np.int64), first_bad=np.zeros(1, dtype=np.int64))
    abi.call(kernel.fn, abi.BATCH, **good)
    h = 0.1   # one RK4 step of dx/dt = -x from x = 1
    assert good["x_last"][0] == pytest.approx(1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24, rel=1e-15)
    assert good["n_done"][0] == 2 and good["first_bad"][0] == -1
    with pytest.raises(E.BlocksError, match="'term' must be a C-contiguous int32 array"):
        abi.call(kernel.fn, abi.BATCH, **{**good, "term": np.zeros(1)})
    with pytest.raises(E.BlocksError, match="'S' must be a C-contiguous float64 array"):
        abi.call(kernel.fn, abi.BATCH, **{**good, "S": np.empty((kernel.n_rows, 2)).T})
    with pytest.raises(E.BlocksError, match="'x_last' needs a buffer"):
        abi.call(kernel.fn, abi.BATCH, **{**good, "x_last": None})

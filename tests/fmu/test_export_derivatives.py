"""Directional and adjoint derivatives of exported FMUs, exactly from the CasADi model.

The arm FMU (outputs ``ddq[0]`` and ``power`` with direct feedthrough from the torques) exported as
FMI 2 and FMI 3, co-simulation and model exchange: at an operating point away from the start values,
``fmi2GetDirectionalDerivative`` / ``fmi3GetDirectionalDerivative`` / ``fmi3GetAdjointDerivative``
give the Jacobian of (derivatives, outputs) with respect to (states, inputs)

* equal to CasADi's Jacobian of the model's own ``f`` and ``g`` to 1e-12, and
* equal to central differences of the same FMU's derivatives and outputs to 1e-6 relative
  (ME: states and inputs; CS: outputs with respect to the inputs, the feedthrough).

The FMUs still pass FMPy's ``validate_fmu`` and ``fmutool -check`` with the capability flags set, and a
derivative of something that is not a derivative or output, or with respect to a parameter, is refused.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import fmu

sys.path.insert(0, str(Path(__file__).parent))
import _models as M  # noqa: E402

X = np.array([0.7, -0.4, 0.3, -0.2])   # operating point: states
U = np.array([1.5, -0.6])              # and torques
T = 0.25
KEYS = [("cs", 2), ("cs", 3), ("me", 2), ("me", 3)]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("derivatives")
    out = {}
    for kind, version in KEYS:
        path = fmu.export_fmu(M.arm_model(), root / f"arm_{kind}{version}.fmu", kind=kind, fmi_version=version)
        unzip = root / f"unzip_{kind}{version}"
        with zipfile.ZipFile(path) as zf:
            zf.extractall(unzip)
        out[(kind, version)] = (str(path), str(unzip))
    return out


class Point:
    """An instance at (T, X, U): CS after initialization with those start values, ME in continuous-time
    mode with the states set; ``values(x, u)`` gives (xdot, y) of the same FMU at another point
    (ME only; for CS only u can change)."""

    def __init__(self, path, unzip, kind, version):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave
        md = read_model_description(path)
        self.kind, self.version = kind, version
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.x_vr = [self.vr[n] for n in M.STATE_NAMES]
        self.dx_vr = [self.vr[f"der({n})"] for n in M.STATE_NAMES]
        self.u_vr = [self.vr[n] for n in M.INPUT_NAMES]
        self.y_vr = [self.vr[n] for n in M.OUTPUT_NAMES]
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        cls = {("cs", 2): FMU2Slave, ("cs", 3): FMU3Slave, ("me", 2): FMU2Model, ("me", 3): FMU3Model}[(kind, version)]
        self.f = cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident, instanceName="d")
        f = self.f
        self.log = M.instantiate(f)
        set_real = f.setReal if version == 2 else f.setFloat64
        self.set, self.get = set_real, (f.getReal if version == 2 else f.getFloat64)
        if version == 2:
            f.setupExperiment(startTime=T)
            f.enterInitializationMode()
        else:
            f.enterInitializationMode(startTime=T)
        set_real(self.x_vr + self.u_vr, list(X) + list(U))
        f.exitInitializationMode()
        if kind == "me":
            if version == 2:
                f.enterContinuousTimeMode()
            else:
                f.enterContinuousTimeMode()

    def jacobian(self, unknowns, knowns, adjoint=False):
        """Column by column (forward) or row by row (adjoint) with unit seeds."""
        n, m = len(unknowns), len(knowns)
        jac = np.zeros((n, m))
        if adjoint:
            for i in range(n):
                jac[i, :] = self.f.getAdjointDerivative(unknowns, knowns, list(np.eye(n)[i]), m)
            return jac
        for j in range(m):
            seed = list(np.eye(m)[j])
            if self.version == 2:
                jac[:, j] = self.f.getDirectionalDerivative(unknowns, knowns, seed)
            else:
                jac[:, j] = self.f.getDirectionalDerivative(unknowns, knowns, seed, n)
        return jac

    def values(self, x, u):
        if self.kind == "me":
            if self.version == 2:
                self.f.setContinuousStates(x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(x))
            else:
                self.f.setContinuousStates(x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(x))
        self.set(self.u_vr, list(u))
        return np.array(self.get(self.dx_vr + self.y_vr))

    def close(self):
        self.f.freeInstance()


def _casadi_jacobian():
    m = M.arm_model()
    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("p", 6)
    out = ca.vertcat(m.f(t, x, u, p), m.g(t, x, u, p))
    jac = ca.Function("j", [t, x, u, p], [ca.jacobian(out, ca.vertcat(x, u))])
    return np.array(jac(T, X, U, M.P0))


@pytest.mark.parametrize("kind, version", KEYS)
def test_directional_derivatives_equal_casadis_jacobian(fmus, kind, version):
    pt = Point(*fmus[(kind, version)], kind, version)
    truth = _casadi_jacobian()
    unknowns, knowns = pt.dx_vr + pt.y_vr, pt.x_vr + pt.u_vr
    jac = pt.jacobian(unknowns, knowns)
    assert np.max(np.abs(truth[4:, 4:])) > 0.1  # the feedthrough of ddq[0] and power is there
    np.testing.assert_allclose(jac, truth, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(truth))))
    # a subset in another order, and a seed that is not a unit vector
    sub = pt.jacobian([pt.y_vr[3], pt.dx_vr[2]], [pt.u_vr[1], pt.x_vr[1]])
    np.testing.assert_allclose(sub, truth[np.ix_([7, 2], [5, 1])], rtol=0, atol=1e-12 * np.max(np.abs(truth)))
    seed = np.array([0.3, -1.0, 2.0, 0.5, -0.7, 1.1])
    got = pt.f.getDirectionalDerivative(unknowns, knowns, list(seed)) if version == 2 else \
        pt.f.getDirectionalDerivative(unknowns, knowns, list(seed), len(unknowns))
    np.testing.assert_allclose(got, truth @ seed, rtol=0, atol=1e-12 * np.max(np.abs(truth @ seed)))
    if version == 3:
        adj = pt.jacobian(unknowns, knowns, adjoint=True)
        np.testing.assert_allclose(adj, truth, rtol=0, atol=1e-12 * np.max(np.abs(truth)))
    pt.close()


@pytest.mark.parametrize("kind, version", KEYS)
def test_directional_derivatives_equal_central_differences_of_the_fmu(fmus, kind, version):
    pt = Point(*fmus[(kind, version)], kind, version)
    unknowns = pt.dx_vr + pt.y_vr
    cols = range(6) if kind == "me" else range(4, 6)  # CS: only the inputs can be moved after initialization
    knowns = [(pt.x_vr + pt.u_vr)[j] for j in cols]
    jac = pt.jacobian(unknowns, knowns)
    point = np.concatenate([X, U])
    fd = np.zeros_like(jac)
    for k, j in enumerate(cols):
        h = 1e-6 * max(1.0, abs(point[j]))
        plus, minus = point.copy(), point.copy()
        plus[j] += h
        minus[j] -= h
        fd[:, k] = (pt.values(plus[:4], plus[4:]) - pt.values(minus[:4], minus[4:])) / (2 * h)
    rows = slice(None) if kind == "me" else slice(4, None)  # CS derivatives of outputs; der() are locals
    scale = np.maximum(1.0, np.abs(jac[rows]))
    assert np.max(np.abs(jac[rows] - fd[rows]) / scale) <= 1e-6
    pt.close()


@pytest.mark.parametrize("kind, version", KEYS)
def test_a_derivative_of_a_parameter_or_with_respect_to_one_is_refused(fmus, kind, version):
    from fmpy.fmi1 import FMICallException
    pt = Point(*fmus[(kind, version)], kind, version)
    p_vr = pt.vr["m1"]
    for unknowns, knowns in (([p_vr], [pt.x_vr[0]]), ([pt.y_vr[0]], [p_vr])):
        with pytest.raises(FMICallException):
            if version == 2:
                pt.f.getDirectionalDerivative(unknowns, knowns, [1.0])
            else:
                pt.f.getDirectionalDerivative(unknowns, knowns, [1.0], 1)
        if version == 2:
            pt.f.reset()
        else:
            pt.f.reset()
        pt.close()
        pt = Point(*fmus[(kind, version)], kind, version)
    pt.close()


@pytest.mark.parametrize("kind, version", KEYS)
def test_the_fmus_with_derivatives_pass_the_validators(fmus, kind, version):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    path, _ = fmus[(kind, version)]
    assert validate_fmu(path) == []
    read_model_description(path)
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    iface = root.find("CoSimulation" if kind == "cs" else "ModelExchange")
    flags = ["providesDirectionalDerivative"] if version == 2 else ["providesDirectionalDerivatives",
                                                                    "providesAdjointDerivatives"]
    assert all(iface.get(flag) == "true" for flag in flags), iface.attrib
    proc = subprocess.run([str(Path(sys.executable).parent / "fmutool"), "-input", path, "-check"],
                          capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "No semantic error" in out, out

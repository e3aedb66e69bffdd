"""Diagrams with witness events (the paper's ``Wall``) as FMUs: co-simulation steps over them as the
engine's fixed-step solvers do; model exchange reports them as event indicators."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import blocks
import fmu
from bfnn_blocks.arm import TwoLinkArm
from bfnn_blocks.wall import Wall

import _models as M

TAU = np.array([120.0, 160.0])  # constant Cartesian force [N]: the tip reaches the wall and leaves it again
X_WALL = 0.7713                 # wall position [m], 2 cm beyond the initial tip position
T_END = 1.0
H_COMM = 0.01


def wall_diagram() -> blocks.Diagram:
    """The arm pressing on the wall; input tau_x, outputs the tip position x and the wall force f."""
    b = blocks.DiagramBuilder("arm_wall")
    b.add(TwoLinkArm(name="arm"))
    b.add(Wall(x_w=X_WALL, name="wall"))
    b.connect("arm.x", "wall.x")
    b.connect("wall.f", "arm.f_e")
    b.export_input("arm.tau_x", name="tau_x")
    b.export_output("arm.x", name="x")
    b.export_output("wall.f", name="f")
    return b.build()


def _unzip(path):
    out = path.parent / (path.stem + "_unzip")
    with zipfile.ZipFile(path) as zf:
        zf.extractall(out)
    return path, out


@pytest.mark.parametrize("version", [2, 3])
def test_a_diagram_with_a_witness_event_exports_and_steps_like_the_fixed_step_engine(tmp_path, version):
    d = wall_diagram()
    model = fmu.SymbolicModel.from_diagram(d)
    assert model.events == ("wall.contact",)
    s = M.Slave(*_unzip(fmu.export_fmu(d, tmp_path / "wall.fmu", fmi_version=version, step=1e-3)))
    s.init()
    names = ["x[0]", "x[1]", "f[0]"]
    ys, t = [s.get(names)], 0.0
    for _ in range(round(T_END / H_COMM)):
        s.set(["tau_x[0]", "tau_x[1]"], TAU)
        s.step(t, H_COMM)
        t = round(t + H_COMM, 12)
        ys.append(s.get(names))
    s.close()
    res = blocks.simulate(d, T_END, solver="rk4", dt=1e-3, inputs={"tau_x": TAU}, record=["x", "f"],
                          record_dt=H_COMM)
    native = np.column_stack([res["x"], res["f"][:, :1]])
    assert len(res.events) >= 2  # the tip really hits the wall and leaves it
    err = np.max(np.abs(np.array(ys) - native))
    print(f"FMI {version} CS with the wall vs native RK4: {err:.1e}, max force {native[:, 2].max():.0f} N")
    assert native.shape == np.array(ys).shape and err <= 1e-9 and native[:, 2].max() > 100.0

"""``bfnn export-fmu arm OUT.fmu``: the two-link arm of Table I as a Python-free FMU."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import blocks
from blocks.errors import OutputFileError
from blocks.files import atomic_write, ensure_folder
from blocks.schemes import SCHEMES

from ..arm import TwoLinkArm


def arm_diagram(input: str = "cartesian") -> blocks.Diagram:
    """The arm alone, its force and contact inputs and its outputs exported (the FMU's interface)."""
    b = blocks.DiagramBuilder("two_link_arm")
    b.add(TwoLinkArm(input=input, name="arm"))
    force = "tau_x" if input == "cartesian" else "tau_q"
    b.export_input(f"arm.{force}", name=force)
    b.export_input("arm.f_e", name="f_e")
    for port in ("q", "qdot", "x", "xdot"):
        b.export_output(f"arm.{port}", name=port)
    return b.build()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", choices=("arm",), help="what to export (the two-link arm of Table I)")
    p.add_argument("out", help="output .fmu file")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    p.add_argument("--step", type=float, default=1e-3, help="internal RK4 step [s] (default 1e-3)")
    p.add_argument("--method", choices=tuple(SCHEMES), default="rk4",
                   help="integrator inside doStep (a fixed-step scheme, or dopri5 with error control)")
    p.add_argument("--input", choices=("cartesian", "joint"), default="cartesian",
                   help="drive with the Cartesian force tau_x (default) or joint torques tau_q")


def run(args: argparse.Namespace) -> int:
    """Export the arm to ``args.out`` (written atomically: a complete FMU or none); returns 0."""
    out = Path(args.out)
    if out.is_dir():
        raise OutputFileError(f"cannot write the FMU to '{out}': it is a folder; give a file name such as "
                              f"'{out / 'arm.fmu'}'.", path=str(out))
    ensure_folder(out.parent, "folder of the FMU")  # before the compile: a bad path is reported at once
    from fmu import export_fmu
    with tempfile.TemporaryDirectory(prefix="bfnn-fmu-") as tmp:
        built = export_fmu(arm_diagram(args.input), Path(tmp) / out.name, fmi_version=args.fmi, step=args.step,
                           method=args.method, description="Two-link arm of 'Broad Fuzzy Neural Control Using "
                           "Impedance Learning', Table I")
        atomic_write(out, lambda fh: fh.write(built.read_bytes()))
    print(f"wrote {out} (FMI {args.fmi}.0 co-simulation, internal step {args.step} s, {args.method})")
    return 0

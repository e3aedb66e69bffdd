"""``bfnn export-fmu arm OUT.fmu``: the two-link arm of Table I as a Python-free FMU."""

from __future__ import annotations

import argparse
from pathlib import Path

import blocks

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
    p.add_argument("--method", choices=("rk4", "rk45"), default="rk4", help="integrator inside doStep")
    p.add_argument("--input", choices=("cartesian", "joint"), default="cartesian",
                   help="drive with the Cartesian force tau_x (default) or joint torques tau_q")


def run(args: argparse.Namespace) -> int:
    from fmu import export_fmu
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    path = export_fmu(arm_diagram(args.input), out, fmi_version=args.fmi, step=args.step, method=args.method,
                      description="Two-link arm of 'Broad Fuzzy Neural Control Using Impedance Learning', Table I")
    print(f"wrote {path} (FMI {args.fmi}.0 co-simulation, internal step {args.step} s, {args.method})")
    return 0

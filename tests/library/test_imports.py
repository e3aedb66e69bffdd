"""``from blocks import library`` stays light: python-control, scipy and matplotlib load where they are used."""

import subprocess
import sys


def test_library_import_does_not_load_control_scipy_or_matplotlib():
    code = ("import sys; from blocks import library; "
            "print(sorted(m for m in ('control', 'scipy', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_control_objects_are_still_recognised_after_the_lazy_import():
    import control as ct
    import blocks.library as L
    tf = L.TransferFunction(ct.tf([1.0], [1.0, 1.0]))
    assert tf.to_control().nstates == 1
    assert L.StateSpace(ct.ss(-1.0, 1.0, 1.0, 0.0)).to_control().dt == 0

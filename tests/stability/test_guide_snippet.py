"""The stability guide's example runs as printed and its numbers are those of the loop."""

import re
from pathlib import Path

import numpy as np

import blocks

from ._systems import cubic, lyapunov_P, rho_star

GUIDE = Path(__file__).parents[2] / "docs" / "guide" / "stability.md"


def test_the_guide_example_certifies_rho_star_and_refutes_above_it():
    code = re.findall(r"```python\n(.*?)```", GUIDE.read_text(), re.S)[0]
    ns: dict = {}
    exec(compile(code, "stability.md", "exec"), ns)
    rs = rho_star(cubic, lyapunov_P(cubic))
    assert 0.999 * rs <= ns["roa"].rho <= rs
    assert ns["verdict"].verdict == "counterexample"
    np.testing.assert_allclose(ns["vdot"], [2 * 1.0 * (-1.0 + 2.0), 2 * 0.5 * (-0.5)])
    assert f"{rs:.7f}" in GUIDE.read_text()        # the table's rho* is the loop's
    assert isinstance(ns["d"], blocks.Diagram)

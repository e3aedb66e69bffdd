"""The closed loop of paper_diagram against an independent monolithic RK4 loop of the same equations.

The reference is ``monolithic`` in ``benchmarks/paper_scenario.py``: the plant, wall,
trajectory, impedance reference, BLF virtual control, the three growing networks and
the control law written out in one numpy/Python loop without any ``bfnn_blocks`` code.
Agreement to 1e-9 (rounding only) checks every block and their wiring at once,
including the node-growth instants and the weight-offset bookkeeping.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import blocks
from bfnn_blocks import paper_diagram

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "paper_scenario.py"


@pytest.fixture(scope="module")
def reference():
    spec = importlib.util.spec_from_file_location("paper_scenario_reference", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("overrides", [{}, {"x_w": 0.78, "sign": "tanh"}], ids=["paper", "early_contact_tanh"])
def test_engine_equals_monolithic_reference(reference, overrides):
    """1 s: growth in all three networks; the second case also presses on a wall moved to x_w = 0.78."""
    d = paper_diagram(**overrides)
    res = blocks.simulate(d, 1.0, solver="rk4", dt=1e-3, record=reference.RECORD + ["wall.f"])
    eng = reference.engine_trajectory(res, d)
    mono = reference.monolithic(1.0, sign=overrides.get("sign", "sgn"), x_w=overrides.get("x_w", 1.1))
    diff = reference.compare(eng, mono)
    print(f"{overrides or 'paper'}: engine vs monolithic over 1 s: {diff}, nodes {mono['nodes'][-1]}")
    assert diff["nodes_equal"]
    assert diff["x_m"] < 1e-9 and diff["q_rad"] < 1e-9 and diff["qdot_rad_s"] < 1e-9
    assert diff["weights"] < 1e-9
    assert mono["nodes"][-1].max() > 1                  # the growth rule was exercised
    assert np.abs(mono["weights"]["G"]).max() > 1e-3     # and the adaptive laws moved the weights
    if "x_w" in overrides:
        assert res["wall.f"][:, 0].max() > 1.0          # the wall was hit and pushed back
    else:
        assert np.all(res["wall.f"] == 0.0)


def test_reference_detects_a_wrong_parameter(reference):
    """The comparison can fail: a 1 % heavier link in the engine moves the trajectory far beyond 1e-9."""
    d = paper_diagram(m2=10.1)
    res = blocks.simulate(d, 0.3, solver="rk4", dt=1e-3, record=reference.RECORD)
    diff = reference.compare(reference.engine_trajectory(res, d), reference.monolithic(0.3))
    assert diff["x_m"] > 1e-6


def test_the_hand_written_c_baseline_equals_the_monolithic_reference(reference):
    """``make bench`` measures the fused path against the loop written by hand in C: it must be the same loop."""
    import sys
    sys.path.insert(0, str(_PATH.parent))
    try:
        from hand_c import hand_c
    finally:
        sys.path.remove(str(_PATH.parent))
    mono = reference.monolithic(3.0)
    hand = hand_c(3.0, 1e-3, reference)
    diff = reference.compare({**hand, "weights": mono["weights"]}, mono)
    assert diff["nodes_equal"] and mono["nodes"][-1].tolist() != [1.0, 1.0, 1.0]  # it grew
    assert diff["x_m"] < 1e-12 and diff["q_rad"] < 1e-12 and diff["qdot_rad_s"] < 1e-10

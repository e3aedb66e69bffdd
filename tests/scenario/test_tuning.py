"""The compass search of bfnn_blocks.scenario.tuning on a model of the study's trade-off with a known optimum."""

from __future__ import annotations

import math

import pytest

from bfnn_blocks.scenario import tuning


def test_the_search_finds_the_constrained_optimum_of_a_known_trade_off(monkeypatch):
    """free = 10 / Gamma + 5 s (falls with Gamma, grows with delta); torque = 100 Gamma^0.5 <= 300 binds at
    Gamma = 9 and s = 0: the optimum is free = 10 / 9 mm there. From the paper's point (1, 1)."""
    calls = []

    def fake(points, t_final=20.0, dt=1e-3):
        calls.append(len(points))
        return [{"status": "ok", "free_rms_mm": 10.0 / g + 5.0 * s, "torque_peak_Nm": 100.0 * math.sqrt(g),
                 "contact_force_peaks": 0.0 if s < 2 else 9.0, "contact_rms_xr_mm": 0.0} for g, s in points]

    monkeypatch.setattr(tuning, "evaluate_points", fake)
    res = tuning.tune_adaptation(min_step=(1e-3, 1e-3), max_iter=200)
    assert res["feasible"]
    assert res["gamma"] == pytest.approx(9.0, rel=5e-3) and res["delta_scale"] == 0.0
    assert res["row"]["torque_peak_Nm"] <= 300.0
    assert res["row"]["free_rms_mm"] == pytest.approx(10 / 9, rel=5e-3)
    assert max(calls) <= 4 and res["start_row"]["free_rms_mm"] == pytest.approx(15.0)

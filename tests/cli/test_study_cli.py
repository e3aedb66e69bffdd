"""``bfnn study`` in a subprocess on a 2 x 2 grid: the files it writes, and metrics equal to serial fused runs
of the same points repeated from what the files say."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import blocks
from bfnn_blocks import paper_diagram
from bfnn_blocks.scenario.study import (PAPER_DELTA, STUDY_RECORD, Claims, _force_peaks, read_study_csv,
                                        study_metrics, study_points)
from cli_run import PNG_END, assert_one_line_error, bfnn

T_FINAL = 4.6  # past the first contact (1.9-4.4 s) and back in free space: every metric has a value
COMPARED = ("free_rms_mm", "free_max_mm", "contact_rms_xr_mm", "contact_force_peak_N", "torque_peak_Nm",
            "nodes_total", "nodes_final_C", "contact_force_peaks", "max_abs_z1_x")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    proc = bfnn("study", "--gamma", "1,100", "--delta-scale", "0,1", "--t-final", str(T_FINAL), "--workers", "2",
                "--no-progress", "--out", str(out), cwd=out, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc


def test_writes_table_settings_and_maps(study):
    out, proc = study
    assert sorted(p.name for p in out.iterdir()) == ["study.csv", "study.json", "study.png"]  # no .part left
    assert (out / "study.png").read_bytes().endswith(PNG_END)
    rows = read_study_csv(out / "study.csv")
    assert [(r["gamma"], r["delta_scale"]) for r in rows] == [(1.0, 0.0), (1.0, 1.0), (100.0, 0.0), (100.0, 1.0)]
    assert all(r["status"] == "ok" for r in rows) and "4 ok, 0 failed" in proc.stdout
    paper = rows[1]  # Gamma = 1, scale 1: the deltas of the paper diagram's own defaults
    ctx = blocks.Context.default(paper_diagram())
    assert [paper[f"delta_{k}"] for k in "DCG"] == [float(ctx.parameter_dict()[f"est_{k}.delta"]) for k in "DCG"]
    s = json.loads((out / "study.json").read_text())
    assert (s["solver"], s["dt"], s["t_final"], s["record"]) == ("rk4", 1e-3, T_FINAL, STUDY_RECORD)
    assert s["grid"] == {"gamma": [1.0, 100.0], "delta_scale": [0.0, 1.0]} and s["claims"] == vars(Claims())


def test_metrics_equal_serial_fused_runs(study):
    out, _ = study
    rows = read_study_csv(out / "study.csv")
    s = json.loads((out / "study.json").read_text())
    d = paper_diagram()
    for r in rows:  # each run repeated from the CSV's parameters and the settings' solver alone
        params = {**{f"est_{k}.Gamma": r["gamma"] for k in "DCG"}, **{f"est_{k}.delta": r[f"delta_{k}"] for k in "DCG"}}
        res = blocks.simulate(d, s["t_final"], solver=s["solver"], dt=s["dt"], record=s["record"], fused=True,
                              params=params)
        m = study_metrics(res)
        for key in COMPARED:
            assert math.isfinite(m[key]), (key, r)
            np.testing.assert_allclose(r[key], m[key], rtol=1e-9, atol=0, err_msg=key)
        # the flags follow the thresholds
        assert r["claims_torque"] == (m["torque_peak_Nm"] <= 300.0)
        assert r["claims_all"] == all(r[f"claims_{k}"] for k in ("free", "contact", "oscillations", "torque"))
    # the grid reached the networks: Gamma = 100 with delta = 0 learns (contact error down) at a higher torque
    by = {(r["gamma"], r["delta_scale"]): r for r in rows}
    assert by[100.0, 0.0]["contact_rms_xr_mm"] < 0.5 * by[1.0, 1.0]["contact_rms_xr_mm"]
    assert by[100.0, 0.0]["torque_peak_Nm"] > 2 * by[1.0, 1.0]["torque_peak_Nm"]
    assert by[1.0, 0.0]["free_rms_mm"] != by[1.0, 1.0]["free_rms_mm"]


def test_force_peaks_of_known_signals():
    t = np.arange(0.0, 3.0, 1e-3)
    beyond = (t > 0.5) & (t < 2.5)
    # 5 Hz for 2 s: 10 maxima; a decaying transient (tau = 0.1 s) leaves those above the 1 N prominence
    f = 18 + 10 * np.sin(2 * np.pi * 5 * t)
    assert _force_peaks(t, f, beyond) == 10
    g = 18 + 10 * np.exp(-(t - 0.5) / 0.1) * np.sin(2 * np.pi * 5 * (t - 0.5))
    n_expected = sum(10 * math.exp(-(0.05 + 0.2 * k) / 0.1) * 2 >= 1.0 for k in range(10))  # peak-to-trough ~ 2 A
    assert _force_peaks(t, g, beyond) in (n_expected, n_expected + 1)
    assert math.isnan(_force_peaks(t, f, np.zeros_like(t, dtype=bool)))  # no contact interval: no value


def test_points_and_claims():
    pts = study_points([1.0, 100.0], [0.0, 2.0])
    assert pts[3] == {"est_D.Gamma": 100.0, "est_C.Gamma": 100.0, "est_G.Gamma": 100.0,
                      "est_D.delta": 2 * PAPER_DELTA["D"], "est_C.delta": 3.0, "est_G.delta": 4.0}
    c = Claims()
    good = {"free_rms_mm": 4.0, "contact_rms_xr_mm": 1.0, "contact_force_peaks": 3.0, "torque_peak_Nm": 250.0}
    assert c.hold(good)["all"] and not c.hold({**good, "torque_peak_Nm": math.nan})["all"]
    assert not c.hold({**good, "contact_force_peaks": 6.0})["all"]


@pytest.mark.parametrize("argv, code, words", [
    (("--gamma", "0,1"), 2, ("ParameterError", "gamma", "> 0")),
    (("--delta-scale", "-1"), 2, ("ParameterError", "delta_scale", ">= 0")),
    (("--max-torque", "0"), 2, ("--max-torque", "> 0")),
])
def test_bad_values_are_usage_errors(tmp_path, argv, code, words):
    proc = bfnn("study", *argv, "--out", str(tmp_path / "o"), "--no-progress", cwd=tmp_path)
    assert_one_line_error(proc, code, *words)
    assert not (tmp_path / "o").exists()  # refused before anything is written


def test_out_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    proc = bfnn("study", "--gamma", "1", "--delta-scale", "1", "--out", str(tmp_path / "f"), cwd=tmp_path)
    assert_one_line_error(proc, 1, "OutputFileError", "not a folder")

"""`bfnn check`: report, stability.json, exit codes."""

import argparse
import json

import pytest

from bfnn_blocks.cli import check as check_cli
from bfnn_blocks.stability import report as stability
from bfnn_blocks.stability.model import ARM, check_skew_joint


def _args(tmp_path, *extra):
    p = argparse.ArgumentParser()
    check_cli.add_arguments(p)
    return p.parse_args(["--out", str(tmp_path), "--model", "true", "--t-final", "0.5", "--points", "20",
                         "--Kp", "1000", "1000", *extra])


def test_check_true_model_custom_gains(tmp_path, capsys):
    code = check_cli.run(_args(tmp_path))
    out = capsys.readouterr().out
    assert code == 0
    assert "FAILS paper      skew_cartesian_eq3_as_printed" in out
    assert "HOLDS property   skew_cartesian" in out
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["exit_code"] == 0 and data["summary"]["property_failures"] == 0
    case = data["cases"][0]
    assert case["name"] == "custom" and case["gains"]["Kp"] == [1000.0, 1000.0] and case["gains"]["K1"] == [40.0, 60.0]
    # high gain: the corrected gamma is min(k1i) = 40, the paper's 2 k1i = 80
    assert case["constants"]["corrected"]["gamma"] == pytest.approx(40.0)
    assert case["constants"]["paper"]["gamma"] == pytest.approx(80.0)
    failing = {c["name"] for c in case["checks"] if not c["holds"]}
    assert "bound_28_paper" in failing and "bound_28_corrected" not in failing
    md = (tmp_path / "stability_summary.md").read_text()
    assert "| custom (Kp = 1000) | true | 80 / 40 |" in md and "0 failed properties" in md


def test_exit_code_is_one_when_a_property_fails(tmp_path, monkeypatch, capsys):
    from bfnn_blocks import arm_model

    def flipped(xp, q, qd, p):
        return -arm_model.coriolis_matrix(xp, q, qd, p)
    monkeypatch.setattr(stability, "model_checks", lambda: [check_skew_joint(ARM.derived(coriolis=flipped))])
    assert check_cli.run(_args(tmp_path)) == 1
    assert "1 failed properties" in capsys.readouterr().out


def test_bad_input_gives_a_typed_error(tmp_path, capsys):
    from bfnn_blocks.cli.main import main
    assert main(["check", "--out", str(tmp_path), "--Kp", "-1", "5", "--model", "true"]) == 2
    assert "Kp" in capsys.readouterr().err
    assert check_cli.run(_args(tmp_path, "--t-final", "0")) == 2

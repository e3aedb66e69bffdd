"""`bfnn check`: report, stability.json, exit codes."""

import argparse
import json
import os
import stat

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
    assert case["name"] == "high_gain" and case["gains"]["Kp"] == [1000.0, 1000.0] and case["gains"]["K1"] == [40.0, 60.0]
    # the gains given are those of the high-gain set, so it is named so; the corrected gamma is min(k1i) = 40,
    # the paper's 2 k1i = 80
    assert case["constants"]["corrected"]["gamma"] == pytest.approx(40.0)
    assert case["constants"]["paper"]["gamma"] == pytest.approx(80.0)
    failing = {c["name"] for c in case["checks"] if not c["holds"]}
    assert "bound_28_paper" in failing and "bound_28_corrected" not in failing
    md = (tmp_path / "stability_summary.md").read_text()
    _check_summary(md, tmp_path, data)
    verdict = md.splitlines()[2]
    assert verdict.startswith("**Verdict: no error in the model or in this implementation: all ")
    assert "The proof of the paper does not hold as printed" in verdict
    assert verdict.strip("*") in out  # the console ends with the same verdict
    # the verdict names as many statements as it counts, in each of its two groups
    import re
    groups = re.findall(r"(\d+) of its statements fail \(equations ([^)]*(?:\)[^)]*)*?)\), and (\d+) corrected", verdict)
    listed = groups[0][1].split("; " if ";" in groups[0][1] else ", ") if groups else []
    assert groups and int(groups[0][0]) == len(listed) >= 3
    # the integrated bound (30) is an equality at t0 by construction: its margin is that of t > t0
    b30 = next(c for c in case["checks"] if c["name"] == "bound_30_corrected")
    assert b30["details"]["worst_relative_margin"] != 0.0 and "t > t0" in b30["details"]["margin_units"]
    assert "| decay rate gamma [1/s] | 80 = min(2 k1i" in md and "| 40 = min(k1i" in md
    findings = md.split("## What fails, and why")[1].split("## What is checked")[0]
    # (28) as printed fails at the z2 = 0 states by 1 - 40/80 ... as measured, and the reason is given
    line = next(ln for ln in findings.splitlines() if ln.startswith("- **(28), as printed"))
    assert "random states, z2 = 0: violated by" in line and "the barrier part decays at k1i, not 2 k1i" in line
    # the reason (30) fails with sgn(z2) was printed only on the console: it is in the report now
    line = next(ln for ln in findings.splitlines() if ln.startswith("- **(30), as printed"))
    assert "chatters across z2 = 0" in line
    mask = os.umask(0)
    os.umask(mask)
    assert {f.name: stat.S_IMODE(f.stat().st_mode) for f in tmp_path.iterdir()} == dict.fromkeys(
        ["stability.json", "stability_summary.md", "stability_high_gain_true.png"], 0o666 & ~mask)


def _check_summary(md, folder, data):
    """No internal identifier outside its legend; every figure referred to exists and is a whole PNG."""
    import re
    body, legend = md.split("## Identifiers in stability.json")
    names = {c["name"] for case in data["cases"] for c in case["checks"]} | {c["name"] for c in data["model"]}
    assert names and all(f"`{n}`" in legend for n in names)
    assert not [n for n in names if re.search(rf"\b{n}\b", body)]
    figures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", md)
    assert len(figures) == len(data["cases"])
    for name in figures:
        png = (folder / name).read_bytes()
        assert png.startswith(b"\x89PNG") and png.endswith(b"IEND\xaeB`\x82")


def test_exit_code_is_one_when_a_property_fails(tmp_path, monkeypatch, capsys):
    from bfnn_blocks import arm_model

    def flipped(xp, q, qd, p):
        return -arm_model.coriolis_matrix(xp, q, qd, p)
    monkeypatch.setattr(stability, "model_checks", lambda: [check_skew_joint(ARM.derived(coriolis=flipped))])
    assert check_cli.run(_args(tmp_path)) == 1
    assert "1 failed properties" in capsys.readouterr().out
    verdict = (tmp_path / "stability_summary.md").read_text().splitlines()[2]
    assert verdict.startswith("**Verdict: ERROR. 1 of the ") and "Ddot - 2C is skew-symmetric in joint space" in verdict


def test_bad_input_gives_a_typed_error(tmp_path, capsys):
    from bfnn_blocks.cli.main import main
    assert main(["check", "--out", str(tmp_path), "--Kp", "-1", "5", "--model", "true"]) == 2
    assert "Kp" in capsys.readouterr().err
    assert check_cli.run(_args(tmp_path, "--t-final", "0")) == 2

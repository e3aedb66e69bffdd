"""FMU export reads CC as the compiled simulation paths do: a launcher plus a compiler works."""

import stat

import fmu


def test_cc_with_a_launcher_builds_the_fmu(tmp_path, monkeypatch, arm_model):
    log = tmp_path / "launcher.log"
    script = tmp_path / "launch"
    script.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec "$@"\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CC", f"{script} cc")
    out = fmu.export_fmu(arm_model, tmp_path / "arm.fmu")
    assert (tmp_path / "arm.fmu").exists() and out is not None
    assert log.read_text().startswith("cc ") and "-shared" in log.read_text()

"""Every bad FMU (and bad use of one) gets its typed error, naming the file and the fix.

The broken files are made from a working test FMU with zipfile: one defect each.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

import blocks
from blocks.errors import DeclarationError
from fmu import FMUError

from _import_models import fmus  # noqa: F401  (session fixture)
from fmu.importer.errors import (FMUCallError, FMUImportError, FMUStateError, InvalidModelDescriptionError,
                               MissingModelDescriptionError, NoBinaryError, NotAnFMUError,
                               UnknownVariableError, UnsupportedFMIVersionError, UnsupportedFMUError)
from fmu import FMUBlock


def _rewrite(src: str, dst: Path, *, drop=(), replace=None, add=None) -> str:
    """Copy FMU ``src`` to ``dst`` without the members ``drop``, with ``replace``d/``add``ed members."""
    replace, add = dict(replace or {}), dict(add or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(d) for d in drop):
                continue
            data = replace.pop(item.filename, None)
            zout.writestr(item.filename, data if data is not None else zin.read(item.filename))
        for name, data in {**replace, **add}.items():
            zout.writestr(name, data)
    return str(dst)


def _xml(src: str) -> str:
    with zipfile.ZipFile(src) as zf:
        return zf.read("modelDescription.xml").decode()


def test_missing_file_and_not_a_zip(tmp_path):
    with pytest.raises(NotAnFMUError, match="does not exist"):
        FMUBlock(tmp_path / "nothere.fmu")
    bad = tmp_path / "text.fmu"
    bad.write_text("this is not a zip archive")
    with pytest.raises(NotAnFMUError) as info:
        FMUBlock(bad)
    assert str(bad) in str(info.value) and "zip archive" in str(info.value)
    assert isinstance(info.value, FMUError) and info.value.path == str(bad)


def test_no_model_description(fmus, tmp_path):
    p = _rewrite(fmus["bb"], tmp_path / "nomd.fmu", drop=["modelDescription.xml"])
    with pytest.raises(MissingModelDescriptionError, match="no modelDescription.xml"):
        FMUBlock(p)
    # zipped together with its folder: the message says so
    nested = tmp_path / "nested.fmu"
    with zipfile.ZipFile(fmus["bb"]) as zin, zipfile.ZipFile(nested, "w") as zout:
        for item in zin.infolist():
            zout.writestr("bb/" + item.filename, zin.read(item.filename))
    with pytest.raises(MissingModelDescriptionError, match="sub-folder"):
        FMUBlock(nested)


def test_invalid_xml(fmus, tmp_path):
    xml = _xml(fmus["bb"])
    p = _rewrite(fmus["bb"], tmp_path / "broken.fmu", replace={"modelDescription.xml": xml[: len(xml) // 2]})
    with pytest.raises(InvalidModelDescriptionError, match="not well-formed XML") as info:
        FMUBlock(p)
    assert p in str(info.value) and info.value.problems
    # well-formed but against the FMI schema (an unknown causality)
    p2 = _rewrite(fmus["bb"], tmp_path / "schema.fmu",
                  replace={"modelDescription.xml": xml.replace('causality="output"', 'causality="outlet"', 1)})
    with pytest.raises(InvalidModelDescriptionError, match="FMI schema") as info:
        FMUBlock(p2)
    assert "validate=False" in str(info.value)


def test_unsupported_fmi_version(fmus, tmp_path):
    xml = _xml(fmus["bb"]).replace('fmiVersion="2.0"', 'fmiVersion="1.0"')
    p = _rewrite(fmus["bb"], tmp_path / "fmi1.fmu", replace={"modelDescription.xml": xml})
    with pytest.raises(UnsupportedFMIVersionError, match="FMI 1.0") as info:
        FMUBlock(p)
    assert info.value.version == "1.0" and "2.0 and 3.0" in str(info.value)


def test_no_binary_for_this_platform(fmus, tmp_path):
    p = _rewrite(fmus["bb"], tmp_path / "winonly.fmu", drop=["binaries/"], add={"binaries/win64/bb.dll": b"MZ"})
    with pytest.raises(NoBinaryError) as info:
        FMUBlock(p)
    err = info.value
    assert err.platform == "linux64" and err.platforms == ["win64"] and err.has_sources
    assert "binaries/linux64/bb.so" in str(err) and "win64" in str(err)
    assert "fmpy compile" in str(err) and "build_platform_binary" in str(err)
    p2 = _rewrite(fmus["bb"], tmp_path / "nosrc.fmu", drop=["binaries/", "sources/"])
    with pytest.raises(NoBinaryError, match="no sources") as info:
        FMUBlock(p2)
    assert info.value.platforms == [] and not info.value.has_sources


def test_unloadable_library(fmus, tmp_path):
    p = _rewrite(fmus["bb"], tmp_path / "junk.fmu", replace={"binaries/linux64/bb.so": b"not an ELF file"})
    ball = FMUBlock(p, name="ball")
    with pytest.raises(FMUCallError, match="cannot be loaded") as info:
        ball.initial_state({})
    assert p in str(info.value)


def test_unknown_variable_names_suggest_close_matches(fmus):
    with pytest.raises(UnknownVariableError, match="Did you mean 'e'") as info:
        FMUBlock(fmus["bb"], parameters=["ee"])
    assert info.value.name == "ee" and fmus["bb"] in str(info.value)
    with pytest.raises(UnknownVariableError, match="Did you mean 'h'"):
        FMUBlock(fmus["bb"], outputs=["hh"])
    with pytest.raises(UnknownVariableError, match="causality 'output'"):
        FMUBlock(fmus["bb"], start_values={"h": 2.0})  # exists, but calculated: not settable
    with pytest.raises(UnknownVariableError, match="tau"):
        FMUBlock(fmus["arm2"], start_values={"tau[2]": 1.0})


def test_fmu_call_error_carries_status_and_log(fmus):
    """g <= 0 makes the FMU fail fmi2ExitInitializationMode; its log line reaches the error."""
    ball = FMUBlock(fmus["bb"], name="ball")
    b = blocks.DiagramBuilder(name="d")
    b.add(ball)
    d = b.build()
    with pytest.raises(FMUCallError) as info:
        blocks.simulate(d, 1.0, solver="rk45", params={"ball.g": -1.0})
    err = info.value
    assert err.function == "fmi2ExitInitializationMode" and err.status == 3
    assert any("parameter g must be > 0" in line for line in err.log)
    assert "parameter g must be > 0" in str(err) and fmus["bb"] in str(err) and err.block == "ball"
    # the instance is still usable with valid parameters
    res = blocks.simulate(d, 0.4, solver="dop853", rtol=1e-10, atol=1e-12, record=["ball.h"])
    assert abs(res["ball.h"][-1] - (1 - 0.5 * 9.81 * 0.4**2)) < 1e-9


def test_wrong_kind_step_and_keywords(fmus):
    with pytest.raises(UnsupportedFMUError, match="no co-simulation interface"):
        FMUBlock(fmus["bb"], kind="cs")
    with pytest.raises(FMUImportError, match="step applies to co-simulation"):
        FMUBlock(fmus["bb"], step=0.01)
    with pytest.raises(DeclarationError, match="Did you mean 'step'"):
        FMUBlock(fmus["pylag"], stepp=0.1)
    with pytest.raises(FMUImportError, match="DefaultExperiment"):
        FMUBlock(fmus["pylag"])  # pythonfmu writes no DefaultExperiment: the step must be given
    with pytest.raises(FMUImportError, match="> 0"):
        FMUBlock(fmus["pylag"], step=-1.0)


def test_state_errors(fmus):
    lag = FMUBlock(fmus["pylag"], name="lag", step=0.1)
    lag.initial_discrete_state({})
    with pytest.raises(UnsupportedFMUError, match="canGetAndSetFMUstate"):
        lag.get_state()
    arm = FMUBlock(fmus["arm2"], name="arm")
    arm.initial_discrete_state({})
    with pytest.raises(FMUStateError, match="not a state"):
        arm.set_state(b"garbage")
    arm3 = FMUBlock(fmus["arm3"], name="arm3")
    arm3.initial_discrete_state({})
    with pytest.raises(FMUStateError, match="another FMU"):
        arm.set_state(arm3.get_state())
    assert np.isfinite(arm.initial_discrete_state({})).all()

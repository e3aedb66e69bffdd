"""Session fixtures for the FMU tests: each exported FMU is compiled once per session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import _models  # noqa: E402


@pytest.fixture(scope="session")
def arm_model():
    """The two-link arm test model (fmu.SymbolicModel)."""
    return _models.arm_model()


@pytest.fixture(scope="session")
def exported_fmus(tmp_path_factory, arm_model):
    """FMUs of the arm: {"fmi2": .., "fmi3": .. (RK4, step 1e-3), "fmi2_dopri5": ..} -> (fmu path, unzip dir)."""
    import zipfile

    import fmu

    root = tmp_path_factory.mktemp("exported")
    out = {}
    for key, kwargs in (("fmi2", dict(fmi_version=2)), ("fmi3", dict(fmi_version=3)),
                        ("fmi2_dopri5", dict(fmi_version=2, method="dopri5", step=0.05, rtol=1e-10, atol=1e-12))):
        path = fmu.export_fmu(arm_model, root / f"arm_{key}.fmu", default_experiment=(0.0, 2.0, 0.01), **kwargs)
        unzip = root / f"unzip_{key}"
        with zipfile.ZipFile(path) as zf:
            zf.extractall(unzip)
        out[key] = (path, unzip)
    return out

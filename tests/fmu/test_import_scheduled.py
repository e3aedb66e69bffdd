"""fmu.ScheduledFMUBlock refuses what is not an FMI 3 Scheduled Execution FMU, naming the way to import it.

Its run against the Reference FMU ``Clocks`` (ticks and outputs as its C source defines them) is in
``test_reference_fmus.py`` (needs ``BFNN_REFERENCE_FMUS``).
"""

from __future__ import annotations

import pytest

import fmu


def test_a_co_simulation_fmu_is_refused(exported_fmus):
    path, _ = exported_fmus["fmi3"]
    with pytest.raises(fmu.UnsupportedFMUError, match="not an FMI 3 Scheduled Execution FMU.*load_fmu"):
        fmu.ScheduledFMUBlock(path)


def test_a_missing_file_and_unknown_keywords_are_refused(exported_fmus, tmp_path):
    with pytest.raises(fmu.FMUImportError, match="does not exist"):
        fmu.ScheduledFMUBlock(tmp_path / "nothing.fmu")
    path, _ = exported_fmus["fmi3"]
    with pytest.raises(fmu.FMUImportError, match="unknown keyword"):
        fmu.ScheduledFMUBlock(path, tick={"a": [0.0]})

"""What the installed distribution declares: no Dask without the [dask] extra, one version, an SPDX license."""

import subprocess
import sys
from importlib import metadata

from packaging.requirements import Requirement

import blocks


def test_a_plain_install_pulls_no_dask_and_the_dask_extra_does():
    reqs = [Requirement(r) for r in metadata.requires("bfnn-cosim")]
    plain = [r.name for r in reqs if r.marker is None or r.marker.evaluate({"extra": ""})]
    assert plain and not {"dask", "distributed"} & set(plain), plain
    dask = [r for r in reqs if r.marker is not None and r.marker.evaluate({"extra": "dask"})]
    assert [r.name for r in dask] == ["dask"] and "distributed" in dask[0].extras
    assert "dask" in {r.name for r in reqs if r.marker is not None and r.marker.evaluate({"extra": "test"})}
    # and nothing imports it unless a Dask executor is asked for
    script = ("import sys, blocks, blocks.sweeps, fmu, bfnn_blocks, bfnn_blocks.cli.main; "
              "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr[-2000:]


def test_the_version_is_the_distributions_and_the_license_an_spdx_expression():
    assert blocks.__version__ == metadata.version("bfnn-cosim") and blocks.__version__[0].isdigit()
    assert metadata.metadata("bfnn-cosim")["License-Expression"] == "MIT"

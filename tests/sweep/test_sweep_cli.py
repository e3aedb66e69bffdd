"""``bfnn sweep`` (bfnn_blocks.cli.sweep): value lists, the table and plot it writes, Gamma linking, Dask."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from blocks.errors import ParameterError
from blocks.sweeps.executors import SweepTable
from bfnn_blocks import paper_diagram
from bfnn_blocks.cli.sweep import _gamma_paths, add_arguments, parse_values, run


def _args(*argv):
    p = argparse.ArgumentParser(prog="bfnn sweep")
    add_arguments(p)
    return p.parse_args(list(argv))


def test_value_forms():
    np.testing.assert_allclose(parse_values("100:10000:log:3"), [100.0, 1000.0, 10000.0], rtol=1e-14)
    assert parse_values("0:1:lin:5") == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert parse_values("0:1:3") == [0.0, 0.5, 1.0]
    assert parse_values("200,1000,5000") == [200.0, 1000.0, 5000.0]
    assert parse_values("42") == [42.0]
    for bad, word in (("1:2:cubic:3", "spacing"), ("0:10:log:3", "positive"), ("a,b", "cannot read"),
                      ("1:2:log:0", ">= 1"), ("1,nan", "finite")):
        with pytest.raises(argparse.ArgumentTypeError, match=word):
            parse_values(bad)
    with pytest.raises(SystemExit):  # argparse reports the bad value as a usage error
        _args("--kw", "1:2:cubic:3", "--out", "x")


def test_custom_diagram_batch_table_and_plot(tmp_path):
    out = tmp_path / "arm"
    code = run(_args("--diagram", "sweep_models:arm_factory", "--metrics", "sweep_models:arm_metrics",
                     "--record", "arm.x,wall.f", "--kw", "300:3000:log:3", "--t-final", "2.5",
                     "--executor", "batch", "--no-progress", "--out", str(out)))
    assert code == 0
    table = SweepTable.from_csv(out / "sweep.csv")
    assert table.param_names == ["k_w"] and [r["status"] for r in table.rows] == ["ok"] * 3
    kw = table.column("k_w")
    np.testing.assert_allclose(kw, [300.0, 948.6832980505138, 3000.0], rtol=1e-12)
    # the swept value reached the wall: its force is k_w times the penetration at the peak
    np.testing.assert_allclose(table.column("peak_force_N"), kw * table.column("max_penetration_m"), rtol=1e-12)
    assert np.all(np.diff(table.column("peak_force_N")) > 0)
    assert (out / "sweep.png").stat().st_size > 10_000


def test_paper_gamma_links_every_estimator_and_kw_needs_contact(tmp_path):
    assert _gamma_paths(paper_diagram()) == ["est_D.Gamma", "est_C.Gamma", "est_G.Gamma"]
    with pytest.raises(ParameterError, match="no parameter named 'Gamma'"):
        _gamma_paths(paper_diagram(model="true"))
    out = tmp_path / "paper"
    code = run(_args("--kw", "500,5000", "--gamma", "0.2,5", "--t-final", "0.05", "--executor", "serial",
                     "--no-progress", "--out", str(out)))
    assert code == 0
    t = SweepTable.from_csv(out / "sweep.csv")
    assert t.param_names == ["k_w", "gamma"] and len(t.ok) == 4
    z = t.column("max_abs_z1_y")
    assert np.all(np.isfinite(z)) and np.all(z < 0.5)  # inside the barrier mu = 0.5 m
    # before the first contact (t > 1.9 s) k_w changes nothing, bit for bit; Gamma changes the adaptation
    assert z[0] == z[2] and z[1] == z[3] and z[0] != z[1]
    assert np.all(t.column("contact_force_peak_N") == 0.0)
    assert (out / "sweep.png").exists()


def test_scheduler_address_gives_the_serial_table(tmp_path, dask_client):
    address = dask_client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    common = ("--diagram", "sweep_models:arm_factory", "--metrics", "sweep_models:arm_metrics", "--record",
              "arm.x,wall.f", "--kw", "500,2000", "--t-final", "0.2", "--no-progress")
    assert run(_args(*common, "--scheduler", address, "--out", str(tmp_path / "dask"))) == 0
    assert run(_args(*common, "--executor", "serial", "--out", str(tmp_path / "serial"))) == 0
    rows = [SweepTable.from_csv(tmp_path / d / "sweep.csv").rows for d in ("dask", "serial")]
    strip = [[{k: v for k, v in r.items() if k != "runtime_s"} for r in rs] for rs in rows]
    assert strip[0] == strip[1] and len(strip[0]) == 2


def test_usage_errors(tmp_path):
    with pytest.raises(ParameterError, match="--kw and/or --gamma"):
        run(_args("--out", str(tmp_path)))
    with pytest.raises(ParameterError, match="MODULE:NAME"):
        run(_args("--diagram", "nocolon", "--metrics", "a:b", "--kw", "1", "--out", str(tmp_path)))
    with pytest.raises(ParameterError, match="cannot be loaded"):
        run(_args("--diagram", "no_such_module:f", "--metrics", "a:b", "--kw", "1", "--out", str(tmp_path)))
    with pytest.raises(ParameterError, match="no parameter 'wall.k_w'"):
        run(_args("--diagram", "sweep_models:lag_diagram", "--metrics", "sweep_models:lag_metrics", "--kw", "1",
                  "--out", str(tmp_path)))
    code = run(_args("--kw", "1", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1", "--t-final", "0.01",
                     "--out", str(tmp_path)))
    assert code == 2  # nothing listens on port 9: a clear message, not a traceback

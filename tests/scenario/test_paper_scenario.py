"""`bfnn paper` writes consistent figures, signals and metrics that make physical sense."""

import json

import numpy as np
import pytest

from bfnn_blocks.cli.main import main
from bfnn_blocks.scenario.metrics import contact_phases
from bfnn_blocks.scenario.paper_run import run_paper


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    metrics = run_paper(out, t_final=5.0, model="true", fused=False, progress=False)
    return out, metrics


def test_files_and_columns(run):
    out, metrics = run
    for name in ("fig5_path.png", "fig6_tracking.png", "contact_force.png", "signals.csv", "metrics.json"):
        assert (out / name).stat().st_size > 1000, name
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "x", "y", "x_d", "y_d", "x_r", "y_r", "f_x", "tau_1", "tau_2", "nodes_D", "nodes_C",
                      "nodes_G"]
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["free_rms_mm"] == pytest.approx(metrics["free_rms_mm"])
    assert on_disk["solver"]["solver"] == "rk4" and on_disk["solver"]["dt"] == 1e-3
    assert on_disk["parameters"]["wall.k_w"] == 1000.0 and on_disk["scenario"]["model"] == "true"


def test_metrics_agree_with_the_signals(run):
    out, m = run
    data = np.genfromtxt(out / "signals.csv", delimiter=",", names=True)
    t, x, fx = data["t"], data["x"], data["f_x"]
    # the wall force is k_w (x - x_w) while in contact (32)
    assert np.allclose(fx, 1000.0 * np.maximum(x - 1.1, 0.0), atol=1e-6)
    assert m["contact_force_peak_N"] == pytest.approx(fx.max(), rel=1e-8)
    first = t[np.flatnonzero(fx > 0)[0]]
    assert m["first_contact_s"] == pytest.approx(first)
    phases = contact_phases(t, fx > 0)
    assert len(m["contact_impulse_Ns"]) == len(phases) == m["contact_phases"]
    a, b = phases[0]
    assert m["contact_impulse_Ns"][0] == pytest.approx(np.trapezoid(fx[a:b + 1], t[a:b + 1]), rel=1e-6)
    assert all(z < mu for z, mu in zip(m["max_abs_z1"], m["mu"]))


def test_physics_with_the_exact_model(run):
    out, m = run
    data = np.genfromtxt(out / "signals.csv", delimiter=",", names=True)
    t = data["t"]
    e_r = np.hypot(data["x"] - data["x_r"], data["y"] - data["y_r"]) * 1e3
    e_d = np.hypot(data["x"] - data["x_d"], data["y"] - data["y_d"]) * 1e3
    # the exact model tracks the compliant reference x_r to sub-millimetre, in free space and at the wall
    assert e_r[t >= 0.5].max() < 1.0
    assert m["contact_rms_xr_mm"] < 1.0
    # free-space error against x_d: the metric as defined (t >= 2 s, x_d and x left of the wall); it includes
    # x_r relaxing back to x_d after the wall (time constant C_m/G_m = 0.2 s)
    free = (t >= 2.0) & (data["x_d"] <= 1.1) & (data["x"] <= 1.1)
    assert m["free_rms_mm"] == pytest.approx(np.sqrt(np.mean(e_d[free] ** 2)), rel=1e-6)  # CSV keeps 10 digits
    assert m["free_max_mm"] == pytest.approx(e_d[free].max(), rel=1e-6)
    # a force of tens of newtons, not hundreds
    assert 5.0 < m["contact_force_peak_N"] < 60.0
    # x_d = 1 - 0.3 cos t reaches x_w = 1.1 at t = arccos(-1/3) = 1.911 s; x follows within a few ms
    assert m["first_contact_s"] == pytest.approx(np.arccos(-1.0 / 3.0), abs=0.02)


def test_cli_rejects_bad_input_with_a_typed_message(tmp_path, capsys):
    rc = main(["paper", "--out", str(tmp_path), "--kw", "-5", "--t-final", "0.1", "--no-progress", "--interpreted"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "k_w" in err and "ParameterError" in err


def test_joint_torques_are_jacobian_transpose_times_force():
    from blocks.backend import NUMPY
    from bfnn_blocks.arm_model import TABLE_I, jacobian
    from bfnn_blocks.scenario.metrics import joint_torques
    rng = np.random.default_rng(3)
    q, f = rng.uniform(-3, 3, (40, 2)), rng.normal(size=(40, 2))
    ref = np.array([jacobian(NUMPY, q[k], TABLE_I).T @ f[k] for k in range(40)])
    assert np.abs(joint_torques(q, f, TABLE_I) - ref).max() < 1e-13

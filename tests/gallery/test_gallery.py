"""Every gallery script runs, writes its PNG, and agrees with an independent truth."""

import importlib.util
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(f"gallery_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(mod, tmp_path):
    res = mod.main(str(tmp_path))
    png = next(tmp_path.glob("*.png"))
    assert png.stat().st_size > 5_000
    return res


def test_cartpole_lqr_matches_solve_ivp_and_analytic_design(tmp_path):
    cp = load("cartpole_lqr")
    M, m, l, g = cp.M, cp.m, cp.l, cp.g
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, -m * g / M, 0, 0], [0, g * (M + m) / (M * l), 0, 0]])
    B = np.array([[0], [0], [1 / M], [-1 / (M * l)]])
    K, _, _ = ct.lqr(A, B, cp.Q, cp.R)
    res = run(cp, tmp_path)
    np.testing.assert_allclose(cp.design().K, K, rtol=1e-9)

    def f(t, x):
        _, th, v, w = x
        F = -(K @ x)[0]
        s, c = np.sin(th), np.cos(th)
        a = (F - m * g * s * c + m * l * w * w * s) / (M + m * s * s)
        return [v, w, a, (g * s - a * c) / l]
    truth = solve_ivp(f, (0, res.t[-1]), cp.X0, t_eval=res.t, rtol=1e-11, atol=1e-12).y.T
    np.testing.assert_allclose(res["cartpole.x"], truth, atol=1e-7)
    assert abs(res["cartpole.x"][-1, 1]) < 1e-3          # balanced


def test_pid_dead_time_matches_the_method_of_steps(tmp_path):
    pd = load("pid_dead_time")
    run(pd, tmp_path)
    res = pd.simulate(8.0)

    def control(x, q):
        v = pd.P * (1.0 - x) + q
        return np.clip(v, pd.LO, pd.HI), v
    prev, segs = None, []
    for k in range(8):
        def rhs(t, s, prev=prev):
            u, v = control(*s)
            ud = 0.0 if prev is None else control(*prev.sol(t - 1.0))[0]
            return [-s[0] + ud, pd.I * (1.0 - s[0]) + pd.KB * (u - v)]
        prev = solve_ivp(rhs, (k, k + 1), [0.0, 0.0] if prev is None else prev.y[:, -1], method="LSODA",
                         rtol=1e-11, atol=1e-12, dense_output=True, max_step=2e-3)
        segs.append(prev)
    truth = np.array([segs[min(int(s), 7)].sol(s)[0] for s in res.t])
    # the controller's jump at t = 0 reaches the lag at t = 1 s on a step boundary, where RK4 sees it in one
    # stage (0.8 dt / 6 in the lag's state; tests/library/test_pid_dead_time.py checks it at dt = 1 ms)
    np.testing.assert_allclose(res["lag.y"][:, 0], truth, atol=0.8 * pd.DT / 6 * 1.1)


def test_bouncing_ball_bounce_times_are_analytic(tmp_path):
    bb = load("bouncing_ball")
    res = run(bb, tmp_path)
    t1 = np.sqrt(2 * bb.H0 / bb.G)
    v1 = bb.G * t1
    times = [t1]
    while len(times) < len(res.events):
        times.append(times[-1] + 2 * bb.E ** len(times) * v1 / bb.G)
    assert len(res.events) >= 8
    np.testing.assert_allclose([e.time for e in res.events], times, atol=1e-9)
    assert res["ball.h"].min() > -1e-9


def test_quarter_car_matches_solve_ivp_with_interp(tmp_path):
    qc = load("quarter_car")
    res = run(qc, tmp_path)

    def f(t, x):
        zs, vs, zu, vu = x
        dv = vs - vu
        fd = np.interp(dv, qc.V_TAB, qc.F_TAB)
        if dv > qc.V_TAB[-1]:
            fd = qc.F_TAB[-1] + (dv - qc.V_TAB[-1]) * (qc.F_TAB[-1] - qc.F_TAB[-2]) / (qc.V_TAB[-1] - qc.V_TAB[-2])
        elif dv < qc.V_TAB[0]:
            fd = qc.F_TAB[0] + (dv - qc.V_TAB[0]) * (qc.F_TAB[1] - qc.F_TAB[0]) / (qc.V_TAB[1] - qc.V_TAB[0])
        fs = qc.KS * (zs - zu)
        zr = np.interp(t, qc.T_ROAD, qc.Z_ROAD)
        return [vs, (-fs - fd) / qc.MS, vu, (fs + fd - qc.KT * (zu - zr)) / qc.MU]
    truth = solve_ivp(f, (0, res.t[-1]), [0, 0, 0, 0], t_eval=res.t, method="LSODA", rtol=1e-10, atol=1e-12,
                      max_step=1e-3).y
    np.testing.assert_allclose(res["car.z"][:, 0], truth[0], atol=2e-6)
    np.testing.assert_allclose(res["car.z"][:, 1], truth[2], atol=2e-6)


def test_dc_motor_discrete_pi_matches_python_controls_sampled_loop(tmp_path):
    dc = load("dc_motor_discrete_pi")
    res = run(dc, tmp_path)
    Cd = ct.c2d(ct.tf([dc.KP, dc.KI], [1.0, 0.0]), dc.TS, "euler")
    loop = ct.feedback(Cd * ct.c2d(dc.MOTOR, dc.TS, "zoh"))
    k = np.arange(int(round(res.t[-1] / dc.TS)) + 1)
    truth = ct.step_response(loop, k * dc.TS).outputs
    rows = np.searchsorted(res.t, k * dc.TS - 1e-9)
    np.testing.assert_allclose(res["motor.y"][rows, 0], truth, atol=1e-10)


def test_kalman_error_covariance_matches_dlqe(tmp_path):
    km = load("kalman_measurement")
    res = run(km, tmp_path)
    _, P, _ = ct.dlqe(km.A, km.G, km.C, [[km.QN]], [[km.RN]])
    err = (res["mass.y"] - res["kf.x_hat"])[200:]
    np.testing.assert_allclose(np.var(err, axis=0), np.diag(P), rtol=0.1)
    raw = np.var(res["meas.y"][200:] - res["mass.y"][200:, 0])
    assert np.var(err[:, 0]) < 0.5 * raw            # the filter beats the raw sensor


def test_adc_fir_filter_matches_numpy_and_scipy(tmp_path):
    from scipy import signal
    ex = load("adc_fir_filter")
    res = run(ex, tmp_path)
    t = np.arange(len(res.t)) * ex.TS
    np.testing.assert_allclose(res.t, t, atol=1e-12)
    x = 0.8 * np.sin(2 * np.pi * ex.F_SIGNAL * t) + 0.05 * np.sin(2 * np.pi * ex.F_RIPPLE * t)
    q = ex.LSB * np.floor(x / ex.LSB + 0.5)
    f = signal.lfilter(ex.TAPS, [1.0], q)
    np.testing.assert_allclose(res["bits.y"], q, atol=1e-12)
    np.testing.assert_allclose(res["fir.y"], f, atol=1e-12)
    np.testing.assert_allclose(res["rate.y"], np.diff(f, prepend=0.0) / ex.TS, atol=1e-9)
    assert np.std(np.diff(f)) < np.std(np.diff(q))          # the filter smooths the ripple


def test_traffic_light_follows_its_cycle(tmp_path):
    ex = load("traffic_light")
    res = run(ex, tmp_path)
    k = np.round(res.t / ex.TICK).astype(int)
    count = k % ex.CYCLE
    phase = 1 + (count >= ex.GREEN_END) + (count >= ex.YELLOW_END)
    r = ex.REQUEST
    since = k * ex.TICK - r["delay"]
    pressed = (since >= 0) & (np.mod(since, r["period"]) < r["duty"] * r["period"] - 1e-9)
    np.testing.assert_array_equal(res["count.y"], count)
    np.testing.assert_array_equal(res["phase.y"], phase)
    np.testing.assert_array_equal(res["lamp.y"], np.array(ex.BRIGHTNESS)[phase - 1])
    np.testing.assert_array_equal(res["walk.y"], (pressed & (phase == 3)).astype(float))
    assert res["walk.y"].max() == 1.0


def test_discrete_lqr_matches_the_discrete_closed_loop(tmp_path):
    ex = load("discrete_lqr")
    res = run(ex, tmp_path)
    sysd = ct.c2d(ex.PLANT, ex.TS, "zoh")
    K, _, _ = ct.dlqr(sysd, ex.Q, ex.R)
    n = int(round(res.t[-1] / ex.TS))
    cl = ct.ss(sysd.A - sysd.B @ K, np.zeros((2, 1)), np.eye(2), np.zeros((2, 1)), ex.TS)
    truth = ct.initial_response(cl, np.arange(n + 1) * ex.TS, ex.X0).outputs.T
    np.testing.assert_allclose(res["rail.y"][::4], truth, atol=1e-12)
    assert np.abs(truth[-1]).max() < 1e-2                   # settled


def test_estimation_recovers_the_truth_within_three_standard_errors_and_the_tuned_pid_meets_its_envelope(tmp_path):
    mod = load("estimation")
    out = run(mod, tmp_path)
    est, des = out["estimate"], out["design"]
    for name, truth in {"msd.m": 1.0, "msd.k": 4.0, "msd.c": 0.5}.items():
        assert abs(est.values[name] - truth) <= 3 * est.std_errors[name]
    assert out["band"][0] == 0.0 and np.all(out["band"][1:] > 0) and np.max(out["band"]) < 0.01  # x(0) is known
    P, I, D = (float(np.ravel(des.params[k])[0]) for k in ("pid.P", "pid.I", "pid.D"))
    C = ct.tf([P + 20 * D, 20 * P + I, 20 * I], [1.0, 20.0, 0.0])
    assert ct.step_info(ct.feedback(C * ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), 1))["Overshoot"] <= 5.0

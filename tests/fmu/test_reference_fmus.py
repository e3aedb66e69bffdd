"""The Modelica Reference FMUs through FMUBlock, against FMPy (an independent master and CVode).

Runs only when ``BFNN_REFERENCE_FMUS`` names a folder holding a build of the Reference FMUs
(https://github.com/modelica/Reference-FMUs, built with cmake for FMI 2 and/or 3; every ``*.fmu``
below it is used). The repository carries no third-party FMU, so CI skips these checks.

* Co-simulation: every recorded output equals FMPy's ``simulate_fmu`` at every communication
  point with the same step, to 1e-12; ``Stair`` ends the run at 9 s with status "terminated".
* Model exchange: our adaptive solver (DOP853, tight tolerances; Radau for the stiff ``Roberts``)
  agrees with FMPy's CVode run to 1e-5 away from events (relative to values above 1: ``StateSpace``
  grows like e^t to 6.6e4, where CVode at rtol 1e-10 is 7e-4 off the exact u (e^t - 1) + u and we
  are 1e-6 off), and the event times agree to 1e-8.
* Every run starts at t = 0 (``Roberts`` declares startTime 1e-5; FMPy is given 0 too).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import blocks
import fmu
from fmu import FMUBlock

ROOT = os.environ.get("BFNN_REFERENCE_FMUS")
pytestmark = pytest.mark.skipif(not ROOT, reason="BFNN_REFERENCE_FMUS (a Reference FMUs build folder) is not set")

#: (stop time, communication step) where the FMU's DefaultExperiment gives no step
STEPS = {"Feedthrough": (2.0, 0.01), "Resource": (1.0, 0.01), "StateSpace": (10.0, 0.1), "Roberts": (10.0, 0.1)}
#: FMUs the importer cannot run: clocks (scheduled execution only)
UNSUPPORTED = {"Clocks"}


def _fmus() -> list[str]:
    if not ROOT:
        return []
    return sorted(str(p) for p in Path(ROOT).rglob("*.fmu") if p.stem not in UNSUPPORTED)


def _ids(paths):
    return [f"{Path(p).parent.parent.name}/{Path(p).stem}" for p in paths]


def _experiment(path: str) -> tuple[float, float]:
    from fmpy import read_model_description
    name = Path(path).stem
    if name in STEPS:
        return STEPS[name]
    de = read_model_description(path).defaultExperiment
    return float(de.stopTime), float(de.stepSize)


def _diagram(path: str, kind: str, step: float | None):
    blk = FMUBlock(path, kind=kind, name="f", input_defaults=True, **({"step": step} if kind == "cs" else {}))
    b = blocks.DiagramBuilder(name="ref")
    b.add(blk)
    return blk, b.build()


def _pairs(blk, ref):
    """(our signal, FMPy column, element) for every output element FMPy recorded."""
    out = []
    for port, names in blk.port_variables.items():
        if port not in blk.output_ports:
            continue
        for i, n in enumerate(names):
            base = n.split("[")[0] if n not in ref.dtype.names else n
            if base in ref.dtype.names:
                out.append((f"f.{port}", n, base, i))
    return out


def _column(ref, base, name):
    col = ref[base]
    if col.ndim > 1:  # an FMI 3 array: FMPy keeps its shape per row
        idx = tuple(int(k) for k in name[len(base) + 1:-1].split(",")) if "[" in name else ()
        return col.reshape(len(col), -1)[:, np.ravel_multi_index(idx, col.shape[1:]) if idx else 0]
    return col


@pytest.mark.parametrize("path", _fmus(), ids=_ids(_fmus()))
def test_co_simulation_equals_simulate_fmu(path):
    from fmpy import simulate_fmu
    stop, h = _experiment(path)
    blk, d = _diagram(path, "cs", h)
    res = blocks.simulate(d, stop, dt=h, record=[f"f.{p}" for p in blk.output_ports])
    ref = simulate_fmu(path, fmi_type="CoSimulation", start_time=0.0, stop_time=stop, output_interval=h)
    if Path(path).stem == "Stair":
        assert res.status == "terminated" and abs(res.t[-1] - 9.0) < 1e-12
    else:
        assert res.status == "ok"
    n = min(len(res.t), len(ref))
    assert abs(len(res.t) - len(ref)) <= 1 and np.max(np.abs(res.t[:n] - ref["time"][:n])) <= 1e-12
    worst = 0.0
    for sig, name, base, i in _pairs(blk, ref):
        ours = res[sig].reshape(len(res.t), -1)[:n, i]
        worst = max(worst, float(np.max(np.abs(ours - _column(ref, base, name)[:n]))))
    print(f"{Path(path).parent.parent.name}/{Path(path).stem} CS: {n} points, max |ours - FMPy| = {worst:.3g}")
    assert worst <= 1e-12


@pytest.mark.parametrize("path", _fmus(), ids=_ids(_fmus()))
def test_model_exchange_agrees_with_cvode(path):
    stiff = Path(path).stem == "Roberts"
    _check_me(path, dict(solver="radau", rtol=1e-10, atol=1e-14) if stiff else
              dict(solver="dop853", rtol=1e-11, atol=1e-12))


@pytest.mark.parametrize("path", [p for p in _fmus() if Path(p).stem == "Roberts"],
                         ids=_ids([p for p in _fmus() if Path(p).stem == "Roberts"]))
def test_roberts_under_dop853_crosses_its_indicators_once(path):
    # DOP853 locates the crossing of y3 = 0.01 to the last bits: the nudge across it must move the
    # states by at least one ulp, or the event fires again at the same point (a false ZenoError)
    _check_me(path, dict(solver="dop853", rtol=1e-11, atol=1e-12))


def _check_me(path, kw):
    from fmpy import simulate_fmu
    stop, h = _experiment(path)
    blk, d = _diagram(path, "me", None)
    res = blocks.simulate(d, stop, record_dt=h, record=[f"f.{p}" for p in blk.output_ports], **kw)
    ref = simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", start_time=0.0, stop_time=stop,
                       output_interval=h,
                       relative_tolerance=1e-10)
    if Path(path).stem == "Stair":  # it asks to terminate at 9 s: the run ends there, as FMPy's does
        assert res.status == "terminated" and abs(res.t[-1] - 9.0) <= 1e-10
        assert abs(ref["time"][-1] - 9.0) <= 1e-10
    else:
        assert res.status == "ok"
    t_ref = ref["time"]
    ev_ref = np.unique(t_ref[1:][np.diff(t_ref) == 0.0])  # FMPy writes an event's instant twice
    ev_ours = np.array(sorted({e.time for e in res.events}))
    # FMPy also records time events at output points twice only when they change something: compare those
    if ev_ref.size:
        gaps = [float(np.min(np.abs(ev_ours - te))) if ev_ours.size else np.inf for te in ev_ref]
        assert max(gaps) <= 1e-8, (ev_ref, ev_ours)
    evs = np.concatenate([ev_ref, ev_ours])
    keep = [k for k, t in enumerate(t_ref) if not (evs.size and np.min(np.abs(evs - t)) <= 1e-6)
            and (k + 1 == len(t_ref) or t_ref[k + 1] != t)]
    worst = 0.0
    for k in keep:
        j = int(np.argmin(np.abs(res.t - t_ref[k])))
        if abs(res.t[j] - t_ref[k]) > 1e-9:
            continue
        for sig, name, base, i in _pairs(blk, ref):
            theirs = float(_column(ref, base, name)[k])
            err = abs(float(res[sig].reshape(len(res.t), -1)[j, i]) - theirs)
            worst = max(worst, err / max(1.0, abs(theirs)))
    print(f"{Path(path).parent.parent.name}/{Path(path).stem} ME: {len(keep)} points, {ev_ref.size} events, "
          f"max |ours - CVode| / max(1, |CVode|) = {worst:.3g}, event times within "
          f"{max(gaps) if ev_ref.size else 0.0:.3g}")
    assert worst <= 1e-5


def _clocks_truth(times, ticks2, input2):
    """The tick counts and outputs of the Reference FMU ``Clocks`` after each hit, from its C source
    (``Clocks/model.c``): partition 1 (inClock1, every second) counts and at t = 4 sets the countdown
    clock inClock3 to interval 0; partition 2 (inClock2, triggered) counts and adds input2 to result2;
    partition 3 (inClock3) counts and sets output3 = 1000; outClock ticks when a partition leaves the
    total count a multiple of 5 (read, and so cleared, after each partition that signals it)."""
    c1 = c2 = c3 = total = result2 = output3 = 0
    rows = []
    for t in times:
        tick = False
        due3 = False
        for clock in (1, 2, 3):
            if clock == 1:
                c1 += 1
                total += 1
                due3 = due3 or int(t) == 4
            elif clock == 2:
                if t not in ticks2:
                    continue
                c2 += 1
                total += 1
                result2 += input2
            else:
                if not due3:
                    continue
                c3 += 1
                output3 = 1000
                total += 1
            tick = tick or total % 5 == 0
        rows.append((c1, c2, c3, total, result2, output3, 1.0 if tick else 0.0))
    return np.array(rows, dtype=float)


@pytest.mark.parametrize("path", [p for p in (sorted(Path(ROOT).rglob("Clocks.fmu")) if ROOT else [])],
                         ids=lambda p: f"{Path(p).parent.parent.name}/{Path(p).stem}")
def test_the_clocks_fmu_runs_its_partitions_at_their_ticks(path):
    from blocks import library as L
    ticks2 = [0.0, 1.0, 8.0, 9.0]  # the triggered clock's ticks the FMU's documentation gives
    blk = fmu.ScheduledFMUBlock(path, name="clk", ticks={"inClock2": ticks2})
    b = blocks.DiagramBuilder(name="clocks")
    b.add(blk)
    b.add(L.Constant(3.0, name="k"))
    b.connect("k.y", "clk.input2")
    res = blocks.simulate(b.build(), 9.0, record=[f"clk.{p}" for p in blk.output_ports], record_dt=1.0)
    assert np.array_equal(res.t, np.arange(10.0))
    names = ["inClock1Ticks", "inClock2Ticks", "inClock3Ticks", "totalInClockTicks", "result2", "output3",
             "outClock"]
    got = np.column_stack([res[f"clk.{n}"] for n in names])
    truth = _clocks_truth(res.t, ticks2, 3)
    print(f"{Path(path).stem}: activations {blk.activations}")
    assert np.array_equal(got, truth), np.column_stack([res.t, got, truth])
    assert [a for a in blk.activations if a[1] == "inClock3"] == [(4.0, "inClock3")]
    assert list(np.flatnonzero(got[:, 6])) == [2, 6, 9]
    blk.close()


def test_the_clocks_fmu_is_refused_by_load_fmu_with_the_way_to_import_it():
    paths = sorted(Path(ROOT).rglob("Clocks.fmu"))
    if not paths:
        pytest.skip("no Clocks.fmu in the build")
    with pytest.raises(fmu.UnsupportedFMUError, match="ScheduledFMUBlock"):
        FMUBlock(str(paths[0]), name="c")

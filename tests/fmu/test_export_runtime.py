"""Runtime behaviour of exported FMUs: FMU state, reset, parallel instances, the FMI state
machine, non-finite states, memory over many instances."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import _models as M

H_COMM = 0.01


def _advance(s, t0, n, u=(0.8, -0.3)):
    t = t0
    for _ in range(n):
        s.set(M.INPUT_NAMES, u)
        s.step(t, H_COMM)
        t = round(t + H_COMM, 12)
    return t


@pytest.mark.parametrize("key", ["fmi2", "fmi3", "fmi2_dopri5"])
def test_get_set_and_serialized_state_reproduce_the_continuation(exported_fmus, key):
    path, unzip = exported_fmus[key]
    s = M.Slave(path, unzip)
    s.init()
    t = _advance(s, 0.0, 20)
    st = s.get_state()
    blob = s.serialize(st)
    t_end = _advance(s, t, 30, u=(-0.5, 0.2))
    first = s.get(M.STATE_NAMES + M.OUTPUT_NAMES)
    assert np.max(np.abs(first[:4] - s.get(M.STATE_NAMES))) == 0.0
    s.set_state(st)
    assert s.get(["time"] if s.version == 3 else ["q[0]"]) is not None
    assert _advance(s, t, 30, u=(-0.5, 0.2)) == t_end
    again = s.get(M.STATE_NAMES + M.OUTPUT_NAMES)
    st2 = s.deserialize(bytes(blob))
    s.set_state(st2)
    _advance(s, t, 30, u=(-0.5, 0.2))
    third = s.get(M.STATE_NAMES + M.OUTPUT_NAMES)
    s.free_state(st)
    s.free_state(st2)
    s.close()
    assert np.array_equal(first, again) and np.array_equal(first, third)
    assert isinstance(blob, (bytes, bytearray)) or len(blob) > 0


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_serialized_state_from_one_instance_restores_another(exported_fmus, key):
    path, unzip = exported_fmus[key]
    a, b = M.Slave(path, unzip, "a"), M.Slave(path, unzip, "b")
    a.init()
    b.init()
    t = _advance(a, 0.0, 15)
    blob = bytes(a.serialize(a.get_state()))
    st = b.deserialize(blob)
    b.set_state(st)
    _advance(a, t, 10)
    _advance(b, t, 10)
    assert np.array_equal(a.get(M.STATE_NAMES), b.get(M.STATE_NAMES))
    with pytest.raises(FMICallException):
        b.deserialize(blob[:-3])  # wrong size: rejected with a log message, not read out of bounds
    assert any("Serialized FMU state" in m for _, m in b.log)
    a.close()
    b.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_reset_gives_the_fresh_instance_result(exported_fmus, key):
    path, unzip = exported_fmus[key]
    fresh = M.Slave(path, unzip)
    fresh.init(values={"m2": 1.1})
    _advance(fresh, 0.0, 40)
    want = fresh.get(M.STATE_NAMES + M.OUTPUT_NAMES)
    fresh.close()
    s = M.Slave(path, unzip)
    s.init(values={"m2": 2.5, "q[0]": 1.0, "fixedInternalStepSize": 2e-3})
    _advance(s, 0.0, 25, u=(3.0, 3.0))
    s.fmu.reset()
    if s.version == 2:
        s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode() if s.version == 2 else s.fmu.enterInitializationMode(startTime=0.0)
    assert s.get(["fixedInternalStepSize"])[0] == 1e-3  # reset restores the start values
    s.set(["m2"], [1.1])
    s.fmu.exitInitializationMode()
    _advance(s, 0.0, 40)
    assert np.array_equal(s.get(M.STATE_NAMES + M.OUTPUT_NAMES), want)
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_two_instances_with_different_parameters_do_not_interfere(exported_fmus, key):
    path, unzip = exported_fmus[key]
    a, b = M.Slave(path, unzip, "a"), M.Slave(path, unzip, "b")
    pa, pb = M.P0.copy(), M.P0.copy()
    pb[1], pb[5] = 2.0, 0.6
    a.init()
    b.init(values={"m2": pb[1], "damping": pb[5]})
    t = np.round(np.arange(0, 61) * H_COMM, 12)
    xa, xb = [a.get(M.STATE_NAMES)], [b.get(M.STATE_NAMES)]
    for k in range(60):  # interleaved steps
        for s, xs in ((a, xa), (b, xb)):
            s.set(M.INPUT_NAMES, M.torque(t[k]))
            s.step(t[k], H_COMM)
            xs.append(s.get(M.STATE_NAMES))
    a.close()
    b.close()
    ra = M.rk4_reference(M.X0, pa, t, H_COMM, 1e-3, M.torque)
    rb = M.rk4_reference(M.X0, pb, t, H_COMM, 1e-3, M.torque)
    ea, eb = np.max(np.abs(np.array(xa) - ra)), np.max(np.abs(np.array(xb) - rb))
    print(f"{key}: two interleaved instances vs their own numpy RK4: {ea:.1e}, {eb:.1e}")
    assert ea <= 1e-8 and eb <= 1e-8 and np.max(np.abs(ra - rb)) > 1e-2


def _restart(s):
    """Reset after an Error: the fresh instance initialized at t = 0."""
    s.fmu.reset()
    s.init()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_tunable_parameter_changes_between_steps_fixed_ones_cannot(exported_fmus, key):
    path, unzip = exported_fmus[key]
    s = M.Slave(path, unzip)
    s.init()
    t = _advance(s, 0.0, 10)
    s.set(["damping"], [0.5])  # tunable: allowed in Step Mode
    good = s.get_state()
    for name, value, text in (("l1", 0.6, "'l1'"),  # fixed
                              ("q[0]", 0.0, "'q[0]'"),  # states only before initialization ends
                              ("tip.x", 0.0, "'tip.x'"),  # outputs are calculated
                              ("tau[0]", float("nan"), "finite")):
        with pytest.raises(FMICallException):
            s.set([name], [value])
        assert text in s.log[-1][1]
        s.set_state(good)  # the standard's way on after an Error: an FMU state saved before it
    assert s.get(["l1"])[0] == 0.5 and s.get(["damping"])[0] == 0.5
    _advance(s, t, 5)
    s.free_state(good)
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_after_an_error_only_the_calls_of_the_error_state_are_allowed(exported_fmus, key):
    """FMI 2 2.1.3 / FMI 3 2.2.3: after Error the simulation cannot go on with this instance; the
    getters (for debugging), the FMU-state functions, reset and free remain."""
    path, unzip = exported_fmus[key]
    s = M.Slave(path, unzip)
    s.init()
    t = _advance(s, 0.0, 3)
    with pytest.raises(FMICallException):
        s.step(0.5, H_COMM)  # communication point does not match the FMU time
    assert any("does not match the FMU time" in m for _, m in s.log)
    with pytest.raises(FMICallException):
        s.step(t, H_COMM)  # a correct call, refused: the instance is in its error state
    assert "state Error" in s.log[-1][1]
    with pytest.raises(FMICallException):
        s.set(M.INPUT_NAMES, (0.1, 0.2))
    with pytest.raises(FMICallException):
        s.fmu.terminate()
    assert np.all(np.isfinite(s.get(M.STATE_NAMES + M.OUTPUT_NAMES)))  # debugging getters
    st = s.get_state()
    s.free_state(st)
    _restart(s)
    assert _advance(s, 0.0, 3) == t  # reset gives a usable instance again
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_wrong_state_calls_return_error_with_log_message(exported_fmus, key):
    path, unzip = exported_fmus[key]
    s = M.Slave(path, unzip)
    with pytest.raises(FMICallException):
        s.step(0.0, H_COMM)  # doStep before initialization
    assert any("must not be called in state Instantiated" in m for st, m in s.log if st == 3)
    s.fmu.reset()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    s.fmu.reset()
    with pytest.raises(FMICallException):
        s.get(["tip.x"])  # FMI: no get in Instantiated
    s.fmu.reset()
    s.init()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    _restart(s)
    s.step(0.0, H_COMM)
    s.fmu.terminate()
    with pytest.raises(FMICallException):
        s.step(H_COMM, H_COMM)
    assert s.get(["q[0]"]).shape == (1,)  # get is allowed after terminate (and in the error state)
    _restart(s)
    n_before = len(s.log)
    if s.version == 2:
        with pytest.raises(FMICallException):
            s.fmu.cancelStep()
        _restart(s)
        raw = s.fmu.dll.fmi2GetDerivatives  # Model Exchange function on a co-simulation instance
        raw.argtypes, raw.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t], ctypes.c_int
        assert raw(s.fmu.component, None, 0) == 3
    else:
        with pytest.raises(FMICallException):
            s.fmu.enterEventMode()
        _restart(s)
        raw = s.fmu.dll.fmi3SetTime
        raw.argtypes, raw.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
        assert raw(s.fmu.component, 0.0) == 3
    msgs = [m for _, m in s.log[n_before:]]
    assert any("not supported" in m or "must not be called in state Step Mode" in m for m in msgs), msgs
    s.close()


def test_fmi3_variable_dependencies_match_model_structure(exported_fmus):
    from fmpy import read_model_description

    path, unzip = exported_fmus["fmi3"]
    md = read_model_description(path)

    def check(s, unknowns):
        for unknown in unknowns:
            vr = unknown.variable.valueReference
            n = ctypes.c_size_t()
            s.fmu.fmi3GetNumberOfVariableDependencies(s.fmu.component, vr, ctypes.byref(n))
            ind = (ctypes.c_uint32 * n.value)()
            ei, ej = (ctypes.c_size_t * n.value)(), (ctypes.c_size_t * n.value)()
            kinds = (ctypes.c_int * n.value)()
            s.fmu.fmi3GetVariableDependencies(s.fmu.component, vr, ei, ind, ej, kinds, n.value)
            assert sorted(ind) == sorted(d.valueReference for d in unknown.dependencies)

    s = M.Slave(path, unzip)
    s.enter_init()
    check(s, md.initialUnknowns)  # with the parameters
    s.fmu.exitInitializationMode()
    check(s, md.outputs + md.derivatives)
    s.close()


@pytest.mark.parametrize("key", ["fmi2", "fmi3", "fmi2_dopri5"])
def test_non_finite_state_gives_discard_with_log_message(exported_fmus, key):
    path, unzip = exported_fmus[key]
    s = M.Slave(path, unzip)
    s.init(values={"damping": -1e6})  # explosive: the RK4 amplification overflows within a few steps
    status = None
    t = 0.0
    try:
        for _ in range(50):
            r = s.step(t, H_COMM)
            t = round(t + H_COMM, 12)
            if s.version == 3 and r[1]:  # terminateSimulation
                status = "terminate"
                break
    except FMICallException as exc:
        status = str(exc)
    assert status is not None
    discards = [m for st, m in s.log if st == 2]
    assert discards and ("non-finite" in discards[0] or "fell below" in discards[0])
    print(f"{key}: {discards[0][:90]}...")
    x = s.get(M.STATE_NAMES)
    assert np.all(np.isfinite(x))  # the last finite state is kept
    if s.version == 2:
        assert "status 2" in status  # fmi2Discard
        last = ctypes.c_double()
        s.fmu.fmi2GetRealStatus(s.fmu.component, 2, ctypes.byref(last))  # fmi2LastSuccessfulTime
        assert 0.0 <= last.value < t + H_COMM
        with pytest.raises(FMICallException):
            s.step(t, H_COMM)  # no stepping after a discard
        s.fmu.reset()  # that refused call was an Error: only reset (or an FMU state) leads on
        s.init()
    else:
        # FMPy raises on Discard before returning the out arguments: repeat the failing step raw
        s.close()
        s = M.Slave(path, unzip)
        s.init(values={"damping": -1e6})
        do_step = s.fmu.dll.fmi3DoStep
        do_step.restype = ctypes.c_int
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + \
            [ctypes.POINTER(ctypes.c_bool)] * 3 + [ctypes.POINTER(ctypes.c_double)]
        ev, term, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        status = do_step(s.fmu.component, 0.0, H_COMM, True, ctypes.byref(ev), ctypes.byref(term),
                         ctypes.byref(early), ctypes.byref(last))
        assert status == 2 and term.value and 0.0 <= last.value < H_COMM  # fmi3Discard
        assert np.all(np.isfinite(s.get(M.STATE_NAMES)))
    s.fmu.terminate()
    s.close()


def test_one_thousand_instantiate_reset_free_cycles_do_not_grow_memory(exported_fmus):
    import psutil
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    path, unzip = exported_fmus["fmi2"]
    md = read_model_description(path)
    proc = psutil.Process()
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="arm2", instanceName="m")

    def cycle(n):
        for _ in range(n):
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            slave.doStep(0.0, 0.005)
            st = slave.getFMUstate()
            slave.freeFMUstate(st)
            slave.reset()
            slave.fmi2FreeInstance(slave.component)  # keep the library loaded: measure the FMU, not dlopen

    cycle(100)  # warm up allocator pools
    rss0 = proc.memory_info().rss
    cycle(1000)
    growth = proc.memory_info().rss - rss0
    slave.freeLibrary()
    print(f"RSS growth over 1000 instantiate/step/reset/free cycles: {growth / 1024:.0f} KiB")
    assert growth < 256 * 1024


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_wrong_guid_is_refused_with_a_log_message(exported_fmus, key):
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path, unzip = exported_fmus[key]
    md = read_model_description(path)
    messages = []
    cls = FMU2Slave if key == "fmi2" else FMU3Slave
    s = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzip, modelIdentifier="arm2")
    if key == "fmi2":
        from fmpy.fmi2 import (calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, st, cat, msg: messages.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        with pytest.raises(Exception, match="instantiate"):
            s.instantiate(callbacks=cb)
    else:
        with pytest.raises(Exception, match="instantiate"):
            s.instantiate(logMessage=lambda env, st, cat, msg: messages.append(msg.decode()))
    s.freeLibrary()
    assert md.guid != s.guid and any("does not match" in m for m in messages)


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_instances_stepping_in_parallel_threads_match_sequential_runs(exported_fmus, key):
    """ctypes releases the GIL during FMU calls, so two threads really run the C code at once;
    results equal the sequential runs bit for bit (no shared mutable state in the binary)."""
    import threading

    path, unzip = exported_fmus[key]
    t = np.round(np.arange(0, 301) * H_COMM, 12)

    def run(damping, out, slot):
        s = M.Slave(path, unzip, f"thread{slot}")
        s.init(values={"damping": damping})
        out[slot] = M.run_open_loop(s, t, H_COMM)[0]
        s.close()

    sequential, parallel = {}, {}
    for i, d in enumerate((0.1, 0.9)):
        run(d, sequential, i)
    threads = [threading.Thread(target=run, args=(d, parallel, i)) for i, d in enumerate((0.1, 0.9))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert np.array_equal(parallel[0], sequential[0]) and np.array_equal(parallel[1], sequential[1])
    assert not np.array_equal(sequential[0], sequential[1])

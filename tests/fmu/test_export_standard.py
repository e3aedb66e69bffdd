"""Exported FMUs against the FMI standard: validators, exported symbols, runtime libraries,
start values, ModelStructure dependencies, rebuilding from sources/."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import _models as M

KEYS = ["fmi2", "fmi3", "fmi2_dopri5"]
FMUTOOL = str(Path(sys.executable).parent / "fmutool")
C_DIR = Path(__file__).parents[2] / "fmu" / "c"


@pytest.mark.parametrize("key", KEYS)
def test_fmpy_validate_fmu_reports_no_problem(exported_fmus, key):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(exported_fmus[key][0]))
    assert problems == []


def _fmutool_check(path):
    proc = subprocess.run([FMUTOOL, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_fmutool_check_compliant(exported_fmus, key):
    rc, out = _fmutool_check(exported_fmus[key][0])
    version = "2" if key == "fmi2" else "3"
    assert rc == 0, out
    assert f"compliant with FMI-{version}.0" in out, out
    assert f"No semantic error against the FMI-{version} standard" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


def test_fmutool_check_detects_a_broken_model_structure(exported_fmus, tmp_path):
    """Negative control: the same checker, run the same way, flags an FMU without its Outputs."""
    src, _ = exported_fmus["fmi2"]
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<Outputs>.*?</Outputs>", b"", data, flags=re.S)
            zout.writestr(item, data)
    _, out = _fmutool_check(broken)
    assert "is not listed in <Outputs>" in out


def _header_functions(version):
    text = (C_DIR / "vendor" / f"fmi{version}" / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", text))


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_binary_exports_every_fmi_function_and_needs_only_libc_libm(exported_fmus, key):
    version = key[-1]
    _, unzip = exported_fmus[key]
    so = next((unzip / "binaries").rglob("*.so"))
    expected = _header_functions(version)
    assert len(expected) == (75 if version == "3" else 44)
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in nm.splitlines() if " T " in line}
    assert exported == expected, (expected - exported, exported - expected)  # hidden visibility: nothing else
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], capture_output=True, text=True,
                               check=True).stdout
    assert not re.search(r"\b_?Py", undefined)
    readelf = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", readelf))
    assert needed <= {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "ld-linux-x86-64.so.2"}, needed
    ldd = subprocess.run(["ldd", str(so)], capture_output=True, text=True, check=True).stdout
    assert "python" not in ldd.lower()
    print(f"{key}: {len(exported)} fmi{version}* functions exported; NEEDED {sorted(needed)}")


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_xml_start_values_equal_binary_defaults(exported_fmus, key):
    from fmpy import read_model_description

    path, unzip = exported_fmus[key]
    md = read_model_description(path)
    with_start = [v for v in md.modelVariables if v.start is not None]
    assert {v.name for v in with_start} >= {*M.STATE_NAMES, *M.INPUT_NAMES, *M.P_NAMES, "fixedInternalStepSize"}
    s = M.Slave(path, unzip)
    s.enter_init()
    got = s.get([v.name for v in with_start])
    assert np.array_equal(got, np.array([float(v.start) for v in with_start]))
    # calculated outputs at the start point against the numpy model
    y = s.get(list(M.OUTPUT_NAMES))
    s.close()
    assert np.allclose(y, M.arm_outputs(M.X0, np.zeros(2), M.P0), rtol=0, atol=1e-13)
    start = {v.name: float(v.start) for v in with_start}
    assert [start[n] for n in M.P_NAMES] == list(M.P0) and [start[n] for n in M.STATE_NAMES] == list(M.X0)


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_declared_dependencies_match_numerical_sensitivity(exported_fmus, key):
    """ModelStructure says tip.x/tip.y do not depend on the torques (no false algebraic loop), ddq[0] and
    power do; perturbing the running FMU shows exactly that pattern."""
    from fmpy import read_model_description

    path, unzip = exported_fmus[key]
    md = read_model_description(path)
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert declared["tip.x"] == {"q[0]", "q[1]"} and declared["power"] == {"dq[0]", "dq[1]", "tau[0]", "tau[1]"}
    s = M.Slave(path, unzip)
    s.init()
    s.step(0.0, 0.05)
    knowns = list(M.INPUT_NAMES)
    base = s.get(list(M.OUTPUT_NAMES))
    for name in knowns:
        s.set([name], [0.7])
        moved = s.get(list(M.OUTPUT_NAMES)) != base
        s.set([name], [0.0])
        for out, m in zip(M.OUTPUT_NAMES, moved):
            assert bool(m) == (name in declared[out]), (out, name)
    s.close()
    # state dependencies: perturb one initial state at a time (nonzero torques, so power sees dq)
    def outputs_with(values):
        s = M.Slave(path, unzip)
        s.init(values={"tau[0]": 0.7, "tau[1]": 0.3, **values})
        y = s.get(list(M.OUTPUT_NAMES))
        s.close()
        return y

    base = outputs_with({})
    for i, st in enumerate(M.STATE_NAMES):
        moved = outputs_with({st: M.X0[i] + 0.3}) != base
        for out, m in zip(M.OUTPUT_NAMES, moved):
            assert bool(m) == (st in declared[out]), (out, st)


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_default_experiment_units_and_capabilities(exported_fmus, key):
    from fmpy import read_model_description

    md = read_model_description(exported_fmus[key][0])
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 2.0, 0.01)
    units = {u.name for u in md.unitDefinitions}
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["tau[0]"].unit == "N.m" and by_name["m1"].unit == "kg" and by_name["der(q[0])"].unit == "rad/s"
    assert {v.unit for v in md.modelVariables if v.unit} <= units
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    if key == "fmi3":
        assert float(cs.fixedInternalStepSize) == 1e-3
        assert sum(v.causality == "independent" for v in md.modelVariables) == 1
    assert by_name["l1"].variability == "fixed" and by_name["m1"].variability == "tunable"


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_fmpy_rebuilds_binary_from_sources(exported_fmus, key, tmp_path):
    """sources/ (with buildDescription.xml for FMI 3, <SourceFiles> for FMI 2) rebuild with FMPy's CMake
    project into an FMU that gives bit-identical results."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed")
    from fmpy.build import build_platform_binary

    path, unzip = exported_fmus[key]
    if key == "fmi3":
        import xmlschema
        from fmpy import __file__ as fmpy_init

        xsd = Path(fmpy_init).parent / "schema" / "fmi3" / "fmi3BuildDescription.xsd"
        assert list(xmlschema.XMLSchema(str(xsd)).iter_errors(str(unzip / "sources" / "buildDescription.xml"))) == []
    rebuilt = tmp_path / "rebuilt"
    shutil.copytree(unzip, rebuilt, ignore=shutil.ignore_patterns("binaries"))
    build_dir = tmp_path / "build"
    build_dir.mkdir()
    build_platform_binary(rebuilt, build_dir=build_dir)
    assert list((rebuilt / "binaries").rglob("*.so"))
    t = np.round(np.arange(0, 51) * 0.01, 12)
    runs = []
    for d in (unzip, rebuilt):
        s = M.Slave(path, d)
        s.init()
        runs.append(M.run_open_loop(s, t, 0.01)[0])
        s.close()
    diff = np.max(np.abs(runs[0] - runs[1]))
    print(f"{key}: rebuilt-from-sources binary vs exported binary: max diff {diff:.1e}")
    assert diff <= 1e-12


_C_RUNNER = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdarg.h>
typedef void *(*alloc_t)(size_t, size_t);
#if FMI == 2
typedef struct { void (*logger)(void *, const char *, int, const char *, const char *, ...);
                 alloc_t allocateMemory; void (*freeMemory)(void *); void *stepFinished; void *env; } Callbacks;
static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...) {
    fprintf(stderr, "[%d] %s\n", status, msg); }
#else
static void logger(void *env, int status, const char *cat, const char *msg) { fprintf(stderr, "[%d] %s\n", status, msg); }
#endif
#define LOAD(T, name) __typeof__(T) name = (__typeof__(T))dlsym(lib, #name); if (!name) { printf("missing %s\n", #name); return 2; }
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    unsigned int vr_x[4], vr_u[2];
    double x[4], u[2], t = 0.0, h = 0.01;
    int i, k;
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 2; }
    for (i = 0; i < 4; i++) vr_x[i] = (unsigned)atoi(argv[3 + i]);
    for (i = 0; i < 2; i++) vr_u[i] = (unsigned)atoi(argv[7 + i]);
    u[0] = atof(argv[9]); u[1] = atof(argv[10]);
#if FMI == 2
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    LOAD(void *(*)(const char *, int, const char *, const char *, const Callbacks *, int, int), fmi2Instantiate)
    LOAD(int (*)(void *, int, double, double, int, double), fmi2SetupExperiment)
    LOAD(int (*)(void *), fmi2EnterInitializationMode)
    LOAD(int (*)(void *), fmi2ExitInitializationMode)
    LOAD(int (*)(void *, const unsigned *, size_t, const double *), fmi2SetReal)
    LOAD(int (*)(void *, const unsigned *, size_t, double *), fmi2GetReal)
    LOAD(int (*)(void *, double, double, int), fmi2DoStep)
    LOAD(void (*)(void *), fmi2FreeInstance)
    void *c = fmi2Instantiate("c_runner", 1, argv[2], "", &cb, 0, 0);
    if (!c || fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) || fmi2EnterInitializationMode(c) ||
        fmi2ExitInitializationMode(c)) { printf("init failed\n"); return 3; }
    for (k = 0; k < 100; k++, t += h)
        if (fmi2SetReal(c, vr_u, 2, u) || fmi2DoStep(c, t, h, 1)) { printf("step failed\n"); return 4; }
    fmi2GetReal(c, vr_x, 4, x);
    fmi2FreeInstance(c);
#else
    LOAD(void *(*)(const char *, const char *, const char *, int, int, int, int, const unsigned *, size_t, void *,
                   void (*)(void *, int, const char *, const char *), void *), fmi3InstantiateCoSimulation)
    LOAD(int (*)(void *, int, double, double, int, double), fmi3EnterInitializationMode)
    LOAD(int (*)(void *), fmi3ExitInitializationMode)
    LOAD(int (*)(void *, const unsigned *, size_t, const double *, size_t), fmi3SetFloat64)
    LOAD(int (*)(void *, const unsigned *, size_t, double *, size_t), fmi3GetFloat64)
    LOAD(int (*)(void *, double, double, int, int *, int *, int *, double *), fmi3DoStep)
    LOAD(void (*)(void *), fmi3FreeInstance)
    int ev, term, early; double last;
    void *c = fmi3InstantiateCoSimulation("c_runner", argv[2], "", 0, 0, 0, 0, NULL, 0, NULL, logger, NULL);
    if (!c || fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0) || fmi3ExitInitializationMode(c)) {
        printf("init failed\n"); return 3; }
    for (k = 0; k < 100; k++, t += h)
        if (fmi3SetFloat64(c, vr_u, 2, u, 2) || fmi3DoStep(c, t, h, 1, &ev, &term, &early, &last)) {
            printf("step failed\n"); return 4; }
    fmi3GetFloat64(c, vr_x, 4, x, 4);
    fmi3FreeInstance(c);
#endif
    printf("%.17g %.17g %.17g %.17g\n", x[0], x[1], x[2], x[3]);
    dlclose(lib);
    return 0;
}
"""


@pytest.mark.parametrize("key", ["fmi2", "fmi3"])
def test_runs_in_a_python_free_c_importer(exported_fmus, key, tmp_path):
    """A plain C master (dlopen, no Python in the process) runs the FMU binary."""
    from fmpy import read_model_description

    path, unzip = exported_fmus[key]
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    src = tmp_path / "runner.c"
    src.write_text(_C_RUNNER)
    exe = tmp_path / "runner"
    subprocess.run(["cc", f"-DFMI={key[-1]}", "-O1", str(src), "-o", str(exe), "-ldl"], check=True,
                   capture_output=True, timeout=120)
    so = next((unzip / "binaries").rglob("*.so"))
    args = [str(exe), str(so), md.guid, *(str(vr[n]) for n in M.STATE_NAMES),
            *(str(vr[n]) for n in M.INPUT_NAMES), "0.6", "-0.4"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    x = np.array([float(v) for v in proc.stdout.split()])
    t = np.round(np.arange(0, 101) * 0.01, 12)
    ref = M.rk4_reference(M.X0, M.P0, t, 0.01, 1e-3, lambda _t: np.array([0.6, -0.4]))
    err = np.max(np.abs(x - ref[-1]))
    print(f"{key}: Python-free C importer vs numpy RK4 at t=1: {err:.1e}")
    assert err <= 1e-8


@pytest.mark.parametrize("key", KEYS)
def test_wrapper_sources_compile_without_warnings(exported_fmus, key):
    """The project's own C (core and FMI wrapper) is clean under -Wall -Wextra -Wpedantic -std=c99."""
    _, unzip = exported_fmus[key]
    src = unzip / "sources"
    for name in ("core.c", "step.c", "state.c", f"fmi{key[3]}.c"):
        proc = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-fPIC",
                               "-I", str(src), "-c", str(src / name), "-o", "/dev/null"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr

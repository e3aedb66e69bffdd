"""Test FMUs for the FMU importer, all made at test time from registry packages or our own code.

* :func:`build_c_me2` -- a hand-written FMI 2.0 model-exchange FMU compiled with gcc and FMPy's
  headers: ``"bb"`` a bouncing ball (state event), ``"sq"`` a first-order lag driven by a square
  wave with time events and a direct-feedthrough output.
* :func:`build_pythonfmu_cs2` -- a Python-backed FMI 2.0 co-simulation FMU from pythonfmu
  (exact exponential step of a first-order lag).
* :func:`build_casadi_me3` -- a native FMI 3.0 model-exchange FMU from ``casadi.DaeBuilder``.
* :func:`build_c_cs3` -- a hand-written FMI 3.0 co-simulation FMU with array variables
  (``<Dimension>``), compiled with gcc.
* :func:`build_c_stair` -- a hand-written FMI 2.0 / 3.0 co-simulation FMU that terminates itself at 9 s
  (like the Reference FMU ``Stair``).
* :func:`build_exported_arm` -- the export tests' two-link arm through :func:`fmu.export_fmu` (FMI 2/3 CS).
* :func:`build_c_discrete_inputs` -- a hand-written FMI 2.0 / 3.0 model-exchange FMU with discrete Real and
  Integer inputs that refuses them in continuous-time mode (like the Reference FMU ``Feedthrough``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

FMPY_HEADERS = Path(__import__("fmpy").__file__).parent / "c-code"

C_SOURCE = r"""/* A small hand-written FMI 2.0 model-exchange FMU (test model of the FMU importer).
 * MODEL_BB: bouncing ball, h' = v, v' = -g; event indicator h; at h <= 0 with v < 0: v = -e v.
 * MODEL_SQ: x' = -k x + s + u, y = x + d u; s toggles 0/1 at t = t0 + T, t0 + 2T, ... (time events).
 * Parameter checks at exitInitializationMode return fmi2Error with a log message (g <= 0, k < 0). */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#ifdef MODEL_BB
#define NR 7   /* 0 h, 1 der(h), 2 v, 3 der(v), 4 g, 5 e, 6 h0 */
#define NX 2
#define NZ 1
static const double R0[NR] = {1.0, 0.0, 0.0, -9.81, 9.81, 0.8, 1.0};
#else
#define NR 8   /* 0 x, 1 der(x), 2 u, 3 y, 4 k, 5 d, 6 T, 7 x0 */
#define NX 1
#define NZ 0
static const double R0[NR] = {0.0, 0.0, 0.0, 0.0, 2.0, 0.5, 0.25, 0.0};
#endif

typedef struct {
    double r[NR];
    double time;
    double s;          /* discrete state of MODEL_SQ */
    double next;       /* its next time event */
    int n_events;
    int initialized;
} State;

typedef struct {
    State st;
    const fmi2CallbackFunctions *cb;
    char name[64];
} Comp;

static void logmsg(Comp *c, fmi2Status status, const char *msg) {
    if (c->cb && c->cb->logger) c->cb->logger(c->cb->componentEnvironment, c->name, status, "logStatusError", "%s", msg);
}

static void compute(Comp *c) {
    double *r = c->st.r;
#ifdef MODEL_BB
    r[1] = r[2];
    r[3] = -r[4];
#else
    r[1] = -r[4] * r[0] + c->st.s + r[2];
    r[3] = r[0] + r[5] * r[2];
#endif
}

static int state_vr[NX] =
#ifdef MODEL_BB
    {0, 2};
#else
    {0};
#endif

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Comp *c = (Comp *)calloc(1, sizeof(Comp));
    if (!c) return NULL;
    c->cb = cb;
    strncpy(c->name, name ? name : "", sizeof(c->name) - 1);
    if (type != fmi2ModelExchange) { logmsg(c, fmi2Error, "only model exchange is supported"); free(c); return NULL; }
    memcpy(c->st.r, R0, sizeof(R0));
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1) {
    ((Comp *)c)->st.time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component cc) {
    Comp *c = (Comp *)cc;
#ifdef MODEL_BB
    if (!(c->st.r[4] > 0)) { logmsg(c, fmi2Error, "parameter g must be > 0"); return fmi2Error; }
    c->st.r[0] = c->st.r[6];
#else
    if (c->st.r[4] < 0) { logmsg(c, fmi2Error, "parameter k must be >= 0"); return fmi2Error; }
    c->st.r[0] = c->st.r[7];
    c->st.s = 0.0;
    c->st.next = c->st.time + c->st.r[6];
#endif
    c->st.initialized = 1;
    compute(c);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component cc) {
    Comp *c = (Comp *)cc;
    memset(&c->st, 0, sizeof(State));
    memcpy(c->st.r, R0, sizeof(R0));
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component cc, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Comp *c = (Comp *)cc;
    compute(c);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) { logmsg(c, fmi2Error, "bad value reference"); return fmi2Error; }
        v[i] = c->st.r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component cc, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Comp *c = (Comp *)cc;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) { logmsg(c, fmi2Error, "bad value reference"); return fmi2Error; }
        c->st.r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {  /* Integer 0: the number of events so far */
        if (vr[i] != 0) return fmi2Error;
        v[i] = ((Comp *)c)->st.n_events;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }

fmi2Status fmi2GetFMUstate(fmi2Component cc, fmi2FMUstate *s) {
    State *p = (State *)malloc(sizeof(State));
    if (!p) return fmi2Error;
    memcpy(p, &((Comp *)cc)->st, sizeof(State));
    *s = p;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component cc, fmi2FMUstate s) { memcpy(&((Comp *)cc)->st, s, sizeof(State)); return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { free(*s); *s = NULL; return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) { *size = sizeof(State); return fmi2OK; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    if (size != sizeof(State)) return fmi2Error;
    memcpy(b, s, size);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    if (size != sizeof(State)) { logmsg((Comp *)c, fmi2Error, "serialized state has the wrong size"); return fmi2Error; }
    State *p = (State *)malloc(sizeof(State));
    if (!p) return fmi2Error;
    memcpy(p, b, size);
    *s = p;
    return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }

fmi2Status fmi2EnterEventMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component cc, fmi2EventInfo *info) {
    Comp *c = (Comp *)cc;
    double *r = c->st.r;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
#ifdef MODEL_BB
    if (r[0] <= 0 && r[2] < 0) {
        r[0] = DBL_MIN;  /* as the Reference BouncingBall: leave the ball just above the floor */
        r[2] = -r[5] * r[2];
        c->st.n_events++;
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
#else
    /* the square wave toggles at each time event; s and the next event time are internal discrete
       states (restored only through the FMU state) */
    if (c->st.time >= c->st.next - 1e-9) {
        c->st.s = 1.0 - c->st.s;
        c->st.next += r[6];
        c->st.n_events++;
    }
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = c->st.next;
#endif
    compute(c);
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enter, fmi2Boolean *term) {
    *enter = fmi2False;
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Comp *)c)->st.time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component cc, const fmi2Real x[], size_t nx) {
    Comp *c = (Comp *)cc;
    if (nx != NX) { logmsg(c, fmi2Error, "wrong number of states"); return fmi2Error; }
    for (size_t i = 0; i < nx; i++) c->st.r[state_vr[i]] = x[i];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component cc, fmi2Real dx[], size_t nx) {
    Comp *c = (Comp *)cc;
    compute(c);
    for (size_t i = 0; i < nx; i++) dx[i] = c->st.r[state_vr[i] + 1];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component cc, fmi2Real z[], size_t nz) {
#ifdef MODEL_BB
    if (nz > 0) z[0] = ((Comp *)cc)->st.r[0];
#endif
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component cc, fmi2Real x[], size_t nx) {
    Comp *c = (Comp *)cc;
    for (size_t i = 0; i < nx; i++) x[i] = c->st.r[state_vr[i]];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}

/* co-simulation functions: not supported by this model-exchange-only FMU */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Error; }
"""

_BB_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="bb" guid="{bb-test-guid}" numberOfEventIndicators="1"
    generationTool="bfnn-cosim tests" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="bb" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
      completedIntegratorStepNotNeeded="true"/>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="h" valueReference="0" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="1" causality="local" variability="continuous" initial="calculated"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="3" causality="local" variability="continuous" initial="calculated"><Real derivative="3"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="4" causality="parameter" variability="fixed" initial="exact"><Real start="9.81"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="5" causality="parameter" variability="tunable" initial="exact"><Real start="0.8"/></ScalarVariable>
    <ScalarVariable name="h0" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies="1"/><Unknown index="3" dependencies="3"/><Unknown index="8" dependencies=""/></Outputs>
    <Derivatives><Unknown index="2" dependencies="3"/><Unknown index="4" dependencies=""/></Derivatives>
    <InitialUnknowns><Unknown index="1" dependencies="7"/><Unknown index="2" dependencies=""/><Unknown index="4" dependencies="5"/><Unknown index="8" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

_SQ_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="sq" guid="{sq-test-guid}" numberOfEventIndicators="0"
    generationTool="bfnn-cosim tests" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="sq" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
      completedIntegratorStepNotNeeded="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous" initial="calculated"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="4" causality="parameter" variability="tunable" initial="exact"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="5" causality="parameter" variability="tunable" initial="exact"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="T" valueReference="6" causality="parameter" variability="fixed" initial="exact"><Real start="0.25"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="7" causality="parameter" variability="fixed" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies="1 3"/></Outputs>
    <Derivatives><Unknown index="2" dependencies="1 3"/></Derivatives>
    <InitialUnknowns><Unknown index="1" dependencies="8"/><Unknown index="2" dependencies="3 5 8"/><Unknown index="4" dependencies="3 6 8"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _zip_dir(src: Path, fmu: Path) -> Path:
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(src.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(src).as_posix())
    return fmu


def build_c_me2(kind: str, out_dir: Path) -> Path:
    """Compile the hand-written FMI 2.0 ME model ``kind`` ("bb" or "sq") into ``out_dir/<kind>.fmu``."""
    out_dir = Path(out_dir)
    root = out_dir / f"{kind}_src"
    (root / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    (root / "sources").mkdir(exist_ok=True)
    (root / "modelDescription.xml").write_text(_BB_XML if kind == "bb" else _SQ_XML)
    source = root / "sources" / "model.c"
    source.write_text(C_SOURCE)
    cmd = ["gcc", "-std=c99", "-O2", "-fPIC", "-shared", f"-DMODEL_{kind.upper()}", "-I", str(FMPY_HEADERS),
           str(source), "-o", str(root / "binaries" / "linux64" / f"{kind}.so"), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _zip_dir(root, out_dir / f"{kind}.fmu")


_PYTHONFMU_SCRIPT = '''
import math
from pythonfmu import Fmi2Causality, Fmi2Variability, Fmi2Slave, Real


class PyLag(Fmi2Slave):
    """x' = -a x + b u (u held over a step), y = x; each doStep is the exact exponential solution."""

    author = "bfnn-cosim tests"
    description = "first-order lag, exact steps"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a = 2.0
        self.b = 3.0
        self.x0 = 0.5
        self.u = 0.0
        self.y = 0.5
        self.register_variable(Real("a", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("b", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.x0

    def do_step(self, current_time, step_size):
        e = math.exp(-self.a * step_size)
        self.y = e * self.y + (1.0 - e) * self.b / self.a * self.u
        return True
'''


def build_pythonfmu_cs2(out_dir: Path) -> Path:
    """``pythonfmu build`` of a first-order lag with exact steps -> ``out_dir/PyLag.fmu`` (FMI 2.0 CS)."""
    out_dir = Path(out_dir)
    script = out_dir / "PyLag.py"
    script.write_text(_PYTHONFMU_SCRIPT)
    exe = Path(sys.executable).with_name("pythonfmu")
    subprocess.run([str(exe), "build", "-f", str(script), "-d", str(out_dir)], check=True, capture_output=True,
                   text=True)
    return out_dir / "PyLag.fmu"


def build_casadi_me3(out_dir: Path) -> Path:
    """``casadi.DaeBuilder.export_fmu`` of x' = -a x + u, ys = x, yf = x + d u, compiled -> FMI 3.0 ME."""
    import casadi as ca

    out_dir = Path(out_dir)
    root = out_dir / "lagme_src"
    root.mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        dae = ca.DaeBuilder("lagme")
        a = dae.add("a", "parameter", "tunable", dict(start=2.0))
        d = dae.add("d", "parameter", "tunable", dict(start=0.5))
        x = dae.add("x", dict(start=0.5))
        u = dae.add("u", "input", dict(start=0.0))
        dae.eq(dae.der(x), -a * x + u)
        ys = dae.add("ys", "output")
        dae.eq(ys, x)
        yf = dae.add("yf", "output")
        dae.eq(yf, x + d * u)
        files = dae.export_fmu()
    finally:
        os.chdir(cwd)
    (root / "sources").mkdir(exist_ok=True)
    for name, rel in files.items():
        dest = root / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        if (root / name).resolve() != dest.resolve():
            shutil.move(str(root / name), dest)
    lib = root / "binaries" / "x86_64-linux" / "lagme.so"
    lib.parent.mkdir(parents=True, exist_ok=True)
    cmd = ["gcc", "-O2", "-fPIC", "-shared", "-I", str(FMPY_HEADERS), "-I", str(root / "sources"),
           str(root / "sources" / "lagme.c"), str(root / "sources" / "lagme_wrap.c"), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _zip_dir(root, out_dir / "lagme.fmu")


C3_SOURCE = r"""/* A small hand-written FMI 3.0 co-simulation FMU with array variables (test model of the FMU importer).
 * x' = -a .* x + b u (u held over a step; each doStep is exact), y = x; u, y, a, x0 have <Dimension start="3"/>. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

#define N 3
typedef struct { double u[N], x[N], a[N], x0[N], b, time; } State;
typedef struct { State st; fmi3LogMessageCallback log; fmi3InstanceEnvironment env; } Comp;
static const State S0 = {{0, 0, 0}, {0, 0, 0}, {1, 2, 3}, {0.5, -0.5, 1}, 1.0, 0.0};

static double *var(Comp *c, fmi3ValueReference vr, size_t *n) {
    *n = N;
    switch (vr) {
    case 1: return c->st.u;
    case 2: return c->st.x;
    case 3: return c->st.a;
    case 4: return c->st.x0;
    case 5: *n = 1; return &c->st.b;
    case 0: *n = 1; return &c->st.time;
    default: return NULL;
    }
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    Comp *c = (Comp *)calloc(1, sizeof(Comp));
    if (!c) return NULL;
    c->st = S0;
    c->log = log;
    c->env = env;
    return c;
}
void fmi3FreeInstance(fmi3Instance i) { free(i); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDef, fmi3Float64 t1) {
    ((Comp *)i)->st.time = t0;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    Comp *c = (Comp *)i;
    for (int k = 0; k < N; k++) {
        if (!(c->st.a[k] > 0)) {
            if (c->log) c->log(c->env, fmi3Error, "logStatusError", "every element of a must be > 0");
            return fmi3Error;
        }
    }
    memcpy(c->st.x, c->st.x0, sizeof(c->st.x));
    return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { ((Comp *)i)->st = S0; return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    size_t k = 0, n;
    for (size_t j = 0; j < nvr; j++) {
        double *p = var((Comp *)i, vr[j], &n);
        if (!p || k + n > nv) return fmi3Error;
        memcpy(v + k, p, n * sizeof(double));
        k += n;
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    size_t k = 0, n;
    for (size_t j = 0; j < nvr; j++) {
        double *p = var((Comp *)i, vr[j], &n);
        if (!p || vr[j] == 0 || k + n > nv) return fmi3Error;
        memcpy(p, v + k, n * sizeof(double));
        k += n;
    }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean *event,
                      fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last) {
    State *s = &((Comp *)i)->st;
    for (int k = 0; k < N; k++) {
        double e = exp(-s->a[k] * h);
        s->x[k] = e * s->x[k] + (1.0 - e) * s->b * s->u[k] / s->a[k];
    }
    s->time = t + h;
    *event = fmi3False;
    *term = fmi3False;
    *early = fmi3False;
    *last = t + h;
    return fmi3OK;
}
fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *st) {
    State *p = (State *)malloc(sizeof(State));
    if (!p) return fmi3Error;
    *p = ((Comp *)i)->st;
    *st = p;
    return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState st) { ((Comp *)i)->st = *(State *)st; return fmi3OK; }
fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *st) { free(*st); *st = NULL; return fmi3OK; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance i, fmi3FMUState st, size_t *size) { *size = sizeof(State); return fmi3OK; }
fmi3Status fmi3SerializeFMUState(fmi3Instance i, fmi3FMUState st, fmi3Byte b[], size_t size) {
    if (size != sizeof(State)) return fmi3Error;
    memcpy(b, st, size);
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance i, const fmi3Byte b[], size_t size, fmi3FMUState *st) {
    if (size != sizeof(State)) return fmi3Error;
    State *p = (State *)malloc(sizeof(State));
    if (!p) return fmi3Error;
    memcpy(p, b, size);
    *st = p;
    return fmi3OK;
}
"""

_C3_DONE = {"fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
            "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset",
            "fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep", "fmi3GetFMUState", "fmi3SetFMUState",
            "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState"}

_VEC3_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="vec3" instantiationToken="{vec3-test-token}"
    generationTool="bfnn-cosim tests" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="vec3" canGetAndSetFMUState="true" canSerializeFMUState="true"
      canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.05"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0 0 0"><Dimension start="3"/></Float64>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Dimension start="3"/></Float64>
    <Float64 name="a" valueReference="3" causality="parameter" variability="tunable" start="1 2 3"><Dimension start="3"/></Float64>
    <Float64 name="x0" valueReference="4" causality="parameter" variability="fixed" start="0.5 -0.5 1"><Dimension start="3"/></Float64>
    <Float64 name="b" valueReference="5" causality="parameter" variability="tunable" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="4"/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_c_cs3(out_dir: Path) -> Path:
    """Compile the hand-written FMI 3.0 CS model with array variables into ``out_dir/vec3.fmu``.

    FMPy loads every ``fmi3*`` function, so the ones the model does not support are generated
    from FMPy's ``fmi3FunctionTypes.h`` as stubs returning ``fmi3Error`` (or no instance).
    """
    import re

    out_dir = Path(out_dir)
    root = out_dir / "vec3_src"
    (root / "binaries" / "x86_64-linux").mkdir(parents=True, exist_ok=True)
    (root / "sources").mkdir(exist_ok=True)
    (root / "modelDescription.xml").write_text(_VEC3_XML)
    names = re.findall(r"typedef [A-Za-z0-9_ *]*?(fmi3[A-Za-z0-9]*)TYPE", (FMPY_HEADERS / "fmi3FunctionTypes.h").read_text())
    stubs = ["/* FMI 3 functions this test FMU does not support */"]
    for n in names:
        if n not in _C3_DONE:
            stubs.append(f"void *{n}() {{ return 0; }}" if n.startswith("fmi3Instantiate") else f"int {n}() {{ return 3; }}")
    (root / "sources" / "vec3.c").write_text(C3_SOURCE)
    (root / "sources" / "stubs.c").write_text("\n".join(stubs) + "\n")
    cmd = ["gcc", "-O2", "-fPIC", "-shared", "-I", str(FMPY_HEADERS), str(root / "sources" / "vec3.c"),
           str(root / "sources" / "stubs.c"), "-o", str(root / "binaries" / "x86_64-linux" / "vec3.so"), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _zip_dir(root, out_dir / "vec3.fmu")


STAIR_SOURCE = r"""/* A Stair-like co-simulation FMU that ends the simulation itself (test model of the FMU importer).
 * counter = 1 at t = 0, +1 at every whole second (time events inside doStep); when it reaches 10,
 * at t = 9 s, the FMU stops there: FMI 2 doStep returns fmi2Discard with fmi2Terminated true and
 * fmi2LastSuccessfulTime 9, FMI 3 doStep returns terminateSimulation with lastSuccessfulTime 9. */
#include <stdlib.h>
#include <string.h>
#ifdef FMI3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

typedef struct { double time, next; int counter, terminated; } State;
static const State S0 = {0.0, 1.0, 1, 0};

/* advance from the current time to t_end; 1 if the FMU terminated on the way */
static int advance(State *s, double t_end) {
    while (s->next <= t_end + 1e-9) {
        s->time = s->next;
        s->counter++;
        s->next += 1.0;
        if (s->counter >= 10) { s->terminated = 1; return 1; }
    }
    s->time = t_end;
    return 0;
}

#ifdef FMI3
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean early, const fmi3ValueReference req[], size_t nreq,
    fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback upd) {
    State *s = (State *)malloc(sizeof(State));
    if (s) *s = S0;
    return s;
}
void fmi3FreeInstance(fmi3Instance i) { free(i); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDef, fmi3Float64 t1) { ((State *)i)->time = t0; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { *(State *)i = S0; return fmi3OK; }
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) { if (vr[k] != 0) return fmi3Error; v[k] = ((State *)i)->time; }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) { if (vr[k] != 1) return fmi3Error; v[k] = ((State *)i)->counter; }
    return fmi3OK;
}
fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean *event,
                      fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last) {
    State *s = (State *)i;
    if (s->terminated) return fmi3Error;
    *term = advance(s, t + h) ? fmi3True : fmi3False;
    *event = fmi3False;
    *early = fmi3False;
    *last = s->time;
    return fmi3OK;
}
#else
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    State *s;
    if (type != fmi2CoSimulation) return NULL;
    s = (State *)malloc(sizeof(State));
    if (s) *s = S0;
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real t1) { ((State *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { *(State *)c = S0; return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 0) return fmi2Error; v[k] = ((State *)c)->time; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t k = 0; k < n; k++) { if (vr[k] != 1) return fmi2Error; v[k] = ((State *)c)->counter; }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    State *s = (State *)c;
    if (s->terminated) return fmi2Error;
    return advance(s, t + h) ? fmi2Discard : fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Discard;
    *v = ((State *)c)->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((State *)c)->time;
    return fmi2OK;
}
#endif
"""

_STAIR_DONE = {"fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
               "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
               "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2DoStep", "fmi2GetBooleanStatus", "fmi2GetRealStatus",
               "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
               "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset",
               "fmi3GetFloat64", "fmi3GetInt32", "fmi3DoStep"}

_STAIR2_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="stair" guid="{stair2-test-guid}" generationTool="bfnn-cosim tests"
    variableNamingConvention="structured">
  <CoSimulation modelIdentifier="stair2" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="counter" valueReference="1" causality="output" variability="discrete" initial="exact"><Integer start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2"/></Outputs>
    <InitialUnknowns><Unknown index="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

_STAIR3_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="stair" instantiationToken="{stair3-test-token}"
    generationTool="bfnn-cosim tests" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="stair3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Int32 name="counter" valueReference="1" causality="output" variability="discrete" initial="exact" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
"""


def _stubs(version: int, done: set[str]) -> str:
    """C stubs returning an error (or no instance) for every FMI function of ``version`` not in ``done``
    (FMPy loads every function of the interface)."""
    import re

    header = (FMPY_HEADERS / f"fmi{version}FunctionTypes.h").read_text()
    lines = [f"/* FMI {version} functions this test FMU does not support */"]
    for n in re.findall(rf"typedef [A-Za-z0-9_ *]*?(fmi{version}[A-Za-z0-9]*)TYPE", header):
        if n not in done:
            lines.append(f"void *{n}() {{ return 0; }}" if "Instantiate" in n else f"int {n}() {{ return 3; }}")
    return "\n".join(lines) + "\n"


def build_c_stair(out_dir: Path, fmi_version: int) -> Path:
    """Compile the Stair-like FMU (FMI 2 or 3 CS, terminates at 9 s) into ``out_dir/stair<v>.fmu``."""
    out_dir = Path(out_dir)
    ident = f"stair{fmi_version}"
    root = out_dir / f"{ident}_src"
    plat = "linux64" if fmi_version == 2 else "x86_64-linux"
    (root / "binaries" / plat).mkdir(parents=True, exist_ok=True)
    (root / "sources").mkdir(exist_ok=True)
    (root / "modelDescription.xml").write_text(_STAIR2_XML if fmi_version == 2 else _STAIR3_XML)
    (root / "sources" / "stair.c").write_text(STAIR_SOURCE)
    (root / "sources" / "stubs.c").write_text(_stubs(fmi_version, _STAIR_DONE))
    cmd = ["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-I", str(FMPY_HEADERS)]
    cmd += ["-DFMI3"] if fmi_version == 3 else []
    cmd += [str(root / "sources" / "stair.c"), str(root / "sources" / "stubs.c"), "-o",
            str(root / "binaries" / plat / f"{ident}.so")]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _zip_dir(root, out_dir / f"{ident}.fmu")


def build_exported_arm(out_dir: Path, fmi_version: int) -> Path:
    """The two-link arm test model of the export tests, exported by :func:`fmu.export_fmu` (RK4, step 1e-3)."""
    import _models

    import fmu

    return fmu.export_fmu(_models.arm_model(), Path(out_dir) / f"arm_import_fmi{fmi_version}.fmu",
                          fmi_version=fmi_version, default_experiment=(0.0, 1.0, 0.01))


_BUILDERS = {
    "bb": lambda d: build_c_me2("bb", d),
    "sq": lambda d: build_c_me2("sq", d),
    "pylag": build_pythonfmu_cs2,
    "lagme3": build_casadi_me3,
    "arm2": lambda d: build_exported_arm(d, 2),
    "arm3": lambda d: build_exported_arm(d, 3),
    "vec3": build_c_cs3,
    "stair2": lambda d: build_c_stair(d, 2),
    "stair3": lambda d: build_c_stair(d, 3),
}
_CACHE: dict[str, Path] = {}


class FMUFactory:
    """Builds each test FMU once per test session, on first use (``factory["bb"]``)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def __getitem__(self, key: str) -> str:
        if key not in _CACHE:
            d = self.root / key
            d.mkdir(parents=True, exist_ok=True)
            _CACHE[key] = _BUILDERS[key](d)
        return str(_CACHE[key])


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> FMUFactory:
    """Test FMUs by key ("bb", "sq", "pylag", "lagme3", "arm2", "arm3", "vec3", "stair2", "stair3", "di2", "di3"), each built once per session
    (import this fixture into a test module: ``from _import_models import fmus``)."""
    return FMUFactory(tmp_path_factory.mktemp("import_fmus"))


DISCRETE_IN_SOURCE = r"""/* A model-exchange FMU with discrete inputs that keeps the standard's rule (test model of the FMU importer):
 * discrete-variability inputs (ud, Real; k, Integer) may be set in initialization and event mode only; in
 * continuous-time mode setting them is an Error with a log message, as in the Reference FMU Feedthrough.
 * x' = ud, yc = uc (continuous input, direct feedthrough), yd = ud, ko = k; x is an output. */
#include <stdlib.h>
#include <string.h>
#ifdef FMI3
#include "fmi3Functions.h"
#define OK fmi3OK
#define ERR fmi3Error
#else
#include "fmi2Functions.h"
#define OK fmi2OK
#define ERR fmi2Error
#endif

enum { INSTANTIATED, INIT, EVENT, CT };
enum { VR_X = 0, VR_DX = 1, VR_UC = 2, VR_UD = 3, VR_YC = 4, VR_YD = 5, VR_K = 7, VR_KO = 8 };
typedef struct {
    double time, x, uc, ud;
    int k, mode;
#ifdef FMI3
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
#else
    const fmi2CallbackFunctions *cb;
#endif
} State;

static void error(State *s, const char *msg) {
#ifdef FMI3
    if (s->log) s->log(s->env, fmi3Error, "logStatusError", msg);
#else
    if (s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, "di", fmi2Error, "logStatusError", "%s", msg);
#endif
}

static void reset(State *s) { s->time = 0.0; s->x = 0.0; s->uc = 0.0; s->ud = 0.0; s->k = 0; s->mode = INSTANTIATED; }

static int set_real(State *s, unsigned vr, double v) {
    if (vr == VR_UC) { s->uc = v; return OK; }
    if (vr == VR_UD) {
        if (s->mode == CT) { error(s, "ud is a discrete input: set it in event mode, not in continuous-time mode"); return ERR; }
        s->ud = v; return OK;
    }
    if (vr == VR_X && s->mode != CT) { s->x = v; return OK; }
    return ERR;
}

static int get_real(State *s, unsigned vr, double *v) {
    switch (vr) {
    case VR_X: *v = s->x; return OK;
    case VR_DX: *v = s->ud; return OK;
    case VR_UC: case VR_YC: *v = s->uc; return OK;
    case VR_UD: case VR_YD: *v = s->ud; return OK;
    }
    return ERR;
}

static int set_int(State *s, unsigned vr, int v) {
    if (vr != VR_K) return ERR;
    if (s->mode == CT) { error(s, "k is a discrete input: set it in event mode, not in continuous-time mode"); return ERR; }
    s->k = v; return OK;
}

static int get_int(State *s, unsigned vr, int *v) {
    if (vr == VR_K || vr == VR_KO) { *v = s->k; return OK; }
    return ERR;
}

#ifdef FMI3
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n, const fmi3String c[]) { return fmi3OK; }
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
    fmi3Boolean logging, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    State *s = (State *)calloc(1, sizeof(State));
    if (s) { reset(s); s->log = log; s->env = env; }
    return s;
}
void fmi3FreeInstance(fmi3Instance i) { free(i); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDef, fmi3Float64 t1) {
    State *s = (State *)i; s->time = t0; s->mode = INIT; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance i) { ((State *)i)->mode = EVENT; return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance i) { ((State *)i)->mode = EVENT; return fmi3OK; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i) { ((State *)i)->mode = CT; return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *need, fmi3Boolean *term, fmi3Boolean *nominals,
                                    fmi3Boolean *values, fmi3Boolean *defined, fmi3Float64 *next) {
    *need = fmi3False; *term = fmi3False; *nominals = fmi3False; *values = fmi3False; *defined = fmi3False;
    *next = 0.0; return fmi3OK;
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean noSet, fmi3Boolean *enter, fmi3Boolean *term) {
    *enter = fmi3False; *term = fmi3False; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance i) { reset((State *)i); return fmi3OK; }
fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 t) { ((State *)i)->time = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t n) { ((State *)i)->x = x[0]; return fmi3OK; }
fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n) { x[0] = ((State *)i)->x; return fmi3OK; }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 d[], size_t n) { d[0] = ((State *)i)->ud; return fmi3OK; }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 v[], size_t n) { v[0] = 1.0; return fmi3OK; }
fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 z[], size_t n) { return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *n) { *n = 1; return fmi3OK; }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) if (set_real((State *)i, vr[k], v[k]) != OK) return fmi3Error;
    return fmi3OK;
}
fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) if (get_real((State *)i, vr[k], &v[k]) != OK) return fmi3Error;
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) if (set_int((State *)i, vr[k], v[k]) != OK) return fmi3Error;
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[], size_t nv) {
    for (size_t k = 0; k < nvr; k++) if (get_int((State *)i, vr[k], &v[k]) != OK) return fmi3Error;
    return fmi3OK;
}
#else
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    State *s;
    if (type != fmi2ModelExchange) return NULL;
    s = (State *)calloc(1, sizeof(State));
    if (s) { reset(s); s->cb = cb; }
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real t1) { ((State *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((State *)c)->mode = INIT; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((State *)c)->mode = EVENT; return fmi2OK; }
fmi2Status fmi2EnterEventMode(fmi2Component c) { ((State *)c)->mode = EVENT; return fmi2OK; }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ((State *)c)->mode = CT; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    memset(e, 0, sizeof(*e)); return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enter, fmi2Boolean *term) {
    *enter = fmi2False; *term = fmi2False; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset((State *)c); return fmi2OK; }
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((State *)c)->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) { ((State *)c)->x = x[0]; return fmi2OK; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) { x[0] = ((State *)c)->x; return fmi2OK; }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real d[], size_t n) { d[0] = ((State *)c)->ud; return fmi2OK; }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real v[], size_t n) { v[0] = 1.0; return fmi2OK; }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) { return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    for (size_t k = 0; k < n; k++) if (set_real((State *)c, vr[k], v[k]) != OK) return fmi2Error;
    return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t k = 0; k < n; k++) if (get_real((State *)c, vr[k], &v[k]) != OK) return fmi2Error;
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t k = 0; k < n; k++) if (set_int((State *)c, vr[k], v[k]) != OK) return fmi2Error;
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t k = 0; k < n; k++) if (get_int((State *)c, vr[k], &v[k]) != OK) return fmi2Error;
    return fmi2OK;
}
#endif
"""

_DI_DONE = {"fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
            "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2EnterEventMode",
            "fmi2EnterContinuousTimeMode", "fmi2NewDiscreteStates", "fmi2CompletedIntegratorStep", "fmi2Terminate",
            "fmi2Reset", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetContinuousStates", "fmi2GetDerivatives",
            "fmi2GetNominalsOfContinuousStates", "fmi2GetEventIndicators", "fmi2SetReal", "fmi2GetReal",
            "fmi2SetInteger", "fmi2GetInteger",
            "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateModelExchange", "fmi3FreeInstance",
            "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3EnterEventMode",
            "fmi3EnterContinuousTimeMode", "fmi3UpdateDiscreteStates", "fmi3CompletedIntegratorStep", "fmi3Terminate",
            "fmi3Reset", "fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStates",
            "fmi3GetContinuousStateDerivatives", "fmi3GetNominalsOfContinuousStates", "fmi3GetEventIndicators",
            "fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfEventIndicators", "fmi3SetFloat64", "fmi3GetFloat64",
            "fmi3SetInt32", "fmi3GetInt32"}

_DI2_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="di" guid="{di2-test-guid}" generationTool="bfnn-cosim tests"
    variableNamingConvention="structured" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="di2" completedIntegratorStepNotNeeded="true"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="uc" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="ud" valueReference="3" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="yc" valueReference="4" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="yd" valueReference="5" causality="output" variability="discrete"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="7" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="ko" valueReference="8" causality="output" variability="discrete"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="5" dependencies="3"/>
      <Unknown index="6" dependencies="4"/>
      <Unknown index="8" dependencies="7"/>
    </Outputs>
    <Derivatives><Unknown index="2" dependencies="4"/></Derivatives>
  </ModelStructure>
</fmiModelDescription>
"""

_DI3_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="di" instantiationToken="{di3-test-token}"
    generationTool="bfnn-cosim tests" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="di3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="9" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="0" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="der(x)" valueReference="1" causality="local" variability="continuous" derivative="0"/>
    <Float64 name="uc" valueReference="2" causality="input" variability="continuous" start="0"/>
    <Float64 name="ud" valueReference="3" causality="input" variability="discrete" start="0"/>
    <Float64 name="yc" valueReference="4" causality="output" variability="continuous"/>
    <Float64 name="yd" valueReference="5" causality="output" variability="discrete"/>
    <Int32 name="k" valueReference="7" causality="input" start="0"/>
    <Int32 name="ko" valueReference="8" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0" dependencies=""/>
    <Output valueReference="4" dependencies="2"/>
    <Output valueReference="5" dependencies="3"/>
    <Output valueReference="8" dependencies="7"/>
    <ContinuousStateDerivative valueReference="1" dependencies="3"/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_c_discrete_inputs(out_dir: Path, fmi_version: int) -> Path:
    """Compile the discrete-input model-exchange FMU (FMI 2 or 3) into ``out_dir/di<v>.fmu``."""
    out_dir = Path(out_dir)
    ident = f"di{fmi_version}"
    root = out_dir / f"{ident}_src"
    plat = "linux64" if fmi_version == 2 else "x86_64-linux"
    (root / "binaries" / plat).mkdir(parents=True, exist_ok=True)
    (root / "sources").mkdir(exist_ok=True)
    (root / "modelDescription.xml").write_text(_DI2_XML if fmi_version == 2 else _DI3_XML)
    (root / "sources" / "di.c").write_text(DISCRETE_IN_SOURCE)
    (root / "sources" / "stubs.c").write_text(_stubs(fmi_version, _DI_DONE))
    cmd = ["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-I", str(FMPY_HEADERS)]
    cmd += ["-DFMI3"] if fmi_version == 3 else []
    cmd += [str(root / "sources" / "di.c"), str(root / "sources" / "stubs.c"), "-o",
            str(root / "binaries" / plat / f"{ident}.so")]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return _zip_dir(root, out_dir / f"{ident}.fmu")


_BUILDERS["di2"] = lambda d: build_c_discrete_inputs(d, 2)
_BUILDERS["di3"] = lambda d: build_c_discrete_inputs(d, 3)

/* bfnn-cosim FMI 2.0 co-simulation wrapper around core.c.
 *
 * Written and owned by the bfnn-cosim project. Every function of the FMI 2.0
 * interface is exported (importers such as FMPy resolve all of them); the
 * Model Exchange ones and the optional capabilities this FMU does not declare
 * return fmi2Error with a log message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

typedef struct {
    BfnnInstance core;
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

static void log_fmi2(void *wrapper, int status, const char *category, const char *message) {
    Fmi2Instance *w = (Fmi2Instance *)wrapper;
    if (w->callbacks.logger)
        w->callbacks.logger(w->callbacks.componentEnvironment, w->core.instance_name, (fmi2Status)status,
                            category, message);
}

static void *alloc_mem(Fmi2Instance *w, size_t size) {
    return w->callbacks.allocateMemory ? w->callbacks.allocateMemory(1, size) : calloc(1, size);
}

static void free_mem(Fmi2Instance *w, void *p) {
    if (!p) return;
    if (w->callbacks.freeMemory) w->callbacks.freeMemory(p);
    else free(p);
}

#define INSTANCE(c, fname, allowed)                                   \
    Fmi2Instance *w = (Fmi2Instance *)(c);                            \
    if (w == NULL) return fmi2Error;                                  \
    if (!bfnn_check_mode(&w->core, (allowed), fname)) return fmi2Error

#define NOT_SUPPORTED(c, fname, why)                                                              \
    do {                                                                                         \
        Fmi2Instance *w_ = (Fmi2Instance *)(c);                                                  \
        if (w_) bfnn_log(&w_->core, BFNN_ERROR, "logStatusError", fname " is not supported: " why); \
        return fmi2Error;                                                                        \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    INSTANCE(c, "fmi2SetDebugLogging", BFNN_ANY_BUT_FATAL);
    (void)nCategories;
    (void)categories;
    w->core.logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *w;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, MODEL_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation
                                  ? "fmi2Instantiate: this FMU supports Co-Simulation only."
                                  : "fmi2Instantiate: the GUID does not match this FMU's modelDescription.xml.");
        return NULL;
    }
    w = functions->allocateMemory ? (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance))
                                  : (Fmi2Instance *)calloc(1, sizeof(Fmi2Instance));
    if (w == NULL) return NULL;
    memset(w, 0, sizeof(*w));
    w->callbacks = *functions;
    w->core.instance_name = (char *)alloc_mem(w, strlen(name) + 1);
    if (w->core.instance_name == NULL) {
        free_mem(w, w);
        return NULL;
    }
    strcpy(w->core.instance_name, name);
    w->core.logging_on = loggingOn ? 1 : 0;
    w->core.log = log_fmi2;
    w->core.wrapper = w;
    bfnn_reset(&w->core);
    return w;
}

void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *w = (Fmi2Instance *)c;
    if (w == NULL) return;
    free_mem(w, w->core.instance_name);
    if (w->callbacks.freeMemory) w->callbacks.freeMemory(w);
    else free(w);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE(c, "fmi2SetupExperiment", BFNN_INSTANTIATED);
    bfnn_set_tolerance(&w->core, toleranceDefined ? 1 : 0, tolerance);
    w->core.s.start_time = startTime;
    w->core.s.r[0] = startTime;
    w->core.s.stop_time_defined = stopTimeDefined ? 1 : 0;
    w->core.s.stop_time = stopTime;
    w->core.s.cache_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE(c, "fmi2EnterInitializationMode", BFNN_INSTANTIATED);
    w->core.s.mode = BFNN_INITIALIZATION;
    w->core.s.cache_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    int status;
    INSTANCE(c, "fmi2ExitInitializationMode", BFNN_INITIALIZATION);
    status = bfnn_exit_initialization(&w->core);
    if (status != BFNN_OK) return (fmi2Status)status;
    w->core.s.mode = BFNN_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE(c, "fmi2Terminate", BFNN_STEP | BFNN_STEP_FAILED);
    w->core.s.mode = BFNN_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE(c, "fmi2Reset", BFNN_ANY_BUT_FATAL);
    bfnn_reset(&w->core);
    return fmi2OK;
}

#define MASK_GET (BFNN_INITIALIZATION | BFNN_STEP | BFNN_STEP_FAILED | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define MASK_SET (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    INSTANCE(c, "fmi2GetReal", MASK_GET);
    return (fmi2Status)bfnn_get_real(&w->core, vr, nvr, value);
}

static fmi2Status no_variables(Fmi2Instance *w, size_t nvr, const char *fname, const char *type) {
    if (nvr == 0) return fmi2OK;
    bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "%s: this FMU has no %s variables.", fname, type);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    INSTANCE(c, "fmi2GetInteger", MASK_GET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2GetInteger", "Integer");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    INSTANCE(c, "fmi2GetBoolean", MASK_GET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2GetBoolean", "Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    INSTANCE(c, "fmi2GetString", MASK_GET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2GetString", "String");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    INSTANCE(c, "fmi2SetReal", MASK_SET);
    return (fmi2Status)bfnn_set_real(&w->core, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    INSTANCE(c, "fmi2SetInteger", MASK_SET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2SetInteger", "Integer");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    INSTANCE(c, "fmi2SetBoolean", MASK_SET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2SetBoolean", "Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    INSTANCE(c, "fmi2SetString", MASK_SET);
    (void)vr;
    (void)value;
    return no_variables(w, nvr, "fmi2SetString", "String");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BfnnState *state;
    INSTANCE(c, "fmi2GetFMUstate", BFNN_ANY_BUT_FATAL);
    if (FMUstate == NULL) return fmi2Error;
    state = (BfnnState *)*FMUstate;
    if (state == NULL) {
        state = (BfnnState *)alloc_mem(w, sizeof(BfnnState));
        if (state == NULL) {
            bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi2GetFMUstate: out of memory.");
            return fmi2Error;
        }
    }
    memcpy(state, &w->core.s, sizeof(BfnnState));
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    INSTANCE(c, "fmi2SetFMUstate", BFNN_ANY_BUT_FATAL);
    if (FMUstate == NULL) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi2SetFMUstate: the FMU state is NULL.");
        return fmi2Error;
    }
    memcpy(&w->core.s, FMUstate, sizeof(BfnnState));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE(c, "fmi2FreeFMUstate", BFNN_ANY_BUT_FATAL);
    if (FMUstate == NULL) return fmi2OK;
    free_mem(w, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    INSTANCE(c, "fmi2SerializedFMUstateSize", BFNN_ANY_BUT_FATAL);
    (void)FMUstate;
    if (size == NULL) return fmi2Error;
    *size = bfnn_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    INSTANCE(c, "fmi2SerializeFMUstate", BFNN_ANY_BUT_FATAL);
    if (FMUstate == NULL || serializedState == NULL || size < bfnn_serialized_size()) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi2SerializeFMUstate: needs a state and a buffer of %lu bytes.",
                 (unsigned long)bfnn_serialized_size());
        return fmi2Error;
    }
    bfnn_serialize((const BfnnState *)FMUstate, (unsigned char *)serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BfnnState *state;
    int status;
    INSTANCE(c, "fmi2DeSerializeFMUstate", BFNN_ANY_BUT_FATAL);
    if (FMUstate == NULL) return fmi2Error;
    state = (BfnnState *)alloc_mem(w, sizeof(BfnnState));
    if (state == NULL) return fmi2Error;
    status = bfnn_deserialize(&w->core, (const unsigned char *)serializedState, size, state);
    if (status != BFNN_OK) {
        free_mem(w, state);
        return (fmi2Status)status;
    }
    if (*FMUstate) free_mem(w, *FMUstate);
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    NOT_SUPPORTED(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false.");
}

/* Model Exchange functions: this FMU is Co-Simulation only. */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    NOT_SUPPORTED(c, "fmi2EnterEventMode", "Co-Simulation only FMU.");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    NOT_SUPPORTED(c, "fmi2NewDiscreteStates", "Co-Simulation only FMU.");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    NOT_SUPPORTED(c, "fmi2EnterContinuousTimeMode", "Co-Simulation only FMU.");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_SUPPORTED(c, "fmi2CompletedIntegratorStep", "Co-Simulation only FMU.");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    NOT_SUPPORTED(c, "fmi2SetTime", "Co-Simulation only FMU.");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_SUPPORTED(c, "fmi2SetContinuousStates", "Co-Simulation only FMU.");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetDerivatives", "Co-Simulation only FMU (get the der(...) variables instead).");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    NOT_SUPPORTED(c, "fmi2GetEventIndicators", "Co-Simulation only FMU.");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetContinuousStates", "Co-Simulation only FMU (get the state variables instead).");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    NOT_SUPPORTED(c, "fmi2GetNominalsOfContinuousStates", "Co-Simulation only FMU.");
}

/* Co-Simulation functions. */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    NOT_SUPPORTED(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false (inputs are held constant).");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    NOT_SUPPORTED(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0.");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    INSTANCE(c, "fmi2DoStep", BFNN_STEP);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    return (fmi2Status)bfnn_do_step(&w->core, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    NOT_SUPPORTED(c, "fmi2CancelStep", "doStep never returns fmi2Pending (canRunAsynchronuously is false).");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetStatus", "doStep never returns fmi2Pending.");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE(c, "fmi2GetRealStatus", BFNN_STEP | BFNN_STEP_FAILED | BFNN_TERMINATED);
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi2GetRealStatus supports fmi2LastSuccessfulTime only.");
        return fmi2Error;
    }
    *value = w->core.s.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetIntegerStatus", "no integer status is defined.");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE(c, "fmi2GetBooleanStatus", BFNN_STEP | BFNN_STEP_FAILED | BFNN_TERMINATED);
    if (s != fmi2Terminated || value == NULL) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi2GetBooleanStatus supports fmi2Terminated only.");
        return fmi2Error;
    }
    *value = w->core.s.terminate_requested ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    NOT_SUPPORTED(c, "fmi2GetStringStatus", "doStep never returns fmi2Pending.");
}

/* bfnn-cosim FMI 2.0 wrapper (co-simulation and model exchange) around the core (core.h).
 *
 * Written and owned by the bfnn-cosim project. Every function of the FMI 2.0 interface is exported
 * (importers such as FMPy resolve all of them). Each one states the FMI states it may be called in
 * (the MASK_ table below, from the standard's tables of allowed calls) and runs between BEGIN, which
 * refuses a call in any other state, and END, which applies the standard's error policy: after an
 * Error return only the calls of the error state are allowed, after Fatal none.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

/* ---- Legal states of each function ---------------------------------------------------------- */
#define MASK_fmi2SetDebugLogging           BFNN_MASK_ANY_BUT_FATAL
#define MASK_fmi2SetupExperiment           BFNN_INSTANTIATED
#define MASK_fmi2EnterInitializationMode   BFNN_INSTANTIATED
#define MASK_fmi2ExitInitializationMode    BFNN_INITIALIZATION
#define MASK_fmi2Terminate                 (BFNN_STEP | BFNN_STEP_FAILED | BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi2Reset                     BFNN_MASK_ANY_BUT_FATAL
#define MASK_fmi2GetReal                   BFNN_MASK_GET
#define MASK_fmi2GetInteger                BFNN_MASK_GET
#define MASK_fmi2GetBoolean                BFNN_MASK_GET
#define MASK_fmi2GetString                 BFNN_MASK_GET
#define MASK_fmi2SetReal                   BFNN_MASK_SET
#define MASK_fmi2SetInteger                (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_EVENT)
#define MASK_fmi2SetBoolean                MASK_fmi2SetInteger
#define MASK_fmi2SetString                 MASK_fmi2SetInteger
#define MASK_fmi2GetFMUstate               BFNN_MASK_FMU_STATE
#define MASK_fmi2SetFMUstate               BFNN_MASK_FMU_STATE
#define MASK_fmi2FreeFMUstate              BFNN_MASK_FMU_STATE
#define MASK_fmi2SerializedFMUstateSize    BFNN_MASK_FMU_STATE
#define MASK_fmi2SerializeFMUstate         BFNN_MASK_FMU_STATE
#define MASK_fmi2DeSerializeFMUstate       BFNN_MASK_FMU_STATE
#define MASK_fmi2GetDirectionalDerivative BFNN_MASK_GET
/* model exchange */
#define MASK_fmi2EnterEventMode            (BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi2NewDiscreteStates         BFNN_EVENT
#define MASK_fmi2EnterContinuousTimeMode   BFNN_EVENT
#define MASK_fmi2CompletedIntegratorStep   BFNN_CONTINUOUS
#define MASK_fmi2SetTime                   (BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi2SetContinuousStates       BFNN_CONTINUOUS
#define MASK_fmi2GetEventIndicators        (BFNN_INITIALIZATION | BFNN_EVENT | BFNN_CONTINUOUS | BFNN_TERMINATED \
                                            | BFNN_ERROR_STATE)
#define MASK_fmi2GetContinuousStates       MASK_fmi2GetEventIndicators
#define MASK_fmi2GetDerivatives            (BFNN_EVENT | BFNN_CONTINUOUS | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define MASK_fmi2GetNominalsOfContinuousStates (BFNN_INSTANTIATED | BFNN_EVENT | BFNN_CONTINUOUS | BFNN_TERMINATED \
                                                | BFNN_ERROR_STATE)
/* co-simulation */
#define MASK_fmi2DoStep                    BFNN_STEP
#define MASK_fmi2GetRealStatus             (BFNN_STEP | BFNN_STEP_FAILED | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define MASK_fmi2GetBooleanStatus          MASK_fmi2GetRealStatus
/* not supported in any state (the capability flags say so): refused with a log message */
#define MASK_UNSUPPORTED                   BFNN_MASK_ANY_BUT_FATAL

typedef struct {
    BfnnInstance core;
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

#define BEGIN_IN(F, mask)                                                               \
    Fmi2Instance *w = (Fmi2Instance *)c;                                                \
    if (w == NULL) return fmi2Error;                                                    \
    if (!bfnn_begin(&w->core, (mask), #F)) return (fmi2Status)bfnn_end(&w->core, BFNN_ERROR)
#define BEGIN(F) BEGIN_IN(F, MASK_##F)
#define END(status) return (fmi2Status)bfnn_end(&w->core, (status))
#define UNSUPPORTED(F, why)                                                             \
    BEGIN_IN(F, MASK_UNSUPPORTED);                                                      \
    END(bfnn_not_supported(&w->core, why))

static void log_fmi2(void *wrapper, int status, const char *category, const char *message) {
    Fmi2Instance *w = (Fmi2Instance *)wrapper;
    if (w->callbacks.logger)
        w->callbacks.logger(w->callbacks.componentEnvironment, w->core.instance_name, (fmi2Status)status,
                            category, message);
}

static void *alloc_fmi2(void *wrapper, size_t size) {
    Fmi2Instance *w = (Fmi2Instance *)wrapper;
    void *p = w->callbacks.allocateMemory ? w->callbacks.allocateMemory(1, size) : calloc(1, size);
    if (p) memset(p, 0, size);
    return p;
}

static void free_fmi2(void *wrapper, void *p) {
    Fmi2Instance *w = (Fmi2Instance *)wrapper;
    if (!p) return;
    if (w->callbacks.freeMemory) w->callbacks.freeMemory(p);
    else free(p);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(fmi2SetDebugLogging);
    (void)nCategories;
    (void)categories;
    w->core.logging_on = loggingOn ? 1 : 0;
    END(BFNN_OK);
}

static const char *refusal(fmi2Type fmuType, fmi2String fmuGUID) {
    if (fmuType == fmi2CoSimulation && !MODEL_HAS_CS)
        return "fmi2Instantiate: this FMU was exported for Model Exchange only.";
    if (fmuType == fmi2ModelExchange && !MODEL_HAS_ME)
        return "fmi2Instantiate: this FMU was exported for Co-Simulation only.";
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) return "fmi2Instantiate: unknown fmuType.";
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_TOKEN) != 0)
        return "fmi2Instantiate: the GUID does not match this FMU's modelDescription.xml.";
    return NULL;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *w;
    const char *name = instanceName ? instanceName : "";
    const char *why = refusal(fmuType, fmuGUID);
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (why) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", why);
        return NULL;
    }
    w = functions->allocateMemory ? (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance))
                                  : (Fmi2Instance *)calloc(1, sizeof(Fmi2Instance));
    if (w == NULL) return NULL;
    memset(w, 0, sizeof(*w));
    w->callbacks = *functions;
    w->core.log = log_fmi2;
    w->core.alloc = alloc_fmi2;
    w->core.dealloc = free_fmi2;
    w->core.wrapper = w;
    w->core.instance_name = (char *)alloc_fmi2(w, strlen(name) + 1);
    if (w->core.instance_name == NULL) {
        free_fmi2(w, w);
        return NULL;
    }
    strcpy(w->core.instance_name, name);
    w->core.logging_on = loggingOn ? 1 : 0;
    w->core.model_exchange = fmuType == fmi2ModelExchange;
    bfnn_reset(&w->core);
    return w;
}

void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *w = (Fmi2Instance *)c;
    if (w == NULL) return;
    free_fmi2(w, w->core.instance_name);
    free_fmi2(w, w);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(fmi2SetupExperiment);
    END(bfnn_setup_experiment(&w->core, toleranceDefined ? 1 : 0, tolerance, startTime, stopTimeDefined ? 1 : 0,
                              stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(fmi2EnterInitializationMode);
    w->core.s.mode = BFNN_INITIALIZATION;
    w->core.s.cache_valid = 0;
    END(BFNN_OK);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(fmi2ExitInitializationMode);
    END(bfnn_exit_initialization(&w->core));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(fmi2Terminate);
    END(bfnn_terminate(&w->core));
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(fmi2Reset);
    bfnn_reset(&w->core);
    END(BFNN_OK);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BEGIN(fmi2GetReal);
    END(bfnn_get_real(&w->core, vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    BEGIN(fmi2SetReal);
    END(bfnn_set_real(&w->core, vr, nvr, value));
}

/* Accessors of the types this FMU has no variables of: OK for an empty request, Error otherwise. */
#define NO_VARIABLES(F, T, CONST)                                                                     \
    fmi2Status F(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CONST T value[]) {       \
        BEGIN(F);                                                                                   \
        (void)vr;                                                                                   \
        (void)value;                                                                                \
        END(bfnn_no_variables(&w->core, nvr, #T));                                                  \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer, )
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean, )
NO_VARIABLES(fmi2GetString, fmi2String, )
NO_VARIABLES(fmi2SetInteger, fmi2Integer, const)
NO_VARIABLES(fmi2SetBoolean, fmi2Boolean, const)
NO_VARIABLES(fmi2SetString, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(fmi2GetFMUstate);
    END(bfnn_get_fmu_state(&w->core, FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN(fmi2SetFMUstate);
    END(bfnn_set_fmu_state(&w->core, FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(fmi2FreeFMUstate);
    END(bfnn_free_fmu_state(&w->core, FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN(fmi2SerializedFMUstateSize);
    END(bfnn_serialized_size(&w->core, FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    BEGIN(fmi2SerializeFMUstate);
    END(bfnn_serialize(&w->core, FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN(fmi2DeSerializeFMUstate);
    END(bfnn_deserialize(&w->core, (const unsigned char *)serializedState, size, FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BEGIN(fmi2GetDirectionalDerivative);
    END(bfnn_directional(&w->core, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, nKnown, dvUnknown, nUnknown,
                         0));
}

/* ---- Model exchange ------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    BEGIN(fmi2EnterEventMode);
    w->core.s.mode = BFNN_EVENT;
    END(BFNN_OK);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    BEGIN(fmi2NewDiscreteStates);
    if (eventInfo == NULL) END(bfnn_not_supported(&w->core, "a NULL fmi2EventInfo."));
    /* No discrete states and no reset maps: an event (a witness zero crossing) changes nothing. */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    END(BFNN_OK);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    BEGIN(fmi2EnterContinuousTimeMode);
    w->core.s.mode = BFNN_CONTINUOUS;
    END(BFNN_OK);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    BEGIN(fmi2CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    END(BFNN_OK);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    BEGIN(fmi2SetTime);
    END(bfnn_set_time(&w->core, time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    BEGIN(fmi2SetContinuousStates);
    END(bfnn_set_states(&w->core, x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    BEGIN(fmi2GetDerivatives);
    END(bfnn_get_derivatives(&w->core, derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    BEGIN(fmi2GetEventIndicators);
    END(bfnn_get_indicators(&w->core, eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    BEGIN(fmi2GetContinuousStates);
    END(bfnn_get_states(&w->core, x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    BEGIN(fmi2GetNominalsOfContinuousStates);
    END(bfnn_get_nominals(&w->core, x_nominal, nx));
}

/* ---- Co-simulation -------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED(fmi2SetRealInputDerivatives, "canInterpolateInputs is false (inputs are held constant).");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED(fmi2GetRealOutputDerivatives, "maxOutputDerivativeOrder is 0.");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    BEGIN(fmi2DoStep);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    END(bfnn_do_step(&w->core, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    UNSUPPORTED(fmi2CancelStep, "doStep never returns fmi2Pending (canRunAsynchronuously is false).");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetStatus, "doStep never returns fmi2Pending.");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN(fmi2GetRealStatus);
    if (s != fmi2LastSuccessfulTime || value == NULL)
        END(bfnn_not_supported(&w->core, "only fmi2LastSuccessfulTime is a real status."));
    *value = w->core.s.last_successful_time;
    END(BFNN_OK);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetIntegerStatus, "no integer status is defined.");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN(fmi2GetBooleanStatus);
    if (s != fmi2Terminated || value == NULL)
        END(bfnn_not_supported(&w->core, "only fmi2Terminated is a boolean status."));
    *value = w->core.s.terminate_requested ? fmi2True : fmi2False;
    END(BFNN_OK);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    UNSUPPORTED(fmi2GetStringStatus, "doStep never returns fmi2Pending.");
}

/* bfnn-cosim FMI 3.0 co-simulation wrapper around core.c.
 *
 * Written and owned by the bfnn-cosim project. All 75 functions of the FMI 3.0
 * interface are exported because importers (FMPy) resolve every one of them;
 * Model Exchange, Scheduled Execution, clocks, event mode and the capabilities
 * this FMU does not declare return fmi3Error with a "not supported" log message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "core.h"

typedef struct {
    BfnnInstance core;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log_message;
} Fmi3Instance;

static void log_fmi3(void *wrapper, int status, const char *category, const char *message) {
    Fmi3Instance *w = (Fmi3Instance *)wrapper;
    if (w->log_message) w->log_message(w->env, (fmi3Status)status, category, message);
}

#define INSTANCE(c, fname, allowed)                                   \
    Fmi3Instance *w = (Fmi3Instance *)(c);                            \
    if (w == NULL) return fmi3Error;                                  \
    if (!bfnn_check_mode(&w->core, (allowed), fname)) return fmi3Error

#define NOT_SUPPORTED(c, fname, why)                                                              \
    do {                                                                                         \
        Fmi3Instance *w_ = (Fmi3Instance *)(c);                                                  \
        if (w_) bfnn_log(&w_->core, BFNN_ERROR, "logStatusError", fname " is not supported: " why); \
        return fmi3Error;                                                                        \
    } while (0)

#define MASK_GET (BFNN_INITIALIZATION | BFNN_STEP | BFNN_STEP_FAILED | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define MASK_SET (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE(instance, "fmi3SetDebugLogging", BFNN_ANY_BUT_FATAL);
    (void)nCategories;
    (void)categories;
    w->core.logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange is not supported: this FMU is Co-Simulation only.");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Fmi3Instance *w;
    const char *name = instanceName ? instanceName : "";
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_TOKEN) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: the instantiationToken does not match this FMU's "
                       "modelDescription.xml.");
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed is not supported (hasEventMode is false).");
        return NULL;
    }
    w = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (w == NULL) return NULL;
    w->core.instance_name = (char *)malloc(strlen(name) + 1);
    if (w->core.instance_name == NULL) {
        free(w);
        return NULL;
    }
    strcpy(w->core.instance_name, name);
    w->env = instanceEnvironment;
    w->log_message = logMessage;
    w->core.logging_on = loggingOn ? 1 : 0;
    w->core.log = log_fmi3;
    w->core.wrapper = w;
    bfnn_reset(&w->core);
    return w;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution is not supported: this FMU is Co-Simulation only.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Fmi3Instance *w = (Fmi3Instance *)instance;
    if (w == NULL) return;
    free(w->core.instance_name);
    free(w);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE(instance, "fmi3EnterInitializationMode", BFNN_INSTANTIATED);
    bfnn_set_tolerance(&w->core, toleranceDefined ? 1 : 0, tolerance);
    w->core.s.start_time = startTime;
    w->core.s.r[0] = startTime;
    w->core.s.stop_time_defined = stopTimeDefined ? 1 : 0;
    w->core.s.stop_time = stopTime;
    w->core.s.mode = BFNN_INITIALIZATION;
    w->core.s.cache_valid = 0;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    int status;
    INSTANCE(instance, "fmi3ExitInitializationMode", BFNN_INITIALIZATION);
    status = bfnn_exit_initialization(&w->core);
    if (status != BFNN_OK) return (fmi3Status)status;
    w->core.s.mode = BFNN_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3EnterEventMode", "hasEventMode is false.");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE(instance, "fmi3Terminate", BFNN_STEP | BFNN_STEP_FAILED);
    w->core.s.mode = BFNN_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE(instance, "fmi3Reset", BFNN_ANY_BUT_FATAL);
    bfnn_reset(&w->core);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    INSTANCE(instance, "fmi3GetFloat64", MASK_GET);
    if (nValues != nValueReferences) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi3GetFloat64: nValues (%lu) must equal nValueReferences (%lu): all variables are scalars.",
                 (unsigned long)nValues, (unsigned long)nValueReferences);
        return fmi3Error;
    }
    return (fmi3Status)bfnn_get_real(&w->core, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    INSTANCE(instance, "fmi3SetFloat64", MASK_SET);
    if (nValues != nValueReferences) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi3SetFloat64: nValues (%lu) must equal nValueReferences (%lu): all variables are scalars.",
                 (unsigned long)nValues, (unsigned long)nValueReferences);
        return fmi3Error;
    }
    return (fmi3Status)bfnn_set_real(&w->core, valueReferences, nValueReferences, values);
}

static fmi3Status no_variables(fmi3Instance instance, size_t nvr, const char *fname, const char *type) {
    Fmi3Instance *w = (Fmi3Instance *)instance;
    if (w == NULL) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "%s: this FMU has no %s variables.", fname, type);
    return fmi3Error;
}

/* Typed accessors of the types this FMU does not use: OK for an empty request, error otherwise. */
#define GETTER(T, CT)                                                                                           \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                          size_t nValueReferences, CT values[], size_t nValues) {                               \
        INSTANCE(instance, "fmi3Get" #T, MASK_GET);                                                             \
        (void)w; (void)valueReferences; (void)values; (void)nValues;                                            \
        return no_variables(instance, nValueReferences, "fmi3Get" #T, #T);                                      \
    }
#define SETTER(T, CT)                                                                                           \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                          size_t nValueReferences, const CT values[], size_t nValues) {                         \
        INSTANCE(instance, "fmi3Set" #T, MASK_SET);                                                             \
        (void)w; (void)valueReferences; (void)values; (void)nValues;                                            \
        return no_variables(instance, nValueReferences, "fmi3Set" #T, #T);                                      \
    }

GETTER(Float32, fmi3Float32)
GETTER(Int8, fmi3Int8)
GETTER(UInt8, fmi3UInt8)
GETTER(Int16, fmi3Int16)
GETTER(UInt16, fmi3UInt16)
GETTER(Int32, fmi3Int32)
GETTER(UInt32, fmi3UInt32)
GETTER(Int64, fmi3Int64)
GETTER(UInt64, fmi3UInt64)
GETTER(Boolean, fmi3Boolean)
GETTER(String, fmi3String)
SETTER(Float32, fmi3Float32)
SETTER(Int8, fmi3Int8)
SETTER(UInt8, fmi3UInt8)
SETTER(Int16, fmi3Int16)
SETTER(UInt16, fmi3UInt16)
SETTER(Int32, fmi3Int32)
SETTER(UInt32, fmi3UInt32)
SETTER(Int64, fmi3Int64)
SETTER(UInt64, fmi3UInt64)
SETTER(Boolean, fmi3Boolean)
SETTER(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    INSTANCE(instance, "fmi3GetBinary", MASK_GET);
    (void)w; (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, nValueReferences, "fmi3GetBinary", "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    INSTANCE(instance, "fmi3SetBinary", MASK_SET);
    (void)w; (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, nValueReferences, "fmi3SetBinary", "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    NOT_SUPPORTED(instance, "fmi3GetClock", "this FMU has no clocks.");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    NOT_SUPPORTED(instance, "fmi3SetClock", "this FMU has no clocks.");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    const unsigned int *list;
    INSTANCE(instance, "fmi3GetNumberOfVariableDependencies", MASK_GET);
    if (nDependencies == NULL || bfnn_dependencies(valueReference, w->core.s.mode, &list, nDependencies) != 0) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi3GetNumberOfVariableDependencies: %u is not the value reference of an output or derivative.",
                 valueReference);
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    const unsigned int *list;
    size_t n, i;
    INSTANCE(instance, "fmi3GetVariableDependencies", MASK_GET);
    if (bfnn_dependencies(dependent, w->core.s.mode, &list, &n) != 0 || n != nDependencies) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi3GetVariableDependencies: %u is not an output or derivative, or nDependencies is wrong.",
                 dependent);
        return fmi3Error;
    }
    for (i = 0; i < n; i++) {
        if (elementIndicesOfDependent) elementIndicesOfDependent[i] = 0;
        if (independents) independents[i] = list[i];
        if (elementIndicesOfIndependents) elementIndicesOfIndependents[i] = 0;
        if (dependencyKinds) dependencyKinds[i] = fmi3Dependent;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BfnnState *state;
    INSTANCE(instance, "fmi3GetFMUState", BFNN_ANY_BUT_FATAL);
    if (FMUState == NULL) return fmi3Error;
    state = (BfnnState *)*FMUState;
    if (state == NULL) {
        state = (BfnnState *)malloc(sizeof(BfnnState));
        if (state == NULL) {
            bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi3GetFMUState: out of memory.");
            return fmi3Error;
        }
    }
    memcpy(state, &w->core.s, sizeof(BfnnState));
    *FMUState = state;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE(instance, "fmi3SetFMUState", BFNN_ANY_BUT_FATAL);
    if (FMUState == NULL) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError", "fmi3SetFMUState: the FMU state is NULL.");
        return fmi3Error;
    }
    memcpy(&w->core.s, FMUState, sizeof(BfnnState));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE(instance, "fmi3FreeFMUState", BFNN_ANY_BUT_FATAL);
    (void)w;
    if (FMUState == NULL) return fmi3OK;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE(instance, "fmi3SerializedFMUStateSize", BFNN_ANY_BUT_FATAL);
    (void)w;
    (void)FMUState;
    if (size == NULL) return fmi3Error;
    *size = bfnn_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    INSTANCE(instance, "fmi3SerializeFMUState", BFNN_ANY_BUT_FATAL);
    if (FMUState == NULL || serializedState == NULL || size < bfnn_serialized_size()) {
        bfnn_log(&w->core, BFNN_ERROR, "logStatusError",
                 "fmi3SerializeFMUState: needs a state and a buffer of %lu bytes.",
                 (unsigned long)bfnn_serialized_size());
        return fmi3Error;
    }
    bfnn_serialize((const BfnnState *)FMUState, (unsigned char *)serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BfnnState *state;
    int status;
    INSTANCE(instance, "fmi3DeserializeFMUState", BFNN_ANY_BUT_FATAL);
    if (FMUState == NULL) return fmi3Error;
    state = (BfnnState *)malloc(sizeof(BfnnState));
    if (state == NULL) return fmi3Error;
    status = bfnn_deserialize(&w->core, (const unsigned char *)serializedState, size, state);
    if (status != BFNN_OK) {
        free(state);
        return (fmi3Status)status;
    }
    free(*FMUState);
    *FMUState = state;
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false.");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false.");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3EnterConfigurationMode", "this FMU has no structural parameters.");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3ExitConfigurationMode", "this FMU has no structural parameters.");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    NOT_SUPPORTED(instance, "fmi3GetIntervalDecimal", "this FMU has no clocks.");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    NOT_SUPPORTED(instance, "fmi3GetIntervalFraction", "this FMU has no clocks.");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NOT_SUPPORTED(instance, "fmi3GetShiftDecimal", "this FMU has no clocks.");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NOT_SUPPORTED(instance, "fmi3GetShiftFraction", "this FMU has no clocks.");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    NOT_SUPPORTED(instance, "fmi3SetIntervalDecimal", "this FMU has no clocks.");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NOT_SUPPORTED(instance, "fmi3SetIntervalFraction", "this FMU has no clocks.");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NOT_SUPPORTED(instance, "fmi3SetShiftDecimal", "this FMU has no clocks.");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NOT_SUPPORTED(instance, "fmi3SetShiftFraction", "this FMU has no clocks.");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3EvaluateDiscreteStates", "this FMU has no clocks.");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    NOT_SUPPORTED(instance, "fmi3UpdateDiscreteStates", "hasEventMode is false.");
}

/* Model Exchange functions. */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3EnterContinuousTimeMode", "Co-Simulation only FMU.");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_SUPPORTED(instance, "fmi3CompletedIntegratorStep", "Co-Simulation only FMU.");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    NOT_SUPPORTED(instance, "fmi3SetTime", "Co-Simulation only FMU.");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    NOT_SUPPORTED(instance, "fmi3SetContinuousStates", "Co-Simulation only FMU.");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    NOT_SUPPORTED(instance, "fmi3GetContinuousStateDerivatives",
                  "Co-Simulation only FMU (get the der(...) variables instead).");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    NOT_SUPPORTED(instance, "fmi3GetEventIndicators", "Co-Simulation only FMU.");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    NOT_SUPPORTED(instance, "fmi3GetContinuousStates", "Co-Simulation only FMU (get the state variables instead).");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    NOT_SUPPORTED(instance, "fmi3GetNominalsOfContinuousStates", "Co-Simulation only FMU.");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    NOT_SUPPORTED(instance, "fmi3GetNumberOfEventIndicators", "Co-Simulation only FMU.");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    NOT_SUPPORTED(instance, "fmi3GetNumberOfContinuousStates", "Co-Simulation only FMU.");
}

/* Co-Simulation functions. */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    NOT_SUPPORTED(instance, "fmi3EnterStepMode", "hasEventMode is false (Step Mode follows initialization).");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    NOT_SUPPORTED(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0.");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    int status;
    INSTANCE(instance, "fmi3DoStep", BFNN_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    status = bfnn_do_step(&w->core, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (terminateSimulation) *terminateSimulation = w->core.s.terminate_requested ? fmi3True : fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = w->core.s.last_successful_time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    NOT_SUPPORTED(instance, "fmi3ActivateModelPartition", "Scheduled Execution is not supported.");
}

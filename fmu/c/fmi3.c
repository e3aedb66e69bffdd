/* bfnn-cosim FMI 3.0 wrapper (co-simulation and model exchange) around the core (core.h).
 *
 * Written and owned by the bfnn-cosim project. All 75 functions of the FMI 3.0 interface are
 * exported because importers (FMPy) resolve every one of them; Scheduled Execution, clocks,
 * configuration mode and the capabilities this FMU does not declare return fmi3Error with a
 * "not supported" log message. As in fmi2.c, each function states its legal FMI states in the
 * MASK_ table and runs between BEGIN (refuses other states) and END (the standard's error policy:
 * after Error only the calls of the error state, after Fatal none).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#define BFNN_FMI3_TABLES
#include "core.h"

/* ---- Legal states of each function ---------------------------------------------------------- */
#define MASK_fmi3SetDebugLogging                 BFNN_MASK_ANY_BUT_FATAL
#define MASK_fmi3EnterInitializationMode         BFNN_INSTANTIATED
#define MASK_fmi3ExitInitializationMode          BFNN_INITIALIZATION
#define MASK_fmi3EnterEventMode                  (BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi3Terminate                       (BFNN_STEP | BFNN_STEP_FAILED | BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi3Reset                           BFNN_MASK_ANY_BUT_FATAL
#define MASK_fmi3GetFloat64                      BFNN_MASK_GET
#define MASK_fmi3SetFloat64                      BFNN_MASK_SET
#define MASK_GETTER                              BFNN_MASK_GET
#define MASK_SETTER                              (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_EVENT)
#define MASK_fmi3GetNumberOfVariableDependencies BFNN_MASK_GET
#define MASK_fmi3GetVariableDependencies         BFNN_MASK_GET
#define MASK_fmi3GetDirectionalDerivative        BFNN_MASK_GET
#define MASK_fmi3GetAdjointDerivative            BFNN_MASK_GET
#define MASK_fmi3GetFMUState                     BFNN_MASK_FMU_STATE
#define MASK_fmi3SetFMUState                     BFNN_MASK_FMU_STATE
#define MASK_fmi3FreeFMUState                    BFNN_MASK_FMU_STATE
#define MASK_fmi3SerializedFMUStateSize          BFNN_MASK_FMU_STATE
#define MASK_fmi3SerializeFMUState               BFNN_MASK_FMU_STATE
#define MASK_fmi3DeserializeFMUState             BFNN_MASK_FMU_STATE
/* model exchange */
#define MASK_fmi3UpdateDiscreteStates            BFNN_EVENT
#define MASK_fmi3EnterContinuousTimeMode         BFNN_EVENT
#define MASK_fmi3CompletedIntegratorStep         BFNN_CONTINUOUS
#define MASK_fmi3SetTime                         (BFNN_EVENT | BFNN_CONTINUOUS)
#define MASK_fmi3SetContinuousStates             BFNN_CONTINUOUS
#define MASK_fmi3GetContinuousStateDerivatives   (BFNN_INITIALIZATION | BFNN_EVENT | BFNN_CONTINUOUS \
                                                  | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define MASK_fmi3GetEventIndicators              MASK_fmi3GetContinuousStateDerivatives
#define MASK_fmi3GetContinuousStates             MASK_fmi3GetContinuousStateDerivatives
#define MASK_fmi3GetNominalsOfContinuousStates   MASK_fmi3GetContinuousStateDerivatives
#define MASK_fmi3GetNumberOfEventIndicators      BFNN_MASK_ANY_BUT_FATAL
#define MASK_fmi3GetNumberOfContinuousStates     BFNN_MASK_ANY_BUT_FATAL
/* co-simulation */
#define MASK_fmi3DoStep                          BFNN_STEP
/* not supported in any state (the capability flags say so): refused with a log message */
#define MASK_UNSUPPORTED                         BFNN_MASK_ANY_BUT_FATAL

typedef struct {
    BfnnInstance core;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log_message;
    unsigned int unknowns[MODEL_NR]; /* the elements of the variables of a directional derivative */
    unsigned int knowns[MODEL_NR];
} Fmi3Instance;

#define BEGIN_IN(F, mask)                                                               \
    Fmi3Instance *w = (Fmi3Instance *)instance;                                         \
    if (w == NULL) return fmi3Error;                                                    \
    if (!bfnn_begin(&w->core, (mask), #F)) return (fmi3Status)bfnn_end(&w->core, BFNN_ERROR)
#define BEGIN(F) BEGIN_IN(F, MASK_##F)
#define END(status) return (fmi3Status)bfnn_end(&w->core, (status))
#define UNSUPPORTED(F, why)                                                             \
    BEGIN_IN(F, MASK_UNSUPPORTED);                                                      \
    END(bfnn_not_supported(&w->core, why))

static void log_fmi3(void *wrapper, int status, const char *category, const char *message) {
    Fmi3Instance *w = (Fmi3Instance *)wrapper;
    if (w->log_message) w->log_message(w->env, (fmi3Status)status, category, message);
}

static void *alloc_fmi3(void *wrapper, size_t size) {
    (void)wrapper;
    return calloc(1, size);
}

static void free_fmi3(void *wrapper, void *p) {
    (void)wrapper;
    free(p);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN(fmi3SetDebugLogging);
    (void)nCategories;
    (void)categories;
    w->core.logging_on = loggingOn ? 1 : 0;
    END(BFNN_OK);
}

static fmi3Instance instantiate(const char *function, int model_exchange, fmi3String instanceName,
                                fmi3String instantiationToken, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
    Fmi3Instance *w;
    const char *name = instanceName ? instanceName : "";
    const char *why = NULL;
    if (model_exchange && !MODEL_HAS_ME) why = "this FMU was exported for Co-Simulation only.";
    else if (!model_exchange && !MODEL_HAS_CS) why = "this FMU was exported for Model Exchange only.";
    else if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_TOKEN) != 0)
        why = "the instantiationToken does not match this FMU's modelDescription.xml.";
    if (why) {
        if (logMessage) {
            char text[256];
            strcpy(text, function);
            strcat(text, ": ");
            strncat(text, why, sizeof(text) - strlen(text) - 1);
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
        }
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
    w->core.model_exchange = model_exchange;
    w->core.log = log_fmi3;
    w->core.alloc = alloc_fmi3;
    w->core.dealloc = free_fmi3;
    w->core.wrapper = w;
    bfnn_reset(&w->core);
    return w;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate("fmi3InstantiateModelExchange", 1, instanceName, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed is not supported (hasEventMode is false).");
        return NULL;
    }
    return instantiate("fmi3InstantiateCoSimulation", 0, instanceName, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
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
                   "fmi3InstantiateScheduledExecution is not supported: this FMU has no Scheduled Execution "
                   "interface.");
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
    int status;
    BEGIN(fmi3EnterInitializationMode);
    status = bfnn_setup_experiment(&w->core, toleranceDefined ? 1 : 0, tolerance, startTime,
                                   stopTimeDefined ? 1 : 0, stopTime);
    if (status == BFNN_OK) w->core.s.mode = BFNN_INITIALIZATION;
    END(status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN(fmi3ExitInitializationMode);
    END(bfnn_exit_initialization(&w->core));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN(fmi3EnterEventMode);
    w->core.s.mode = BFNN_EVENT;
    END(BFNN_OK);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN(fmi3Terminate);
    END(bfnn_terminate(&w->core));
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN(fmi3Reset);
    bfnn_reset(&w->core);
    END(BFNN_OK);
}

/* Array variables: the value reference of an FMI 3 variable is that of its first element inside the
   core, whose elements follow it (bfnn_fmi3_size, bfnn_fmi3_head in model_data.h). Number of elements of
   variable vr (1 for an unknown one, which the core refuses; 0 for an element that is not a variable). */
static size_t fmi3_elements(fmi3ValueReference vr) {
    return vr < MODEL_NR ? bfnn_fmi3_size[vr] : 1;
}

static const unsigned int *fmi3_refs(fmi3ValueReference vr) {
    return vr < MODEL_NR ? bfnn_iota + vr : NULL;
}

/* Checks that nValues is the number of elements of the variables (each a variable of this FMU). */
static int fmi3_count(BfnnInstance *inst, const fmi3ValueReference vr[], size_t nvr, size_t n_values) {
    size_t i, total = 0;
    if (nvr > 0 && vr == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: NULL value-reference array.", inst->function);
        return BFNN_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        size_t n = fmi3_elements(vr[i]);
        if (n == 0) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: value reference %u is not a variable (it is element "
                     "%u of the array variable with value reference %u).", inst->function, vr[i],
                     vr[i] - bfnn_fmi3_head[vr[i]], bfnn_fmi3_head[vr[i]]);
            return BFNN_ERROR;
        }
        total += n;
    }
    if (total != n_values) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the %lu variables have %lu elements, but nValues is %lu.",
                 inst->function, (unsigned long)nvr, (unsigned long)total, (unsigned long)n_values);
        return BFNN_ERROR;
    }
    return BFNN_OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    BEGIN(fmi3GetFloat64);
    if (fmi3_count(&w->core, valueReferences, nValueReferences, nValues) != BFNN_OK) END(BFNN_ERROR);
    for (i = 0; i < nValueReferences; i++) {
        size_t n = fmi3_elements(valueReferences[i]);
        const unsigned int *refs = fmi3_refs(valueReferences[i]);
        int status = bfnn_get_real(&w->core, refs ? refs : valueReferences + i, n, values + k);
        if (status != BFNN_OK) END(status);
        k += n;
    }
    END(BFNN_OK);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    BEGIN(fmi3SetFloat64);
    if (fmi3_count(&w->core, valueReferences, nValueReferences, nValues) != BFNN_OK) END(BFNN_ERROR);
    if (nValues <= MODEL_NR) {  /* one call: the checks of a matrix parameter see every element set with it */
        for (i = 0; i < nValueReferences; i++) {
            size_t n = fmi3_elements(valueReferences[i]), e;
            for (e = 0; e < n; e++) w->knowns[k++] = valueReferences[i] + (unsigned)e;
        }
        END(bfnn_set_real(&w->core, w->knowns, nValues, values));
    }
    for (i = 0; i < nValueReferences; i++) {
        size_t n = fmi3_elements(valueReferences[i]);
        const unsigned int *refs = fmi3_refs(valueReferences[i]);
        int status = bfnn_set_real(&w->core, refs ? refs : valueReferences + i, n, values + k);
        if (status != BFNN_OK) END(status);
        k += n;
    }
    END(BFNN_OK);
}

/* Typed accessors of the types this FMU does not use: OK for an empty request, Error otherwise. */
#define GETTER(T, CT)                                                                                           \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                          size_t nValueReferences, CT values[], size_t nValues) {                               \
        BEGIN_IN(fmi3Get##T, MASK_GETTER);                                                                      \
        (void)valueReferences; (void)values; (void)nValues;                                                     \
        END(bfnn_no_variables(&w->core, nValueReferences, #T));                                                 \
    }
#define SETTER(T, CT)                                                                                           \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                          size_t nValueReferences, const CT values[], size_t nValues) {                         \
        BEGIN_IN(fmi3Set##T, MASK_SETTER);                                                                      \
        (void)valueReferences; (void)values; (void)nValues;                                                     \
        END(bfnn_no_variables(&w->core, nValueReferences, #T));                                                 \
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
    BEGIN_IN(fmi3GetBinary, MASK_GETTER);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    END(bfnn_no_variables(&w->core, nValueReferences, "Binary"));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    BEGIN_IN(fmi3SetBinary, MASK_SETTER);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    END(bfnn_no_variables(&w->core, nValueReferences, "Binary"));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    UNSUPPORTED(fmi3GetClock, "this FMU has no clocks.");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    UNSUPPORTED(fmi3SetClock, "this FMU has no clocks.");
}

/* The dependencies of variable vr: those of each of its elements, each independent named by its variable
   and element (1-based inside an array, 0 for a scalar), as FMI 3 lists them. */
static int fmi3_dependencies(BfnnInstance *inst, fmi3ValueReference vr, size_t *count, size_t dep_elements[],
                             fmi3ValueReference independents[], size_t ind_elements[], size_t capacity) {
    size_t n = fmi3_elements(vr), e, i, k = 0;
    const unsigned int *list;
    size_t m;
    if (n == 0 || vr >= MODEL_NR) return -1;
    for (e = 0; e < n; e++) {
        if (bfnn_dependencies(vr + (unsigned)e, inst->s.mode, &list, &m) != 0) return -1;
        for (i = 0; i < m; i++, k++) {
            unsigned int head = bfnn_fmi3_head[list[i]];
            if (k >= capacity) continue;
            if (dep_elements) dep_elements[k] = n > 1 ? e + 1 : 0;
            if (independents) independents[k] = head;
            if (ind_elements) ind_elements[k] = bfnn_fmi3_size[head] > 1 ? list[i] - head + 1 : 0;
        }
    }
    *count = k;
    return 0;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    BEGIN(fmi3GetNumberOfVariableDependencies);
    if (nDependencies == NULL ||
        fmi3_dependencies(&w->core, valueReference, nDependencies, NULL, NULL, NULL, 0) != 0)
        END(bfnn_not_supported(&w->core, "the value reference is not one of an output, derivative or event "
                                         "indicator."));
    END(BFNN_OK);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    size_t n, i;
    BEGIN(fmi3GetVariableDependencies);
    if (fmi3_dependencies(&w->core, dependent, &n, elementIndicesOfDependent, independents,
                          elementIndicesOfIndependents, nDependencies) != 0 || n != nDependencies)
        END(bfnn_not_supported(&w->core, "the value reference is not one of an output, derivative or event "
                                         "indicator, or nDependencies is wrong."));
    for (i = 0; i < n; i++)
        if (dependencyKinds) dependencyKinds[i] = fmi3Dependent;
    END(BFNN_OK);
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(fmi3GetFMUState);
    END(bfnn_get_fmu_state(&w->core, FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN(fmi3SetFMUState);
    END(bfnn_set_fmu_state(&w->core, FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(fmi3FreeFMUState);
    END(bfnn_free_fmu_state(&w->core, FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN(fmi3SerializedFMUStateSize);
    END(bfnn_serialized_size(&w->core, FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN(fmi3SerializeFMUState);
    END(bfnn_serialize(&w->core, FMUState, (unsigned char *)serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN(fmi3DeserializeFMUState);
    END(bfnn_deserialize(&w->core, (const unsigned char *)serializedState, size, FMUState));
}

/* The element value references of variables vr (an array variable: each of its elements), into out
   (room for MODEL_NR). */
static int expand(BfnnInstance *inst, const fmi3ValueReference vr[], size_t nvr, unsigned int out[], size_t *n) {
    size_t i, e, k = 0;
    if (nvr > 0 && vr == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: NULL value-reference array.", inst->function);
        return BFNN_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        size_t m = fmi3_elements(vr[i]);
        if (m == 0 || k + m > MODEL_NR) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: value reference %u is not a variable, or more "
                     "than %d elements were asked for.", inst->function, vr[i], MODEL_NR);
            return BFNN_ERROR;
        }
        for (e = 0; e < m; e++) out[k++] = vr[i] + (unsigned)e;
    }
    *n = k;
    return BFNN_OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    size_t nu, nk;
    BEGIN(fmi3GetDirectionalDerivative);
    if (expand(&w->core, unknowns, nUnknowns, w->unknowns, &nu) != BFNN_OK ||
        expand(&w->core, knowns, nKnowns, w->knowns, &nk) != BFNN_OK)
        END(BFNN_ERROR);
    END(bfnn_directional(&w->core, w->unknowns, nu, w->knowns, nk, seed, nSeed, sensitivity, nSensitivity, 0));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    size_t nu, nk;
    BEGIN(fmi3GetAdjointDerivative);
    if (expand(&w->core, unknowns, nUnknowns, w->unknowns, &nu) != BFNN_OK ||
        expand(&w->core, knowns, nKnowns, w->knowns, &nk) != BFNN_OK)
        END(BFNN_ERROR);
    END(bfnn_directional(&w->core, w->unknowns, nu, w->knowns, nk, seed, nSeed, sensitivity, nSensitivity, 1));
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED(fmi3EnterConfigurationMode, "this FMU has no structural parameters.");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED(fmi3ExitConfigurationMode, "this FMU has no structural parameters.");
}

/* The clock functions: F, then its two array parameters after (instance, valueReferences, n). */
#define CLOCK_FUNCTION(F, A, B)                                                                                 \
    fmi3Status F(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,    \
                 A, B) {                                                                                        \
        (void)valueReferences; (void)nValueReferences; (void)a; (void)b;                                        \
        UNSUPPORTED(F, "this FMU has no clocks.");                                                              \
    }
#define CLOCK_FUNCTION1(F, A)                                                                                   \
    fmi3Status F(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,    \
                 A) {                                                                                           \
        (void)valueReferences; (void)nValueReferences; (void)a;                                                 \
        UNSUPPORTED(F, "this FMU has no clocks.");                                                              \
    }
CLOCK_FUNCTION(fmi3GetIntervalDecimal, fmi3Float64 a[], fmi3IntervalQualifier b[])
CLOCK_FUNCTION1(fmi3GetShiftDecimal, fmi3Float64 a[])
CLOCK_FUNCTION(fmi3GetShiftFraction, fmi3UInt64 a[], fmi3UInt64 b[])
CLOCK_FUNCTION1(fmi3SetIntervalDecimal, const fmi3Float64 a[])
CLOCK_FUNCTION(fmi3SetIntervalFraction, const fmi3UInt64 a[], const fmi3UInt64 b[])
CLOCK_FUNCTION1(fmi3SetShiftDecimal, const fmi3Float64 a[])
CLOCK_FUNCTION(fmi3SetShiftFraction, const fmi3UInt64 a[], const fmi3UInt64 b[])

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    UNSUPPORTED(fmi3GetIntervalFraction, "this FMU has no clocks.");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    UNSUPPORTED(fmi3EvaluateDiscreteStates, "this FMU has no clocks.");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN(fmi3UpdateDiscreteStates);
    /* No discrete states and no reset maps: an event (a witness zero crossing) changes nothing. */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    END(BFNN_OK);
}

/* ---- Model exchange ------------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN(fmi3EnterContinuousTimeMode);
    w->core.s.mode = BFNN_CONTINUOUS;
    END(BFNN_OK);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    BEGIN(fmi3CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    END(BFNN_OK);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN(fmi3SetTime);
    END(bfnn_set_time(&w->core, time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN(fmi3SetContinuousStates);
    END(bfnn_set_states(&w->core, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    BEGIN(fmi3GetContinuousStateDerivatives);
    END(bfnn_get_derivatives(&w->core, derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    BEGIN(fmi3GetEventIndicators);
    END(bfnn_get_indicators(&w->core, eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN(fmi3GetContinuousStates);
    END(bfnn_get_states(&w->core, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    BEGIN(fmi3GetNominalsOfContinuousStates);
    END(bfnn_get_nominals(&w->core, nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    BEGIN(fmi3GetNumberOfEventIndicators);
    if (nEventIndicators == NULL) END(bfnn_not_supported(&w->core, "a NULL nEventIndicators."));
    *nEventIndicators = MODEL_NI;
    END(BFNN_OK);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    BEGIN(fmi3GetNumberOfContinuousStates);
    if (nContinuousStates == NULL) END(bfnn_not_supported(&w->core, "a NULL nContinuousStates."));
    *nContinuousStates = MODEL_NX;
    END(BFNN_OK);
}

/* ---- Co-simulation -------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    UNSUPPORTED(fmi3EnterStepMode, "hasEventMode is false (Step Mode follows initialization).");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    UNSUPPORTED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder is 0.");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    int status;
    BEGIN(fmi3DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    status = bfnn_do_step(&w->core, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (terminateSimulation) *terminateSimulation = w->core.s.terminate_requested ? fmi3True : fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = w->core.s.last_successful_time;
    END(status);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    UNSUPPORTED(fmi3ActivateModelPartition, "Scheduled Execution is not supported.");
}

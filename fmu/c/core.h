/* bfnn-cosim FMU core: the model instance, its integrator, its log, the FMI state machine and
 * the FMU-state functions.
 *
 * Written and owned by the bfnn-cosim project. Shared by the FMI 2.0 wrapper
 * (fmi2.c) and the FMI 3.0 wrapper (fmi3.c). It includes neither FMI
 * header: statuses are plain ints whose values coincide in FMI 2 and FMI 3
 * (OK=0, Warning=1, Discard=2, Error=3, Fatal=4).
 *
 * model_data.h is generated per model by fmu/export/c_sources.py. It defines the sizes,
 * the value-reference layout, start values, names, parameter checks and the CasADi functions.
 */
#ifndef BFNN_CORE_H
#define BFNN_CORE_H

#include <stddef.h>

/* Kind of each Float64 variable (table bfnn_kind in model_data.h), by value reference. */
#define BFNN_KIND_TIME 0
#define BFNN_KIND_STATE 1
#define BFNN_KIND_DERIVATIVE 2
#define BFNN_KIND_INPUT 3
#define BFNN_KIND_OUTPUT 4
#define BFNN_KIND_FIXED 5
#define BFNN_KIND_TUNABLE 6
#define BFNN_KIND_INDICATOR 7
#define BFNN_KIND_DISCRETE 8 /* a discrete state: changed only by the update at its timers' hits */

/* Element-wise parameter checks (table bfnn_check in model_data.h), from the blocks' declarations. */
#define BFNN_CHECK_NONE 0
#define BFNN_CHECK_POSITIVE 1
#define BFNN_CHECK_NONNEGATIVE 2

#include "model_data.h"

#define BFNN_OK 0
#define BFNN_WARNING 1
#define BFNN_DISCARD 2
#define BFNN_ERROR 3
#define BFNN_FATAL 4

/* One bit per state of the FMI state machines (FMI 2 and FMI 3, co-simulation and model exchange). */
#define BFNN_INSTANTIATED     (1u << 0)
#define BFNN_INITIALIZATION   (1u << 1)
#define BFNN_STEP             (1u << 2) /* CS: FMI 2 stepComplete, FMI 3 Step Mode */
#define BFNN_STEP_FAILED      (1u << 3) /* CS: after a doStep that returned Discard */
#define BFNN_EVENT            (1u << 4) /* ME: Event Mode */
#define BFNN_CONTINUOUS       (1u << 5) /* ME: Continuous-Time Mode */
#define BFNN_TERMINATED       (1u << 6)
#define BFNN_ERROR_STATE      (1u << 7) /* after any call that returned Error */
#define BFNN_FATAL_STATE      (1u << 8) /* after any call that returned Fatal: nothing is allowed */

/* The masks shared by both wrappers. In the error state the standard allows only what serves
   debugging or a restart: getters, the FMU-state functions, reset, free, debug logging. */
#define BFNN_MASK_ALIVE (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_STEP_FAILED | BFNN_EVENT \
                         | BFNN_CONTINUOUS | BFNN_TERMINATED)
#define BFNN_MASK_ANY_BUT_FATAL (BFNN_MASK_ALIVE | BFNN_ERROR_STATE)
#define BFNN_MASK_GET (BFNN_INITIALIZATION | BFNN_STEP | BFNN_STEP_FAILED | BFNN_EVENT | BFNN_CONTINUOUS \
                       | BFNN_TERMINATED | BFNN_ERROR_STATE)
#define BFNN_MASK_SET (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_EVENT | BFNN_CONTINUOUS)
#define BFNN_MASK_FMU_STATE BFNN_MASK_ANY_BUT_FATAL

/* Sizes padded to at least 1: C has no zero-length arrays. */
#define BFNN_NX1 (MODEL_NX > 0 ? MODEL_NX : 1)
#define BFNN_NRK (MODEL_STAGES > 0 ? MODEL_STAGES : 1) /* stage derivatives of the scheme inside doStep */
#define BFNN_ND1 (MODEL_ND > 0 ? MODEL_ND : 1)
#define BFNN_NT1 (MODEL_NT > 0 ? MODEL_NT : 1)
#define BFNN_NJ1 (MODEL_NJ > 0 ? MODEL_NJ : 1)

/* More internal steps than this in one doStep is refused before integrating (RK4: the count is known;
   it also catches doStep(t, 1e20) and an internal step of 1e-300 s). */
#define BFNN_MAX_INTERNAL_STEPS 1e9
/* The error-controlled method takes at most this many trial steps per doStep beyond the
   BFNN_TRIALS_PER_STEP * h_comm / h that a step of the maximal size h needs, then returns Discard: a
   call returns within seconds (about a microsecond per trial step of a small model) instead of
   spending up to 1e9 trials on a step that the tolerances cannot finish. */
#define BFNN_EXTRA_TRIALS 1e6
#define BFNN_TRIALS_PER_STEP 4.0

/* Length of the instantiation token stored in an FMU state (the GUID "{...}" has 38 characters; with the magic number 48 bytes). */
#define BFNN_TOKEN_LEN 44

/* Everything that defines the FMU state: plain data, copied by get/set/serialize FMU state. */
typedef struct {
    unsigned int magic;   /* BFNN_STATE_MAGIC: the first two fields identify the FMU that made the state */
    char token[BFNN_TOKEN_LEN]; /* MODEL_TOKEN of that FMU */
    double r[MODEL_NR];   /* every Float64 variable, indexed by value reference; r[0] is time */
    unsigned mode;        /* one of the BFNN_* state bits */
    int cache_valid;      /* outputs and derivatives in r[] are up to date */
    double start_time;
    double stop_time;
    int stop_time_defined;
    double last_successful_time;
    int terminate_requested; /* set after a Discard */
    double h_next;        /* next trial step of the error-controlled method [s] */
    double hit_k[BFNN_NT1]; /* per timer: the integer k of its next hit offset + k period not yet taken */
} BfnnState;

typedef void (*BfnnLogFunction)(void *wrapper, int status, const char *category, const char *message);
typedef void *(*BfnnAllocFunction)(void *wrapper, size_t size);  /* zero-initialized memory */
typedef void (*BfnnFreeFunction)(void *wrapper, void *p);

typedef struct {
    BfnnState s;
    char *instance_name;
    int logging_on;
    int model_exchange;   /* instantiated for model exchange (else co-simulation) */
    const char *function; /* the FMI function being called, for messages */
    BfnnLogFunction log;  /* set by the FMI wrapper; forwards to its logger callback */
    BfnnAllocFunction alloc;
    BfnnFreeFunction dealloc;
    void *wrapper;        /* the FMI wrapper's instance (passed to log, alloc, dealloc) */
    /* CasADi work memory, per instance so that instances can run in parallel */
    const double *arg[MODEL_SZ_ARG];
    double *res[MODEL_SZ_RES];
    long long int iw[MODEL_SZ_IW];
    double w[MODEL_SZ_W];
    double k[BFNN_NRK][BFNN_NX1];
    double xt[BFNN_NX1];
    double xe[BFNN_NX1];
    double scratch[MODEL_CHECK_SCRATCH]; /* a positive-definite parameter matrix under test */
    double zn[BFNN_ND1];    /* the discrete state after an update */
    double flags[BFNN_NT1]; /* the timers that hit at an update's instant */
    double jac[BFNN_NJ1];   /* MODEL_JAC at the current point */
} BfnnInstance;

/* Magic number and layout tag of a serialized FMU state. */
#define BFNN_STATE_MAGIC 0x62666e6eu /* "bfnn" */

/* The one entry and exit of every FMI function: the state check, and the standard's error policy
   (after Error only the calls of the error state, after Fatal none). */
int bfnn_begin(BfnnInstance *inst, unsigned allowed, const char *function);
int bfnn_end(BfnnInstance *inst, int status);

void bfnn_reset(BfnnInstance *inst);
void bfnn_log(BfnnInstance *inst, int status, const char *category, const char *fmt, ...);
int bfnn_update_cache(BfnnInstance *inst);
int bfnn_eval_f(BfnnInstance *inst, double t, const double *x, double *dx);
int bfnn_check_all_parameters(BfnnInstance *inst, const double *r);
int bfnn_get_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, double value[]);
int bfnn_set_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, const double value[]);
int bfnn_no_variables(BfnnInstance *inst, size_t nvr, const char *type);
int bfnn_not_supported(BfnnInstance *inst, const char *why);
/* fmi2SetupExperiment / fmi3EnterInitializationMode: tolerance (replaces relativeTolerance of the
   error-controlled method; ignored by RK4), start and stop time. */
int bfnn_setup_experiment(BfnnInstance *inst, int tolerance_defined, double tolerance, double start_time,
                          int stop_time_defined, double stop_time);
int bfnn_exit_initialization(BfnnInstance *inst);
int bfnn_do_step(BfnnInstance *inst, double t_comm, double h_comm);
/* Periodic updates (MODEL_NT timers), counted as integers (hit_k): the first hit not yet taken (inf
   without timers); the tolerance within which an instant near t is that hit; the first hits at the
   start time; and the discrete work of the timers due at t (the discrete states, from the values at t;
   nothing if none is due), which takes their hits. */
double bfnn_next_hit(const BfnnInstance *inst);
double bfnn_hit_tol(double t);
void bfnn_first_hits(BfnnInstance *inst, double t0);
int bfnn_discrete_update(BfnnInstance *inst, double t);
int bfnn_terminate(BfnnInstance *inst);
const char *bfnn_variable_name(unsigned int vr);
int bfnn_variable_kind(unsigned int vr); /* BFNN_KIND_*, -1 for an unknown value reference */
/* Value references an output or derivative depends on: in Initialization Mode the InitialUnknown
   dependencies (inputs, states, parameters, time), otherwise the Step Mode ones (inputs, states, time). */
int bfnn_dependencies(unsigned int vr, unsigned mode, const unsigned int **list, size_t *n);

/* Directional (sensitivity = J seed) or, with adjoint, adjoint (sensitivity = J^T seed) derivatives of
   derivatives and outputs (unknowns) with respect to states and inputs (knowns), exactly from the CasADi
   Jacobian of the model at the current time, states, inputs, parameters and discrete states. */
int bfnn_directional(BfnnInstance *inst, const unsigned int unknowns[], size_t n_unknowns,
                     const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                     double sensitivity[], size_t n_sensitivity, int adjoint);

/* FMU state, shared by FMI 2 and FMI 3 (an FMU state is a BfnnState allocated by inst->alloc). */
int bfnn_get_fmu_state(BfnnInstance *inst, void **state);
int bfnn_set_fmu_state(BfnnInstance *inst, const void *state);
int bfnn_free_fmu_state(BfnnInstance *inst, void **state);
int bfnn_serialized_size(BfnnInstance *inst, const void *state, size_t *size);
int bfnn_serialize(BfnnInstance *inst, const void *state, unsigned char *buffer, size_t size);
int bfnn_deserialize(BfnnInstance *inst, const unsigned char *buffer, size_t size, void **state);

/* Model exchange. */
int bfnn_set_time(BfnnInstance *inst, double t);
int bfnn_set_states(BfnnInstance *inst, const double x[], size_t nx);
int bfnn_get_states(BfnnInstance *inst, double x[], size_t nx);
int bfnn_get_derivatives(BfnnInstance *inst, double dx[], size_t nx);
int bfnn_get_nominals(BfnnInstance *inst, double nominals[], size_t nx);
int bfnn_get_indicators(BfnnInstance *inst, double z[], size_t ni);

#endif

/* bfnn-cosim FMU core: the model instance, its integrator and its log.
 *
 * Written and owned by the bfnn-cosim project. Shared by the FMI 2.0 wrapper
 * (fmi2.c) and the FMI 3.0 wrapper (fmi3.c). It includes neither FMI
 * header: statuses are plain ints whose values coincide in FMI 2 and FMI 3
 * (OK=0, Warning=1, Discard=2, Error=3, Fatal=4).
 *
 * model_data.h is generated per model by fmu/export_c.py. It defines the sizes,
 * the value-reference layout, start values, names and the CasADi functions.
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

#include "model_data.h"

#define BFNN_OK 0
#define BFNN_WARNING 1
#define BFNN_DISCARD 2
#define BFNN_ERROR 3
#define BFNN_FATAL 4

/* One bit per state of the FMI co-simulation state machine (FMI 2 and FMI 3). */
#define BFNN_INSTANTIATED     (1u << 0)
#define BFNN_INITIALIZATION   (1u << 1)
#define BFNN_STEP             (1u << 2) /* FMI 2 stepComplete, FMI 3 Step Mode */
#define BFNN_STEP_FAILED      (1u << 3) /* after a doStep that returned Discard */
#define BFNN_TERMINATED       (1u << 4)
#define BFNN_ERROR_STATE      (1u << 5)
#define BFNN_ANY_BUT_FATAL    (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_STEP_FAILED \
                               | BFNN_TERMINATED | BFNN_ERROR_STATE)

/* Sizes padded to at least 1: C has no zero-length arrays. */
#define BFNN_NX1 (MODEL_NX > 0 ? MODEL_NX : 1)
#define BFNN_NRK 7 /* stages kept for Dormand-Prince; RK4 uses the first four */

/* Everything that defines the FMU state: plain data, copied by get/set/serialize FMU state. */
typedef struct {
    double r[MODEL_NR];   /* every Float64 variable, indexed by value reference; r[0] is time */
    unsigned mode;        /* one of the BFNN_* state bits */
    int cache_valid;      /* outputs and derivatives in r[] are up to date */
    double start_time;
    double stop_time;
    int stop_time_defined;
    double last_successful_time;
    int terminate_requested; /* set after a Discard */
    double h_next;        /* next trial step of the error-controlled method [s] */
} BfnnState;

typedef void (*BfnnLogFunction)(void *instance, int status, const char *category, const char *message);

typedef struct {
    BfnnState s;
    char *instance_name;
    int logging_on;
    BfnnLogFunction log;  /* set by the FMI wrapper; forwards to its logger callback */
    void *wrapper;        /* the FMI wrapper's instance (passed to log) */
    /* CasADi work memory, per instance so that instances can run in parallel */
    const double *arg[MODEL_SZ_ARG];
    double *res[MODEL_SZ_RES];
    long long int iw[MODEL_SZ_IW];
    double w[MODEL_SZ_W];
    double k[BFNN_NRK][BFNN_NX1];
    double x0[BFNN_NX1];
    double xt[BFNN_NX1];
    double xe[BFNN_NX1];
} BfnnInstance;

/* Magic number and layout tag of a serialized FMU state. */
#define BFNN_STATE_MAGIC 0x62666e6eu /* "bfnn" */

void bfnn_reset(BfnnInstance *inst);
void bfnn_log(BfnnInstance *inst, int status, const char *category, const char *fmt, ...);
int bfnn_check_mode(BfnnInstance *inst, unsigned allowed, const char *function);
int bfnn_update_cache(BfnnInstance *inst);
int bfnn_get_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, double value[]);
int bfnn_set_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, const double value[]);
int bfnn_exit_initialization(BfnnInstance *inst);
/* The importer's tolerance replaces relativeTolerance of the error-controlled method (ignored by RK4). */
void bfnn_set_tolerance(BfnnInstance *inst, int defined, double tolerance);
int bfnn_do_step(BfnnInstance *inst, double t_comm, double h_comm);
size_t bfnn_serialized_size(void);
void bfnn_serialize(const BfnnState *state, unsigned char *buffer);
int bfnn_deserialize(BfnnInstance *inst, const unsigned char *buffer, size_t size, BfnnState *state);
const char *bfnn_variable_name(unsigned int vr);
/* Value references an output or derivative depends on: in Initialization Mode the InitialUnknown
   dependencies (inputs, states, parameters, time), otherwise the Step Mode ones (inputs, states, time). */
int bfnn_dependencies(unsigned int vr, unsigned mode, const unsigned int **list, size_t *n);

#endif

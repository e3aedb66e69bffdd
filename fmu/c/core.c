/* bfnn-cosim FMU core: the state machine, variable access, parameter checks, model exchange.
 *
 * Written and owned by the bfnn-cosim project. See core.h. The integrator inside doStep is in
 * step.c, the FMU-state functions in state.c.
 *
 * The model is  xdot = f(t, x, u, p, d),  y = g(t, x, u, p, d)  (and, for model exchange, the event
 * indicators  z = e(t, x, u, p, d))  with CasADi-generated f, g and e (MODEL_F, MODEL_G, MODEL_E); the
 * discrete states d change only at the hits of their timers, d = update(t, x, u, p, d, flags).
 */
#define BFNN_MODEL_DATA_TABLES
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *bfnn_variable_name(unsigned int vr) {
    return vr < MODEL_NR ? bfnn_names[vr] : "?";
}

int bfnn_variable_kind(unsigned int vr) {
    return vr < MODEL_NR ? bfnn_kind[vr] : -1;
}

int bfnn_dependencies(unsigned int vr, unsigned mode, const unsigned int **list, size_t *n) {
    if (vr >= MODEL_NR || (bfnn_kind[vr] != BFNN_KIND_OUTPUT && bfnn_kind[vr] != BFNN_KIND_DERIVATIVE &&
                           bfnn_kind[vr] != BFNN_KIND_INDICATOR))
        return -1;
    if (mode == BFNN_INITIALIZATION) {
        *list = bfnn_init_dep_vr + bfnn_init_dep_offset[vr];
        *n = (size_t)(bfnn_init_dep_offset[vr + 1] - bfnn_init_dep_offset[vr]);
    } else {
        *list = bfnn_dep_vr + bfnn_dep_offset[vr];
        *n = (size_t)(bfnn_dep_offset[vr + 1] - bfnn_dep_offset[vr]);
    }
    return 0;
}

void bfnn_reset(BfnnInstance *inst) {
    memset(&inst->s, 0, sizeof(inst->s));
    inst->s.magic = BFNN_STATE_MAGIC;
    strncpy(inst->s.token, MODEL_TOKEN, BFNN_TOKEN_LEN - 1);
    memcpy(inst->s.r, bfnn_start, sizeof(inst->s.r));
    inst->s.mode = BFNN_INSTANTIATED;
    inst->s.h_next = 0.0;
}

void bfnn_log(BfnnInstance *inst, int status, const char *category, const char *fmt, ...) {
    char text[1024];
    char escaped[2048];
    size_t i, j;
    va_list ap;
    if (!inst->log) return;
    /* Errors, discards and warnings are always reported; debug messages only on request. */
    if (status == BFNN_OK && !inst->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof(text), fmt, ap);
    va_end(ap);
    /* The FMI logger treats the message as a printf format: escape '%'. */
    for (i = 0, j = 0; text[i] != '\0' && j + 2 < sizeof(escaped); i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->log(inst->wrapper, status, category, escaped);
}

static const char *mode_name(unsigned mode) {
    switch (mode) {
        case BFNN_INSTANTIATED: return "Instantiated";
        case BFNN_INITIALIZATION: return "Initialization Mode";
        case BFNN_STEP: return "Step Mode";
        case BFNN_STEP_FAILED: return "Step Failed (after a discarded doStep)";
        case BFNN_EVENT: return "Event Mode";
        case BFNN_CONTINUOUS: return "Continuous-Time Mode";
        case BFNN_TERMINATED: return "Terminated";
        case BFNN_ERROR_STATE: return "Error (a call returned Error: reset the instance or restore an FMU state)";
        default: return "Fatal (a call returned Fatal: only freeing the instance is left)";
    }
}

int bfnn_begin(BfnnInstance *inst, unsigned allowed, const char *function) {
    inst->function = function;
    if (inst->s.mode & allowed) return 1;
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s must not be called in state %s (see the FMI state machine).",
             function, mode_name(inst->s.mode));
    return 0;
}

int bfnn_end(BfnnInstance *inst, int status) {
    /* An Error ends the simulation of this instance and a Fatal every use of it (FMI 2 2.1.3, FMI 3 2.2.3). */
    if (status == BFNN_ERROR && inst->s.mode != BFNN_FATAL_STATE) inst->s.mode = BFNN_ERROR_STATE;
    else if (status == BFNN_FATAL) inst->s.mode = BFNN_FATAL_STATE;
    return status;
}

int bfnn_not_supported(BfnnInstance *inst, const char *why) {
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s is not supported: %s", inst->function, why);
    return BFNN_ERROR;
}

int bfnn_no_variables(BfnnInstance *inst, size_t nvr, const char *type) {
    if (nvr == 0) return BFNN_OK;
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: this FMU has no %s variables.", inst->function, type);
    return BFNN_ERROR;
}

static int model_eval(BfnnInstance *inst, int (*fun)(const double **, double **, long long int *, double *, int),
                      double t, const double *x, double *out) {
    inst->arg[0] = &t;
    inst->arg[1] = x;
    inst->arg[2] = inst->s.r + MODEL_VR_U;
    inst->arg[3] = inst->s.r + MODEL_VR_P;
    inst->arg[4] = inst->s.r + MODEL_VR_D;
    inst->res[0] = out;
    return fun(inst->arg, inst->res, inst->iw, inst->w, 0);
}

/* Two instants closer than this are one hit: communication points are sums of steps, so a few units
   in the last place of t, and at most 1e-9 |t| as before; but never more than a millionth of the
   shortest period, so that at a large absolute time (1e7 s, where 1e-9 |t| is a 10 ms period) a
   communication point between two hits is not taken for one. */
double bfnn_hit_tol(double t) {
    double a = fabs(t), tol = 1e-9 * fmax(1.0, a);
#if MODEL_NT > 0
    int j;
    for (j = 0; j < MODEL_NT; j++) tol = fmin(tol, 1e-6 * bfnn_timer_period[j]);
#endif
    return fmax(tol, 4.0 * (nextafter(a, INFINITY) - a));
}

#if MODEL_NT > 0
static double hit_time(const BfnnInstance *inst, int j) {
    return bfnn_timer_offset[j] + inst->s.hit_k[j] * bfnn_timer_period[j];
}
#endif

double bfnn_next_hit(const BfnnInstance *inst) {
    double best = INFINITY;
#if MODEL_NT > 0
    int j;
    for (j = 0; j < MODEL_NT; j++) best = fmin(best, hit_time(inst, j));
#else
    (void)inst;
#endif
    return best;
}

void bfnn_first_hits(BfnnInstance *inst, double t0) {
#if MODEL_NT > 0
    int j;
    double tol = bfnn_hit_tol(t0);
    for (j = 0; j < MODEL_NT; j++) {  /* the first k with offset + k period >= t0 - tol (k >= 0) */
        double k = ceil((t0 - bfnn_timer_offset[j]) / bfnn_timer_period[j]);
        if (!(k > 0.0)) k = 0.0;
        inst->s.hit_k[j] = k;
        while (inst->s.hit_k[j] > 0.0 && hit_time(inst, j) - bfnn_timer_period[j] >= t0 - tol) inst->s.hit_k[j] -= 1.0;
        while (hit_time(inst, j) < t0 - tol) inst->s.hit_k[j] += 1.0;
    }
#else
    (void)inst; (void)t0;
#endif
}

int bfnn_discrete_update(BfnnInstance *inst, double t) {
#if MODEL_NT > 0
    int j, any = 0;
    double tol = bfnn_hit_tol(t);
    for (j = 0; j < MODEL_NT; j++) {
        inst->flags[j] = hit_time(inst, j) <= t + tol ? 1.0 : 0.0;
        any |= inst->flags[j] > 0.5;
    }
    if (!any) return BFNN_OK;
    inst->arg[5] = inst->flags;
    if (model_eval(inst, MODEL_UPDATE, t, inst->s.r + MODEL_VR_X, inst->zn) != 0) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the discrete update failed at t=%.17g.", t);
        return BFNN_ERROR;
    }
    memcpy(inst->s.r + MODEL_VR_D, inst->zn, sizeof(double) * MODEL_ND);
    for (j = 0; j < MODEL_NT; j++)
        if (inst->flags[j] > 0.5) inst->s.hit_k[j] += 1.0;
    inst->s.cache_valid = 0;
#else
    (void)inst; (void)t;
#endif
    return BFNN_OK;
}

int bfnn_eval_f(BfnnInstance *inst, double t, const double *x, double *dx) {
    return model_eval(inst, MODEL_F, t, x, dx);
}

int bfnn_update_cache(BfnnInstance *inst) {
    double *r = inst->s.r;
    if (inst->s.cache_valid) return BFNN_OK;
    if (model_eval(inst, MODEL_F, r[0], r + MODEL_VR_X, r + MODEL_VR_DX) != 0 ||
        model_eval(inst, MODEL_G, r[0], r + MODEL_VR_X, r + MODEL_VR_Y) != 0
#if MODEL_NI > 0
        || model_eval(inst, MODEL_E, r[0], r + MODEL_VR_X, r + MODEL_VR_Z) != 0
#endif
    ) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the model functions failed at t=%.17g.", r[0]);
        return BFNN_ERROR;
    }
    inst->s.cache_valid = 1;
    return BFNN_OK;
}

static int check_vrs(BfnnInstance *inst, const unsigned int vr[], size_t nvr, const void *value) {
    size_t i;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: NULL value-reference or value array.", inst->function);
        return BFNN_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MODEL_NR) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: unknown value reference %u of a Float64/Real "
                     "variable.", inst->function, vr[i]);
            return BFNN_ERROR;
        }
    }
    return BFNN_OK;
}

int bfnn_get_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, double value[]) {
    size_t i;
    int status = check_vrs(inst, vr, nvr, value);
    if (status != BFNN_OK) return status;
    for (i = 0; i < nvr; i++) {
        int kind = bfnn_kind[vr[i]];
        if (kind == BFNN_KIND_DERIVATIVE || kind == BFNN_KIND_OUTPUT || kind == BFNN_KIND_INDICATOR) {
            status = bfnn_update_cache(inst);
            if (status != BFNN_OK) return status;
            break;
        }
    }
    for (i = 0; i < nvr; i++) value[i] = inst->s.r[vr[i]];
    return BFNN_OK;
}

static int settable(unsigned mode, int kind) {
    switch (kind) {
        case BFNN_KIND_INPUT:
            return (mode & (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_EVENT | BFNN_CONTINUOUS)) != 0;
        case BFNN_KIND_TUNABLE: /* between communication steps, or in Event Mode */
            return (mode & (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP | BFNN_EVENT)) != 0;
        case BFNN_KIND_STATE:
        case BFNN_KIND_DISCRETE: /* its start value, before the updates at the start time */
        case BFNN_KIND_FIXED:
            return (mode & (BFNN_INSTANTIATED | BFNN_INITIALIZATION)) != 0;
        default:
            return 0; /* time, derivatives, outputs and event indicators are calculated */
    }
}

static int element_ok(int check, double v) {
    return check == BFNN_CHECK_POSITIVE ? v > 0.0 : check == BFNN_CHECK_NONNEGATIVE ? v >= 0.0 : 1;
}

/* Cholesky of the n x n matrix a (overwritten): 1 if it is symmetric positive definite. */
static int positive_definite(double *a, int n) {
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++)
            if (fabs(a[i * n + j] - a[j * n + i]) > 1e-12 * fmax(1.0, fmax(fabs(a[i * n + j]), fabs(a[j * n + i]))))
                return 0;
    for (j = 0; j < n; j++) {
        double d = a[j * n + j];
        for (k = 0; k < j; k++) d -= a[j * n + k] * a[j * n + k];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        a[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = a[i * n + j];
            for (k = 0; k < j; k++) s -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = s / d;
        }
    }
    return 1;
}

/* Group g (a positive-definite matrix parameter) with the values of this call in place of r[]. */
static int group_ok(BfnnInstance *inst, int g, const double *r, const unsigned int vr[], size_t nvr,
                    const double value[]) {
    unsigned first = bfnn_group_first[g];
    int n = (int)bfnn_group_dim[g];
    size_t i;
    memcpy(inst->scratch, r + first, sizeof(double) * (size_t)(n * n));
    for (i = 0; i < nvr; i++)
        if (vr[i] >= first && vr[i] < first + (unsigned)(n * n)) inst->scratch[vr[i] - first] = value[i];
    return positive_definite(inst->scratch, n);
}

static const char *check_text(int check) {
    return check == BFNN_CHECK_POSITIVE ? "must be > 0" : "must be >= 0";
}

/* The declared checks of the parameters: each element, and each positive-definite matrix touched. */
static int check_values(BfnnInstance *inst, const double *r, const unsigned int vr[], size_t nvr,
                        const double value[]) {
    size_t i, j;
    for (i = 0; i < nvr; i++) {
        int check = bfnn_check[vr[i]];
        if (!isfinite(value[i])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: variable '%s' must be set to a finite value, got %g.",
                     inst->function, bfnn_names[vr[i]], value[i]);
            return BFNN_ERROR;
        }
        if (!element_ok(check, value[i])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError",
                     "%s: parameter '%s' %s (declared check of its block), got %.17g; the value was not set.",
                     inst->function, bfnn_names[vr[i]], check_text(check), value[i]);
            return BFNN_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) {
        int g = (int)bfnn_group[vr[i]] - 1;
        if (g < 0) continue;
        for (j = 0; j < i; j++)
            if ((int)bfnn_group[vr[j]] - 1 == g) break;
        if (j < i) continue; /* this matrix was checked already */
        if (!group_ok(inst, g, r, vr, nvr, value)) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError",
                     "%s: parameter '%s' must be a symmetric positive-definite matrix (declared check of its "
                     "block); setting '%s' would break that, so nothing was set.", inst->function,
                     bfnn_group_names[g], bfnn_names[vr[i]]);
            return BFNN_ERROR;
        }
    }
    return BFNN_OK;
}

int bfnn_set_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, const double value[]) {
    size_t i;
    int status = check_vrs(inst, vr, nvr, value);
    if (status != BFNN_OK) return status;
    /* Check everything first so that a rejected call changes nothing. */
    for (i = 0; i < nvr; i++) {
        if (!settable(inst->s.mode, bfnn_kind[vr[i]])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError",
                     "%s: variable '%s' (value reference %u) cannot be set in state %s: states and fixed "
                     "parameters only before initialization ends, inputs and tunable parameters also after it; "
                     "outputs, derivatives and time never.",
                     inst->function, bfnn_names[vr[i]], vr[i], mode_name(inst->s.mode));
            return BFNN_ERROR;
        }
    }
    status = check_values(inst, inst->s.r, vr, nvr, value);
    if (status != BFNN_OK) return status;
    for (i = 0; i < nvr; i++) inst->s.r[vr[i]] = value[i];
    if (nvr > 0) inst->s.cache_valid = 0;
    return BFNN_OK;
}

/* Every parameter of r against its declared checks (a deserialized FMU state). */
int bfnn_check_all_parameters(BfnnInstance *inst, const double *r) {
    unsigned int vr;
    for (vr = 0; vr < MODEL_NR; vr++) {
        int kind = bfnn_kind[vr];
        if (kind != BFNN_KIND_FIXED && kind != BFNN_KIND_TUNABLE) continue;
        if (check_values(inst, r, &vr, 1, r + vr) != BFNN_OK) return BFNN_ERROR;
    }
    return BFNN_OK;
}

/* Row of an unknown (derivative, output) and column of a known (state, input) in MODEL_JAC, or -1. */
static int jac_row(unsigned int vr) {
    if (vr >= MODEL_VR_DX && vr < MODEL_VR_DX + MODEL_NX) return (int)(vr - MODEL_VR_DX);
    if (vr >= MODEL_VR_Y && vr < MODEL_VR_Y + MODEL_NY) return MODEL_NX + (int)(vr - MODEL_VR_Y);
    return -1;
}

static int jac_col(unsigned int vr) {
    if (vr >= MODEL_VR_X && vr < MODEL_VR_X + MODEL_NX) return (int)(vr - MODEL_VR_X);
    if (vr >= MODEL_VR_U && vr < MODEL_VR_U + MODEL_NU) return MODEL_NX + (int)(vr - MODEL_VR_U);
    return -1;
}

int bfnn_directional(BfnnInstance *inst, const unsigned int unknowns[], size_t n_unknowns,
                     const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                     double sensitivity[], size_t n_sensitivity, int adjoint) {
    size_t i, j;
    const size_t rows = MODEL_NX + MODEL_NY;
    size_t want_seed = adjoint ? n_unknowns : n_knowns, want_sens = adjoint ? n_knowns : n_unknowns;
    if ((n_unknowns > 0 && unknowns == NULL) || (n_knowns > 0 && knowns == NULL) || (n_seed > 0 && seed == NULL) ||
        (n_sensitivity > 0 && sensitivity == NULL) || n_seed != want_seed || n_sensitivity != want_sens) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: needs %lu seeds and room for %lu sensitivities (%lu "
                 "unknowns, %lu knowns), got %lu and %lu (or a NULL array).", inst->function,
                 (unsigned long)want_seed, (unsigned long)want_sens, (unsigned long)n_unknowns,
                 (unsigned long)n_knowns, (unsigned long)n_seed, (unsigned long)n_sensitivity);
        return BFNN_ERROR;
    }
    for (i = 0; i < n_unknowns; i++) {
        if (jac_row(unknowns[i]) < 0) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: unknown %u ('%s') is not a state derivative or an "
                     "output; derivatives are provided of those only.", inst->function, unknowns[i],
                     bfnn_variable_name(unknowns[i]));
            return BFNN_ERROR;
        }
    }
    for (j = 0; j < n_knowns; j++) {
        if (jac_col(knowns[j]) < 0) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: known %u ('%s') is not a continuous state or an "
                     "input; derivatives are provided with respect to those only.", inst->function, knowns[j],
                     bfnn_variable_name(knowns[j]));
            return BFNN_ERROR;
        }
    }
    if (model_eval(inst, MODEL_JAC, inst->s.r[0], inst->s.r + MODEL_VR_X, inst->jac) != 0) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the model Jacobian failed at t=%.17g.",
                 inst->s.r[0]);
        return BFNN_ERROR;
    }
    for (i = 0; i < n_sensitivity; i++) sensitivity[i] = 0.0;
    for (i = 0; i < n_unknowns; i++) {
        size_t row = (size_t)jac_row(unknowns[i]);
        for (j = 0; j < n_knowns; j++) {
            double a = inst->jac[row + rows * (size_t)jac_col(knowns[j])];
            if (adjoint) sensitivity[j] += a * seed[i];
            else sensitivity[i] += a * seed[j];
        }
    }
    return BFNN_OK;
}

int bfnn_setup_experiment(BfnnInstance *inst, int tolerance_defined, double tolerance, double start_time,
                          int stop_time_defined, double stop_time) {
    if (!isfinite(start_time)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: startTime must be finite, got %g.", inst->function,
                 start_time);
        return BFNN_ERROR;
    }
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: stopTime must be finite and >= startTime %.17g, got %g.",
                 inst->function, start_time, stop_time);
        return BFNN_ERROR;
    }
    if (tolerance_defined && !(tolerance > 0.0 && isfinite(tolerance))) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the tolerance (a relative tolerance) must be finite and "
                 "> 0, got "
                 "%g; pass toleranceDefined = false to keep the FMU's own.", inst->function, tolerance);
        return BFNN_ERROR;
    }
#if MODEL_METHOD == 1
    if (tolerance_defined && isfinite(tolerance) && tolerance > 0.0) inst->s.r[MODEL_VR_RTOL] = tolerance;
#endif
    inst->s.start_time = start_time;
    inst->s.r[0] = start_time;
    inst->s.stop_time_defined = stop_time_defined ? 1 : 0;
    inst->s.stop_time = stop_time_defined ? stop_time : 0.0;
    inst->s.cache_valid = 0;
    return BFNN_OK;
}

int bfnn_exit_initialization(BfnnInstance *inst) {
    int i;
    inst->s.cache_valid = 0;
    for (i = 0; i < MODEL_NX; i++) {
        if (!isfinite(inst->s.r[MODEL_VR_X + i])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the initial state '%s' is not finite.", inst->function,
                     bfnn_names[MODEL_VR_X + i]);
            return BFNN_ERROR;
        }
    }
    inst->s.h_next = 0.0;
    inst->s.last_successful_time = inst->s.r[0];
    bfnn_first_hits(inst, inst->s.r[0]);
    if (bfnn_discrete_update(inst, inst->s.r[0]) != BFNN_OK) return BFNN_ERROR; /* the hits at the start time */
    if (bfnn_update_cache(inst) != BFNN_OK) return BFNN_ERROR;
    inst->s.mode = inst->model_exchange ? BFNN_EVENT : BFNN_STEP;
    return BFNN_OK;
}

int bfnn_terminate(BfnnInstance *inst) {
    inst->s.mode = BFNN_TERMINATED;
    return BFNN_OK;
}

/* Model exchange: the importer's integrator sets time and states and reads derivatives and indicators. */

static int check_size(BfnnInstance *inst, const void *array, size_t n, size_t expected, const char *what) {
    if (n != expected || (n > 0 && array == NULL)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: needs an array of the %lu %s, got %lu elements%s.",
                 inst->function, (unsigned long)expected, what, (unsigned long)n, array ? "" : " (NULL)");
        return BFNN_ERROR;
    }
    return BFNN_OK;
}

int bfnn_set_time(BfnnInstance *inst, double t) {
    if (!isfinite(t)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: time must be finite, got %g.", inst->function, t);
        return BFNN_ERROR;
    }
    inst->s.r[0] = t;
    inst->s.cache_valid = 0;
    return BFNN_OK;
}

int bfnn_set_states(BfnnInstance *inst, const double x[], size_t nx) {
    size_t i;
    if (check_size(inst, x, nx, MODEL_NX, "continuous states") != BFNN_OK) return BFNN_ERROR;
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: state '%s' must be finite, got %g.", inst->function,
                     bfnn_names[MODEL_VR_X + i], x[i]);
            return BFNN_ERROR;
        }
    }
    memcpy(inst->s.r + MODEL_VR_X, x, sizeof(double) * nx);
    inst->s.cache_valid = 0;
    return BFNN_OK;
}

int bfnn_get_states(BfnnInstance *inst, double x[], size_t nx) {
    if (check_size(inst, x, nx, MODEL_NX, "continuous states") != BFNN_OK) return BFNN_ERROR;
    memcpy(x, inst->s.r + MODEL_VR_X, sizeof(double) * nx);
    return BFNN_OK;
}

int bfnn_get_derivatives(BfnnInstance *inst, double dx[], size_t nx) {
    if (check_size(inst, dx, nx, MODEL_NX, "state derivatives") != BFNN_OK) return BFNN_ERROR;
    if (bfnn_update_cache(inst) != BFNN_OK) return BFNN_ERROR;
    memcpy(dx, inst->s.r + MODEL_VR_DX, sizeof(double) * nx);
    return BFNN_OK;
}

int bfnn_get_nominals(BfnnInstance *inst, double nominals[], size_t nx) {
    size_t i;
    if (check_size(inst, nominals, nx, MODEL_NX, "state nominals") != BFNN_OK) return BFNN_ERROR;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return BFNN_OK;
}

int bfnn_get_indicators(BfnnInstance *inst, double z[], size_t ni) {
    if (check_size(inst, z, ni, MODEL_NI, "event indicators") != BFNN_OK) return BFNN_ERROR;
#if MODEL_NI > 0
    if (bfnn_update_cache(inst) != BFNN_OK) return BFNN_ERROR;
    memcpy(z, inst->s.r + MODEL_VR_Z, sizeof(double) * ni);
#endif
    return BFNN_OK;
}

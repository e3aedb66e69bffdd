/* bfnn-cosim FMU core: variable access, integration inside doStep, FMU state.
 *
 * Written and owned by the bfnn-cosim project. See core.h.
 *
 * The model is  xdot = f(t, x, u, p),  y = g(t, x, u, p)  with CasADi-generated
 * f and g (MODEL_F, MODEL_G). Inputs are held constant over a communication step
 * (zero-order hold). The integrator is either classical RK4 with the fixed internal
 * step r[MODEL_VR_H] (whole steps, then one short last step) or, with
 * MODEL_METHOD == 1, Dormand-Prince 5(4) with error control and the maximal step
 * r[MODEL_VR_H].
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

int bfnn_dependencies(unsigned int vr, unsigned mode, const unsigned int **list, size_t *n) {
    if (vr >= MODEL_NR || (bfnn_kind[vr] != BFNN_KIND_OUTPUT && bfnn_kind[vr] != BFNN_KIND_DERIVATIVE)) return -1;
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
        case BFNN_TERMINATED: return "Terminated";
        case BFNN_ERROR_STATE: return "Error";
        default: return "Fatal";
    }
}

int bfnn_check_mode(BfnnInstance *inst, unsigned allowed, const char *function) {
    if (inst->s.mode & allowed) return 1;
    bfnn_log(inst, BFNN_ERROR, "logStatusError",
             "%s must not be called in state %s (see the FMI state machine).", function,
             mode_name(inst->s.mode));
    return 0;
}

static int all_finite(const double *v, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* dx = f(t, x, u, p). Returns 0 on success. */
static int eval_f(BfnnInstance *inst, double t, const double *x, double *dx) {
    inst->arg[0] = &t;
    inst->arg[1] = x;
    inst->arg[2] = inst->s.r + MODEL_VR_U;
    inst->arg[3] = inst->s.r + MODEL_VR_P;
    inst->res[0] = dx;
    return MODEL_F(inst->arg, inst->res, inst->iw, inst->w, 0);
}

static int eval_g(BfnnInstance *inst, double t, const double *x, double *y) {
    inst->arg[0] = &t;
    inst->arg[1] = x;
    inst->arg[2] = inst->s.r + MODEL_VR_U;
    inst->arg[3] = inst->s.r + MODEL_VR_P;
    inst->res[0] = y;
    return MODEL_G(inst->arg, inst->res, inst->iw, inst->w, 0);
}

int bfnn_update_cache(BfnnInstance *inst) {
    double *r = inst->s.r;
    if (inst->s.cache_valid) return BFNN_OK;
    if (eval_f(inst, r[0], r + MODEL_VR_X, r + MODEL_VR_DX) != 0 ||
        eval_g(inst, r[0], r + MODEL_VR_X, r + MODEL_VR_Y) != 0) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the model functions failed at t=%.17g.", r[0]);
        return BFNN_ERROR;
    }
    inst->s.cache_valid = 1;
    return BFNN_OK;
}

int bfnn_get_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, double value[]) {
    size_t i;
    int status;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Getting variables: NULL value-reference or value array.");
        return BFNN_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MODEL_NR) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "Unknown value reference %u of a Float64/Real variable.", vr[i]);
            return BFNN_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) {
        int kind = bfnn_kind[vr[i]];
        if (kind == BFNN_KIND_DERIVATIVE || kind == BFNN_KIND_OUTPUT) {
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
        case BFNN_KIND_TUNABLE:
            return (mode & (BFNN_INSTANTIATED | BFNN_INITIALIZATION | BFNN_STEP)) != 0;
        case BFNN_KIND_STATE:
        case BFNN_KIND_FIXED:
            return (mode & (BFNN_INSTANTIATED | BFNN_INITIALIZATION)) != 0;
        default:
            return 0; /* time, derivatives and outputs are calculated */
    }
}

int bfnn_set_real(BfnnInstance *inst, const unsigned int vr[], size_t nvr, const double value[]) {
    size_t i;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Setting variables: NULL value-reference or value array.");
        return BFNN_ERROR;
    }
    /* Check everything first so that a rejected call changes nothing. */
    for (i = 0; i < nvr; i++) {
        int kind;
        if (vr[i] >= MODEL_NR) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "Unknown value reference %u of a Float64/Real variable.", vr[i]);
            return BFNN_ERROR;
        }
        kind = bfnn_kind[vr[i]];
        if (!settable(inst->s.mode, kind)) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError",
                     "Variable '%s' (value reference %u) cannot be set in state %s: only inputs and tunable "
                     "parameters can be set after initialization; outputs, derivatives and time never.",
                     bfnn_names[vr[i]], vr[i], mode_name(inst->s.mode));
            return BFNN_ERROR;
        }
        if (!isfinite(value[i])) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "Variable '%s' must be set to a finite value, got %g.",
                     bfnn_names[vr[i]], value[i]);
            return BFNN_ERROR;
        }
        if (bfnn_positive[vr[i]] && !(value[i] > 0.0)) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "Variable '%s' must be > 0, got %g.",
                     bfnn_names[vr[i]], value[i]);
            return BFNN_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) inst->s.r[vr[i]] = value[i];
    if (nvr > 0) inst->s.cache_valid = 0;
    return BFNN_OK;
}

void bfnn_set_tolerance(BfnnInstance *inst, int defined, double tolerance) {
#if MODEL_METHOD == 1
    if (defined && isfinite(tolerance) && tolerance > 0.0) inst->s.r[MODEL_VR_RTOL] = tolerance;
#else
    (void)inst;
    (void)defined;
    (void)tolerance;
#endif
}

int bfnn_exit_initialization(BfnnInstance *inst) {
    inst->s.cache_valid = 0;
    if (!all_finite(inst->s.r + MODEL_VR_X, MODEL_NX)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "The initial state is not finite.");
        return BFNN_ERROR;
    }
    inst->s.h_next = 0.0;
    inst->s.last_successful_time = inst->s.r[0];
    return bfnn_update_cache(inst);
}

#if MODEL_METHOD == 0
/* One classical RK4 step of size h from (t, x) into xn. */
static int rk4_step(BfnnInstance *inst, double t, const double *x, double h, double *xn) {
    int i;
    double (*k)[BFNN_NX1] = inst->k;
    double *xt = inst->xt;
    if (eval_f(inst, t, x, k[0])) return -1;
    for (i = 0; i < MODEL_NX; i++) xt[i] = x[i] + 0.5 * h * k[0][i];
    if (eval_f(inst, t + 0.5 * h, xt, k[1])) return -1;
    for (i = 0; i < MODEL_NX; i++) xt[i] = x[i] + 0.5 * h * k[1][i];
    if (eval_f(inst, t + 0.5 * h, xt, k[2])) return -1;
    for (i = 0; i < MODEL_NX; i++) xt[i] = x[i] + h * k[2][i];
    if (eval_f(inst, t + h, xt, k[3])) return -1;
    for (i = 0; i < MODEL_NX; i++)
        xn[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    return 0;
}

#else
/* Dormand-Prince 5(4) tableau; the 5th-order solution is the 7th stage point (FSAL). */
static const double DP_C[7] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
static const double DP_A[7][6] = {
    {0},
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
static const double DP_E[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                               -1.0 / 40};

/* One Dormand-Prince trial step; returns the scaled RMS error estimate (or INFINITY). */
static double dp_step(BfnnInstance *inst, double t, const double *x, double h, double *xn, double rtol,
                      double atol) {
    int s, j, i;
    double (*k)[BFNN_NX1] = inst->k;
    double err = 0.0;
    for (s = 0; s < 7; s++) {
        for (i = 0; i < MODEL_NX; i++) {
            double acc = x[i];
            for (j = 0; j < s; j++) acc += h * DP_A[s][j] * k[j][i];
            inst->xt[i] = acc;
        }
        if (eval_f(inst, t + DP_C[s] * h, inst->xt, k[s])) return INFINITY;
        if (s == 6) memcpy(xn, inst->xt, sizeof(double) * MODEL_NX); /* stage 7 point is the 5th order solution */
    }
    for (i = 0; i < MODEL_NX; i++) {
        double e = 0.0, sc;
        for (s = 0; s < 7; s++) e += h * DP_E[s] * k[s][i];
        sc = atol + rtol * fmax(fabs(x[i]), fabs(xn[i]));
        err += (e / sc) * (e / sc);
    }
    err = MODEL_NX > 0 ? sqrt(err / MODEL_NX) : 0.0;
    if (!isfinite(err) || !all_finite(xn, MODEL_NX)) return INFINITY;
    return err;
}

#endif

static int report_nonfinite(BfnnInstance *inst, double t) {
    int i;
    double *r = inst->s.r;
    const char *which = "?";
    for (i = 0; i < MODEL_NX; i++) {
        if (!isfinite(inst->xt[i])) {
            which = bfnn_names[MODEL_VR_X + i];
            break;
        }
    }
    inst->s.last_successful_time = t;
    inst->s.terminate_requested = 1;
    inst->s.mode = BFNN_STEP_FAILED;
    inst->s.cache_valid = 0;
    r[0] = t;
    bfnn_log(inst, BFNN_DISCARD, "logStatusDiscard",
             "The state became non-finite (state '%s') in the internal step after t=%.17g; the FMU keeps the "
             "last finite state at that time (lastSuccessfulTime). Check the parameters and inputs.",
             which, t);
    return BFNN_DISCARD;
}

int bfnn_do_step(BfnnInstance *inst, double t_comm, double h_comm) {
    double *r = inst->s.r;
    double *x = r + MODEL_VR_X;
    double h = r[MODEL_VR_H];
    double t_end = t_comm + h_comm;
    double tol = 1e-9 * fmax(1.0, fabs(r[0]));
    if (!(h_comm >= 0.0) || !isfinite(h_comm)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "communicationStepSize must be >= 0 and finite, got %g.", h_comm);
        return BFNN_ERROR;
    }
    if (fabs(t_comm - r[0]) > tol) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError",
                 "currentCommunicationPoint %.17g does not match the FMU time %.17g.", t_comm, r[0]);
        return BFNN_ERROR;
    }
    if (inst->s.stop_time_defined && t_end > inst->s.stop_time + 1e-9 * fmax(1.0, fabs(inst->s.stop_time))) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "doStep to t=%.17g would pass the stop time %.17g.", t_end,
                 inst->s.stop_time);
        return BFNN_ERROR;
    }
    if (h_comm == 0.0) return BFNN_OK;
#if MODEL_METHOD == 0
    {
        /* Whole internal steps, then one short step to land on the communication point. */
        long n = (long)floor(h_comm / h + 1e-9);
        double h_last = h_comm - (double)n * h;
        long i;
        if (h_last < 1e-9 * h) h_last = 0.0;
        for (i = 0; i <= n; i++) {
            double hi = i < n ? h : h_last;
            double ti = t_comm + (double)i * h;
            if (hi == 0.0) break;
            if (rk4_step(inst, ti, x, hi, inst->xt) != 0) goto eval_failed;
            if (!all_finite(inst->xt, MODEL_NX)) return report_nonfinite(inst, ti);
            memcpy(x, inst->xt, sizeof(double) * MODEL_NX);
            inst->s.last_successful_time = ti + hi;
        }
    }
#else
    {
        double rtol = r[MODEL_VR_RTOL], atol = r[MODEL_VR_ATOL];
        double t = t_comm;
        double hs = inst->s.h_next > 0.0 ? fmin(inst->s.h_next, h) : fmin(h, h_comm);
        double h_min = 1e-12 * fmax(1.0, fabs(t_end));
        while (t_end - t > 1e-12 * fmax(1.0, fabs(t_end))) {
            double err, fac;
            int last = 0;
            if (t + hs >= t_end) { hs = t_end - t; last = 1; }
            err = dp_step(inst, t, x, hs, inst->xe, rtol, atol);
            if (err <= 1.0) {
                memcpy(x, inst->xe, sizeof(double) * MODEL_NX);
                t = last ? t_end : t + hs;
                inst->s.last_successful_time = t;
                fac = err > 0.0 ? 0.9 * pow(err, -0.2) : 5.0;
                if (fac > 5.0) fac = 5.0;
                if (!last || fac < 1.0) inst->s.h_next = fmin(h, hs * fac);
                hs = inst->s.h_next;
            } else {
                fac = isfinite(err) ? fmax(0.2, 0.9 * pow(err, -0.2)) : 0.25;
                hs *= fac;
                if (hs < h_min) {
                    if (!isfinite(err)) {
                        memcpy(inst->xt, inst->xe, sizeof(double) * MODEL_NX);
                        return report_nonfinite(inst, t);
                    }
                    /* A finite-time blow-up or extreme stiffness: keep the last accepted state. */
                    inst->s.last_successful_time = t;
                    inst->s.terminate_requested = 1;
                    inst->s.mode = BFNN_STEP_FAILED;
                    inst->s.cache_valid = 0;
                    r[0] = t;
                    bfnn_log(inst, BFNN_DISCARD, "logStatusDiscard",
                             "The error-controlled step fell below %g s at t=%.17g (the state grows without "
                             "bound or the model is too stiff); the FMU keeps the last accepted state at that "
                             "time (lastSuccessfulTime). Check the parameters and inputs.", h_min, t);
                    return BFNN_DISCARD;
                }
            }
        }
    }
#endif
    r[0] = t_end;
    inst->s.last_successful_time = t_end;
    inst->s.cache_valid = 0;
    return bfnn_update_cache(inst);
#if MODEL_METHOD == 0
eval_failed:
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the model derivatives failed near t=%.17g.", r[0]);
    inst->s.mode = BFNN_ERROR_STATE;
    return BFNN_ERROR;
#endif
}

/* Serialized layout: magic, layout hash of the model, size of BfnnState, then the BfnnState bytes. */
typedef struct {
    unsigned int magic;
    unsigned int layout;
    unsigned long long size;
} BfnnStateHeader;

size_t bfnn_serialized_size(void) {
    return sizeof(BfnnStateHeader) + sizeof(BfnnState);
}

void bfnn_serialize(const BfnnState *state, unsigned char *buffer) {
    BfnnStateHeader head;
    head.magic = BFNN_STATE_MAGIC;
    head.layout = MODEL_LAYOUT_HASH;
    head.size = sizeof(BfnnState);
    memcpy(buffer, &head, sizeof(head));
    memcpy(buffer + sizeof(head), state, sizeof(BfnnState));
}

int bfnn_deserialize(BfnnInstance *inst, const unsigned char *buffer, size_t size, BfnnState *state) {
    BfnnStateHeader head;
    if (buffer == NULL || size != bfnn_serialized_size()) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError",
                 "Serialized FMU state has %lu bytes, expected %lu: it was not made by this FMU.",
                 (unsigned long)size, (unsigned long)bfnn_serialized_size());
        return BFNN_ERROR;
    }
    memcpy(&head, buffer, sizeof(head));
    if (head.magic != BFNN_STATE_MAGIC || head.layout != MODEL_LAYOUT_HASH || head.size != sizeof(BfnnState)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "Serialized FMU state was not made by this FMU (%s).",
                 MODEL_IDENTIFIER_STR);
        return BFNN_ERROR;
    }
    memcpy(state, buffer + sizeof(head), sizeof(BfnnState));
    return BFNN_OK;
}

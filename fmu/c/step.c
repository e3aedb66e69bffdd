/* bfnn-cosim FMU core: the integrator inside doStep (co-simulation).
 *
 * Written and owned by the bfnn-cosim project. See core.h.
 *
 * Inputs are held constant over a communication step (zero-order hold). The integrator is a scheme
 * of the project's table of explicit Runge-Kutta schemes (blocks/schemes.py), written per model into
 * model_step.h by fmu/export/c_sources.py: with MODEL_METHOD == 0 a fixed-step scheme (its step
 * bfnn_rk_step generated from the tableau, whole steps of r[MODEL_VR_H], then one short last step);
 * with MODEL_METHOD == 1 an embedded pair with error control (its tableau BFNN_RK_* as C arrays,
 * Dormand-Prince 5(4) today) and the maximal step r[MODEL_VR_H]. Witness events (zero crossings
 * without reset) do not change the trajectory and are stepped over, as the fixed-step engine does.
 * A model-exchange-only FMU (MODEL_METHOD == 2) has no integrator.
 */
#include "core.h"

#include <math.h>
#include <string.h>

#include "model_step.h"

#if MODEL_METHOD != 2

static int all_finite(const double *v, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static void step_failed(BfnnInstance *inst, double t) {
    inst->s.last_successful_time = t;
    inst->s.terminate_requested = 1;
    inst->s.mode = BFNN_STEP_FAILED;
    inst->s.cache_valid = 0;
    inst->s.r[0] = t;
}

static int report_nonfinite(BfnnInstance *inst, double t) {
    int i;
    const char *which = "?";
    for (i = 0; i < MODEL_NX; i++) {
        if (!isfinite(inst->xt[i])) {
            which = bfnn_variable_name(MODEL_VR_X + i);
            break;
        }
    }
    step_failed(inst, t);
    bfnn_log(inst, BFNN_DISCARD, "logStatusDiscard",
             "The state became non-finite (state '%s') in the internal step after t=%.17g; the FMU keeps the "
             "last finite state at that time (lastSuccessfulTime). Check the parameters and inputs.",
             which, t);
    return BFNN_DISCARD;
}

static int eval_failed(BfnnInstance *inst, double t) {
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "Evaluating the model derivatives failed near t=%.17g.", t);
    return BFNN_ERROR;
}
#endif

#if MODEL_METHOD == 0
static int integrate(BfnnInstance *inst, double t_comm, double h_comm) {
    double *x = inst->s.r + MODEL_VR_X;
    double h = inst->s.r[MODEL_VR_H];
    /* Whole internal steps, then one short step to land on the communication point. */
    long long n = (long long)floor(h_comm / h + 1e-9);
    double h_last = h_comm - (double)n * h;
    long long i;
    if (h_last < 1e-9 * h) h_last = 0.0;
    for (i = 0; i <= n; i++) {
        double hi = i < n ? h : h_last;
        double ti = t_comm + (double)i * h;
        if (hi == 0.0) break;
        if (bfnn_rk_step(inst, ti, x, hi, inst->xt) != 0) return eval_failed(inst, ti);
        if (!all_finite(inst->xt, MODEL_NX)) return report_nonfinite(inst, ti);
        memcpy(x, inst->xt, sizeof(double) * MODEL_NX);
        inst->s.last_successful_time = ti + hi;
    }
    return BFNN_OK;
}

#elif MODEL_METHOD == 1
#if !BFNN_RK_FSAL
#error "the error-controlled step takes its solution from the last stage point (a first-same-as-last scheme)"
#endif

/* One trial step of the embedded pair (model_step.h) into xn with its scaled RMS error estimate in *err (finite: a huge
   error against tiny tolerances is a rejected step, not a non-finite state). Returns 0, 1 for a
   non-finite stage (left in inst->xt), -1 when evaluating the model failed. */
static int dp_step(BfnnInstance *inst, double t, const double *x, double h, double *xn, double rtol,
                   double atol, double *err) {
    int s, j, i;
    double (*k)[BFNN_NX1] = inst->k;
    double sum = 0.0;
    for (s = 0; s < BFNN_RK_STAGES; s++) {
        for (i = 0; i < MODEL_NX; i++) {
            double acc = x[i];
            for (j = 0; j < s; j++) acc += h * BFNN_RK_A[s][j] * k[j][i];
            inst->xt[i] = acc;
        }
        if (!all_finite(inst->xt, MODEL_NX)) return 1;
        if (bfnn_eval_f(inst, t + BFNN_RK_C[s] * h, inst->xt, k[s])) return -1;
        if (!all_finite(k[s], MODEL_NX)) return 1;
        if (s == BFNN_RK_STAGES - 1) memcpy(xn, inst->xt, sizeof(double) * MODEL_NX); /* FSAL: the solution */
    }
    for (i = 0; i < MODEL_NX; i++) {
        double e = 0.0, q;
        for (s = 0; s < BFNN_RK_STAGES; s++) e += h * BFNN_RK_E[s] * k[s][i];
        q = fabs(e) / (atol + rtol * fmax(fabs(x[i]), fabs(xn[i])));
        if (!(q < 1e150)) q = 1e150; /* its square stays finite */
        sum += q * q;
    }
    *err = MODEL_NX > 0 ? sqrt(sum / MODEL_NX) : 0.0;
    return 0;
}

static int integrate(BfnnInstance *inst, double t_comm, double h_comm) {
    double *r = inst->s.r;
    double *x = r + MODEL_VR_X;
    double h = r[MODEL_VR_H];
    double rtol = r[MODEL_VR_RTOL], atol = r[MODEL_VR_ATOL];
    double t_end = t_comm + h_comm;
    double t = t_comm;
    double hs = inst->s.h_next > 0.0 ? fmin(inst->s.h_next, h) : fmin(h, h_comm);
    double h_min = 1e-12 * fmax(1.0, fabs(t_end));
    /* what the step needs with steps of the maximal size h, and a bounded number of shorter ones */
    double max_trials = BFNN_TRIALS_PER_STEP * ceil(h_comm / h) + BFNN_EXTRA_TRIALS;
    double trials = 0.0;
    while (t_end - t > 1e-12 * fmax(1.0, fabs(t_end))) {
        double err = 0.0, fac;
        int last = 0, rc;
        if (t + hs >= t_end) { hs = t_end - t; last = 1; }
        if (++trials > max_trials) {
            step_failed(inst, t);
            bfnn_log(inst, BFNN_DISCARD, "logStatusDiscard",
                     "doStep took %.0f trial steps (%g per maximal step %s = %g s plus %g) and stopped at "
                     "t=%.17g (lastSuccessfulTime) with the step size at %g s; use shorter communication steps or "
                     "looser tolerances.", max_trials, BFNN_TRIALS_PER_STEP, bfnn_variable_name(MODEL_VR_H), h,
                     BFNN_EXTRA_TRIALS, t, hs);
            return BFNN_DISCARD;
        }
        rc = dp_step(inst, t, x, hs, inst->xe, rtol, atol, &err);
        if (rc < 0) return eval_failed(inst, t);
        if (rc == 0 && err <= 1.0) {
            memcpy(x, inst->xe, sizeof(double) * MODEL_NX);
            t = last ? t_end : t + hs;
            inst->s.last_successful_time = t;
            fac = err > 0.0 ? 0.9 * pow(err, BFNN_RK_EXP) : 5.0;
            if (fac > 5.0) fac = 5.0;
            if (!last || fac < 1.0) inst->s.h_next = fmin(h, hs * fac);
            hs = inst->s.h_next;
            continue;
        }
        hs *= rc == 0 ? fmax(0.2, 0.9 * pow(err, BFNN_RK_EXP)) : 0.25;
        if (hs >= h_min) continue;
        if (rc == 1) return report_nonfinite(inst, t);
        step_failed(inst, t);
        bfnn_log(inst, BFNN_DISCARD, "logStatusDiscard",
                 "Step size underflow: the error-controlled step fell below %g s at t=%.17g with the state still "
                 "finite; the tolerances (relativeTolerance %g, absoluteTolerance %g) cannot be reached there "
                 "(below the rounding error of double precision, a solution that grows without bound, or a "
                 "model too stiff for an explicit method). The FMU keeps the last accepted state at that time "
                 "(lastSuccessfulTime); loosen the tolerances or check the parameters and inputs.",
                 h_min, t, rtol, atol);
        return BFNN_DISCARD;
    }
    return BFNN_OK;
}
#endif

int bfnn_do_step(BfnnInstance *inst, double t_comm, double h_comm) {
#if MODEL_METHOD == 2
    (void)t_comm; (void)h_comm;
    return bfnn_not_supported(inst, "this FMU was exported for model exchange only.");
#else
    double *r = inst->s.r;
    double h = r[MODEL_VR_H];
    double t_end = t_comm + h_comm;
    double tol = 1e-9 * fmax(1.0, fabs(r[0]));
    int status;
    if (!(h_comm >= 0.0) || !isfinite(h_comm) || !isfinite(t_comm)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: communicationStepSize must be >= 0 and finite and the "
                 "communication point finite, got %g at %g.", inst->function, h_comm, t_comm);
        return BFNN_ERROR;
    }
    if (fabs(t_comm - r[0]) > tol) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError",
                 "%s: currentCommunicationPoint %.17g does not match the FMU time %.17g.", inst->function, t_comm,
                 r[0]);
        return BFNN_ERROR;
    }
    if (inst->s.stop_time_defined && t_end > inst->s.stop_time + 1e-9 * fmax(1.0, fabs(inst->s.stop_time))) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: doStep to t=%.17g would pass the stop time %.17g.",
                 inst->function, t_end, inst->s.stop_time);
        return BFNN_ERROR;
    }
    if (h_comm == 0.0) return BFNN_OK;
    /* At least h_comm / h internal steps: refuse what cannot be counted or finished, and a step that
       time cannot resolve (t + h == t), before integrating anything. */
    if (!(h_comm / h <= BFNN_MAX_INTERNAL_STEPS) || (h < h_comm && t_comm + h == t_comm)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError",
                 "%s: a communication step of %g s from t=%.17g with the internal step %s = %g s needs %.3g "
                 "internal steps; at most %g are taken per doStep, and an internal step must advance the time. "
                 "Use shorter communication steps or a longer internal step.", inst->function, h_comm, t_comm,
                 bfnn_variable_name(MODEL_VR_H), h, h_comm / h, BFNN_MAX_INTERNAL_STEPS);
        return BFNN_ERROR;
    }
#if MODEL_NT > 0
    {   /* the integration is split at the hits inside the step; the updates of a hit run when the time
           reaches it, so the outputs at a communication point that is a hit are those after its updates.
           A segment that is the whole step has the exact length h_comm (at 3e7 s, t_end - t_comm is a few
           ulp of 4e-9 s off it). */
        double t = t_comm;
        for (;;) {
            double t_hit = bfnn_next_hit(inst), t_next = t_end;
            int hit = t_hit <= t_end + bfnn_hit_tol(t_end);
            if (hit && fabs(t_hit - t_end) > bfnn_hit_tol(t_end)) t_next = fmax(t, t_hit);
            if (t_next > t) {
                status = integrate(inst, t, t == t_comm && t_next == t_end ? h_comm : t_next - t);
                if (status != BFNN_OK) return status;
            }
            t = t_next;
            r[0] = t;
            inst->s.cache_valid = 0;
            if (!hit) break;
            status = bfnn_discrete_update(inst, t);
            if (status != BFNN_OK) return status;
        }
    }
#else
    status = integrate(inst, t_comm, h_comm);
    if (status != BFNN_OK) return status;
#endif
    r[0] = t_end;
    inst->s.last_successful_time = t_end;
    inst->s.cache_valid = 0;
    return bfnn_update_cache(inst);
#endif
}

"""The C loops of the batch kernel around CasADi's generated step (one run per iteration, or W runs
in vector lanes); :mod:`blocks.compiled.kernel` compiles them with the step, :mod:`blocks.compiled.kernel_runs`
calls them through the table of :mod:`blocks.compiled.abi`."""

from .abi import BATCH

__all__ = ["CROSSED", "DRIVER", "LANE_DRIVER"]

# the entry point both drivers share, from the one table of blocks.compiled.abi (ctypes calls it by that
# table too); P holds each run's parameter-only values (BatchKernel.constants). Status 1: out of memory.
_SIGNATURE = "\n#include <stdlib.h>\n#include <string.h>\n\n" + BATCH.prototype() + " {\n"

CROSSED = r"""
static int bfnn_crossed(double a, double b, int code) {
  /* code: 1 falling, 2 either, 3 rising (direction + 2); a 4 added says column -1 exists (see below) */
  code &= 3;
  int rise = (a < 0) && (b >= 0) && (a != b);
  int fall = (a > 0) && (b <= 0) && (a != b);
  return code == 3 ? rise : code == 1 ? fall : (rise || fall);
}
/* A guard through zero and back within the step tb -> tc (both crossing directions occur), from the
   parabola through its values at ta < tb < tc: blocks.sim.excursion.excursion_time's rule. */
static int bfnn_excursion(double ga, double gb, double gc, double ta, double tb, double tc) {
  if (gb == 0.0 || gc == 0.0 || (gb > 0.0) != (gc > 0.0)) return 0;
  double s1 = (gc - gb) / (tc - tb), s0 = (gb - ga) / (tb - ta), b2 = (s1 - s0) / (tc - ta);
  if (b2 == 0.0 || (b2 > 0.0) != (gb > 0.0)) return 0;
  double ts = 0.5 * (tb + tc) - s1 / (2.0 * b2);
  if (!(tb < ts && ts < tc)) return 0;
  double p = gb + s1 * (ts - tb) + b2 * (ts - tb) * (ts - tc);
  return (p > 0.0) != (gb > 0.0);
}
/* the terminal guards' test after column k of a call: a crossing, or an excursion within the step */
#define BFNN_STOPS(col, g_i, k, code) (bfnn_crossed((col)[(g_i) - nrow], (col)[g_i], code) || \
  (((k) >= 2 || ((k) == 1 && ((code) & 4))) && bfnn_excursion((col)[(g_i) - 2 * nrow], (col)[(g_i) - nrow], \
   (col)[g_i], times[(k) - 2], times[(k) - 1], times[k])))
"""

DRIVER = _SIGNATURE + r"""  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  bstep_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 6 ? sz_arg : 6));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 3 ? sz_res : 3));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 1 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 1 ? sz_w : 1));
  double* buf = malloc(sizeof(double) * (2 * nx + 2 * nz + 2));
  if (!arg || !res || !iw || !w || !buf) { free(arg); free(res); free(iw); free(w); free(buf); return 1; }
  for (long long r = r0; r < r1; ++r) {
    /* two buffers each for x and z, swapped after a step rather than copied */
    double *x = buf, *xn = x + nx, *z = xn + nx, *zn = z + nz, *tmp;
    memcpy(x, X0 + r * nx, sizeof(double) * nx);
    memcpy(z, Z0 + r * nz, sizeof(double) * nz);
    double* Sr = S + r * n_cols * nrow;
    long long n = 0, bad = -1;
    for (long long k = 0; k < n_cols; ++k) {
      double* col = Sr + k * nrow;
      arg[0] = x; arg[1] = z; arg[2] = times + k; arg[3] = hs + k; arg[4] = flags + k * nup;
      arg[5] = P + r * np_;
      res[0] = xn; res[1] = zn; res[2] = col;
      bstep(arg, res, iw, w, 0);
      if (XS) memcpy(XS + (r * n_cols + k) * nx, x, sizeof(double) * nx);
      if (ZS) memcpy(ZS + (r * n_cols + k) * nz, zn, sizeof(double) * nz);
      n = k + 1;
      int stop = 0;
      if (k > 0) {
        for (long long g = 0; g < ng; ++g) {
          long long i = nrow - ng + g;
          if (term[g] && BFNN_STOPS(col, i, k, term[g])) stop = 1;
        }
      }
      if (stop || k == n_cols - 1) break;
      for (long long i = 0; i < nx; ++i) {
        if (!(xn[i] - xn[i] == 0.0)) { bad = k + 1; break; }  /* NaN or inf */
      }
      if (bad >= 0) { memcpy(x_bad + r * nx, xn, sizeof(double) * nx); break; }
      tmp = x; x = xn; xn = tmp;
      tmp = z; z = zn; zn = tmp;
    }
    if (n > 0) {  /* the last column's state and its discrete state after the updates */
      memcpy(x_last + r * nx, x, sizeof(double) * nx);
      memcpy(z_last + r * nz, zn, sizeof(double) * nz);
    }
    n_done[r] = n;
    first_bad[r] = bad;
  }
  free(arg); free(res); free(iw); free(w); free(buf);
  return 0;
}
"""

LANE_DRIVER = _SIGNATURE + r"""  double* buf = calloc((size_t)(2 * nx + 2 * nz + np_ + nup + 2 + nrow + 8) * BFNN_W, sizeof(double));
  if (!buf) return 1;
  double *x = buf, *xn = x + nx * BFNN_W, *z = xn + nx * BFNN_W, *zn = z + nz * BFNN_W;
  double *p = zn + nz * BFNN_W, *fl = p + np_ * BFNN_W, *tt = fl + nup * BFNN_W;
  double *hh = tt + BFNN_W, *out = hh + BFNN_W;
  const double* arg[6] = {x, z, tt, hh, fl, p};
  double* res[3] = {xn, zn, out};
  for (long long rb = r0; rb < r1; rb += BFNN_W) {
    long long nl = r1 - rb < BFNN_W ? r1 - rb : BFNN_W;
    long long run[BFNN_W], n[BFNN_W], bad[BFNN_W];
    int alive[BFNN_W], n_alive = (int)nl;
    for (int l = 0; l < BFNN_W; ++l) {
      long long r = rb + (l < nl ? l : nl - 1);  /* spare lanes repeat the last run; their values are dropped */
      run[l] = r; n[l] = 0; bad[l] = -1; alive[l] = l < nl;
      for (long long i = 0; i < nx; ++i) x[i * BFNN_W + l] = X0[r * nx + i];
      for (long long i = 0; i < nz; ++i) z[i * BFNN_W + l] = Z0[r * nz + i];
      for (long long i = 0; i < np_; ++i) p[i * BFNN_W + l] = P[r * np_ + i];
    }
    for (long long k = 0; k < n_cols && n_alive > 0; ++k) {
      for (int l = 0; l < BFNN_W; ++l) { tt[l] = times[k]; hh[l] = hs[k]; }
      for (long long j = 0; j < nup; ++j) for (int l = 0; l < BFNN_W; ++l) fl[j * BFNN_W + l] = flags[k * nup + j];
      bfnn_lanes(arg, res);
      for (int l = 0; l < BFNN_W; ++l) {
        if (!alive[l]) continue;
        long long r = run[l];
        double* col = S + (r * n_cols + k) * nrow;
        for (long long i = 0; i < nrow; ++i) col[i] = out[i * BFNN_W + l];
        if (XS) for (long long i = 0; i < nx; ++i) XS[(r * n_cols + k) * nx + i] = x[i * BFNN_W + l];
        if (ZS) for (long long i = 0; i < nz; ++i) ZS[(r * n_cols + k) * nz + i] = zn[i * BFNN_W + l];
        n[l] = k + 1;
        int stop = 0;
        if (k > 0) {
          for (long long g = 0; g < ng; ++g) {
            long long i = nrow - ng + g;
            if (term[g] && BFNN_STOPS(col, i, k, term[g])) stop = 1;
          }
        }
        if (!stop && k < n_cols - 1) {
          for (long long i = 0; i < nx; ++i) {
            double v = xn[i * BFNN_W + l];
            if (!(v - v == 0.0)) { bad[l] = k + 1; break; }  /* NaN or inf */
          }
          if (bad[l] >= 0) for (long long i = 0; i < nx; ++i) x_bad[r * nx + i] = xn[i * BFNN_W + l];
        }
        if (stop || k == n_cols - 1 || bad[l] >= 0) {  /* the lane's last column: its state, discrete after the updates */
          for (long long i = 0; i < nx; ++i) x_last[r * nx + i] = x[i * BFNN_W + l];
          for (long long i = 0; i < nz; ++i) z_last[r * nz + i] = zn[i * BFNN_W + l];
          alive[l] = 0; --n_alive;
        }
      }
      memcpy(x, xn, sizeof(double) * nx * BFNN_W);
      memcpy(z, zn, sizeof(double) * nz * BFNN_W);
    }
    for (int l = 0; l < nl; ++l) { n_done[rb + l] = n[l]; first_bad[rb + l] = bad[l]; }
  }
  free(buf);
  return 0;
}
"""

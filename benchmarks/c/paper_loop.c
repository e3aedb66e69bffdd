/* The Section IV closed loop written by hand in C: the compiled-limit baseline of benchmarks/paper_scenario.py.
 *
 * The same equations, state layout and growth rule as that file's numpy `monolithic` loop (written
 * independently of bfnn_blocks), with everything a hand-written loop would do to be fast: scalars in
 * registers, the networks evaluated and adapted over their active nodes only, RK4 combined over the
 * active parts of the state only. It is what the fused kernel is compared with, not a product path.
 */
#include <math.h>
#include <string.h>

#define NMAX 16
#define NS (8 + 10 * NMAX)
#define ID 8
#define IC (8 + 4 * NMAX)
#define IG (8 + 8 * NMAX)

typedef struct {
  int n_in, n_out, k;
  double theta, eta2, delta;
  double c[NMAX * 4], off[NMAX * 4];
} Net;

typedef struct {
  double m1, m2, l1, l2, i1, i2, grav, dm, cm, gm, k1x, k1y, krx, kry, kpx, kpy, mux, muy;
  double cx, cy, radius, omega, gamma, k_w, x_w;
} Params;

/* vartheta over the k active nodes, shifted by the nearest distance (the sum is >= 1) */
static void regressor(const Net* nt, const double* xi, double* th) {
  double d2[NMAX], dmin = INFINITY, sum = 0.0;
  for (int j = 0; j < nt->k; ++j) {
    double acc = 0.0;
    for (int i = 0; i < nt->n_in; ++i) { double e = nt->c[j * nt->n_in + i] - xi[i]; acc += e * e; }
    d2[j] = acc;
    if (acc < dmin) dmin = acc;
  }
  for (int j = 0; j < nt->k; ++j) { th[j] = exp((dmin - d2[j]) / nt->eta2); sum += th[j]; }
  for (int j = 0; j < nt->k; ++j) th[j] /= sum;
}

/* f = vartheta^T (X + offsets) over the active nodes */
static void output(const Net* nt, const double* th, const double* X, double* f) {
  for (int l = 0; l < nt->n_out; ++l) f[l] = 0.0;
  for (int j = 0; j < nt->k; ++j)
    for (int l = 0; l < nt->n_out; ++l) f[l] += th[j] * (X[j * nt->n_out + l] + nt->off[j * nt->n_out + l]);
}

/* d/dt W_j = -Gamma (vartheta_j sig + delta W_j) on the active nodes (26) */
static void adapt(const Net* nt, const double* th, const double* X, const double* sig, double gamma, double* dX) {
  for (int j = 0; j < nt->k; ++j)
    for (int l = 0; l < nt->n_out; ++l) {
      int a = j * nt->n_out + l;
      dX[a] = -gamma * (th[j] * sig[l] + nt->delta * (X[a] + nt->off[a]));
    }
}

static void phi_dphi(double z, double mu2, double* phi, double* dphi) {
  if (z == 0.0) { *phi = 0.0; *dphi = 0.5; return; }
  double u = M_PI * z * z / mu2, su = sin(u);
  *phi = mu2 / (2.0 * M_PI * z) * su;
  *dphi = cos(u) - su / (2.0 * u);
}

static void rhs(const Params* P, Net* nd, Net* nc, Net* ng, double t, const double* s, double* ds) {
  double q1 = s[0], q2 = s[1], w1 = s[2], w2 = s[3], xr = s[4], yr = s[5], vxr = s[6], vyr = s[7];
  double wt = P->omega * t, cw = cos(wt), sw = sin(wt);
  double xd = P->cx - P->radius * cw, yd = P->cy + P->radius * sw;
  double vxd = P->radius * P->omega * sw, vyd = P->radius * P->omega * cw;
  double axd = P->radius * P->omega * P->omega * cw, ayd = -P->radius * P->omega * P->omega * sw;
  double s1 = sin(q1), c1 = cos(q1), s12 = sin(q1 + q2), c12 = cos(q1 + q2);
  double j11 = -P->l1 * s1 - P->l2 * s12, j12 = -P->l2 * s12, j21 = P->l1 * c1 + P->l2 * c12, j22 = P->l2 * c12;
  double x = P->l1 * c1 + P->l2 * c12, y = P->l1 * s1 + P->l2 * s12;
  double vx = j11 * w1 + j12 * w2, vy = j21 * w1 + j22 * w2;
  double fx = x > P->x_w ? P->k_w * (x - P->x_w) : 0.0;
  double axr = axd - (fx + P->cm * (vxr - vxd) + P->gm * (xr - xd)) / P->dm;
  double ayr = ayd - (P->cm * (vyr - vyd) + P->gm * (yr - yd)) / P->dm;
  double mux2 = P->mux * P->mux, muy2 = P->muy * P->muy, ex = x - xr, ey = y - yr, phx, dphx, phy, dphy;
  phi_dphi(ex, mux2, &phx, &dphx);
  phi_dphi(ey, muy2, &phy, &dphy);
  double a1x = vxr - P->k1x * phx, a1y = vyr - P->k1y * phy, z2x = vx - a1x, z2y = vy - a1y;
  double cbx = cos(M_PI * ex * ex / (2.0 * mux2)), cby = cos(M_PI * ey * ey / (2.0 * muy2));
  double rhox = ex / (cbx * cbx), rhoy = ey / (cby * cby);
  double a1dx = axr - P->k1x * dphx * (vx - vxr), a1dy = ayr - P->k1y * dphy * (vy - vyr);
  double thd[NMAX], thc[NMAX], thg[NMAX], dh[4], ch[4], gh[2];
  regressor(nd, s, thd);
  regressor(nc, s, thc);
  regressor(ng, s, thg);
  output(nd, thd, s + ID, dh);
  output(nc, thc, s + IC, ch);
  output(ng, thg, s + IG, gh);
  double sgx = z2x > 0.0 ? 1.0 : (z2x < 0.0 ? -1.0 : 0.0), sgy = z2y > 0.0 ? 1.0 : (z2y < 0.0 ? -1.0 : 0.0);
  double tx = dh[0] * a1dx + dh[1] * a1dy + ch[0] * a1x + ch[1] * a1y + gh[0] - rhox - P->kpx * z2x - P->krx * sgx + fx;
  double ty = dh[2] * a1dx + dh[3] * a1dy + ch[2] * a1x + ch[3] * a1y + gh[1] - rhoy - P->kpy * z2y - P->kry * sgy;
  double lc1 = 0.5 * P->l1, lc2 = 0.5 * P->l2, b = P->m2 * P->l1 * lc2, c2 = cos(q2), s2 = sin(q2);
  double d22 = P->m2 * lc2 * lc2 + P->i2, d12 = d22 + b * c2;
  double d11 = P->m1 * lc1 * lc1 + P->i1 + P->m2 * (P->l1 * P->l1 + lc2 * lc2) + P->i2 + 2.0 * b * c2;
  double g1c = (P->m1 * lc1 + P->m2 * P->l1) * P->grav, g2c = P->m2 * lc2 * P->grav, hh = b * s2;
  double r1 = j11 * (tx - fx) + j21 * ty + hh * (2.0 * w1 + w2) * w2 - g1c * c1 - g2c * c12;
  double r2 = j12 * (tx - fx) + j22 * ty - hh * w1 * w1 - g2c * c12;
  double det = d11 * d22 - d12 * d12;
  ds[0] = w1; ds[1] = w2; ds[2] = (d22 * r1 - d12 * r2) / det; ds[3] = (d11 * r2 - d12 * r1) / det;
  ds[4] = vxr; ds[5] = vyr; ds[6] = axr; ds[7] = ayr;
  double sig_d[4] = {z2x * a1dx, z2x * a1dy, z2y * a1dx, z2y * a1dy};
  double sig_c[4] = {z2x * a1x, z2x * a1y, z2y * a1x, z2y * a1y};
  double sig_g[2] = {z2x, z2y};
  adapt(nd, thd, s + ID, sig_d, P->gamma, ds + ID);
  adapt(nc, thc, s + IC, sig_c, P->gamma, ds + IC);
  adapt(ng, thg, s + IG, sig_g, P->gamma, ds + IG);
}

/* growth after a step: a node at the input when the nearest centre is farther than Theta; 1: no room */
static int grow(Net* nt, const double* xi, const double* X) {
  double dmin = INFINITY;
  for (int j = 0; j < nt->k; ++j) {
    double acc = 0.0;
    for (int i = 0; i < nt->n_in; ++i) { double e = nt->c[j * nt->n_in + i] - xi[i]; acc += e * e; }
    if (acc < dmin) dmin = acc;
  }
  if (!(dmin > nt->theta * nt->theta)) return 0;
  if (nt->k == NMAX) return 1;
  double th[NMAX], f[4];
  regressor(nt, xi, th);
  output(nt, th, X, f);
  for (int i = 0; i < nt->n_in; ++i) nt->c[nt->k * nt->n_in + i] = xi[i];
  for (int l = 0; l < nt->n_out; ++l) nt->off[nt->k * nt->n_out + l] = f[l] - X[nt->k * nt->n_out + l];
  nt->k += 1;
  return 0;
}

/* the active parts of the state: [0, 8) and each network's adapted weights of its active nodes */
static int segments(const Net* nd, const Net* nc, const Net* ng, int* a, int* b) {
  a[0] = 0; b[0] = 8;
  a[1] = ID; b[1] = ID + 4 * nd->k;
  a[2] = IC; b[2] = IC + 4 * nc->k;
  a[3] = IG; b[3] = IG + 2 * ng->k;
  return 4;
}

/* p: Params as 25 doubles; theta, delta: D, C, G; q0: initial joint angles. Out: states (n+1, 4), nodes (n+1, 3).
   Returns 0, 1 (a network out of nodes) or 2 (a non-finite state). */
int paper_loop(const double* p, const double* theta, const double* delta, const double* q0, double h, long n,
               double* states, double* nodes) {
  Params P;
  memcpy(&P, p, sizeof P);
  Net nd = {2, 4, 1, theta[0], theta[0] * theta[0], delta[0], {0}, {0}};
  Net nc = {4, 4, 1, theta[1], theta[1] * theta[1], delta[1], {0}, {0}};
  Net ng = {2, 2, 1, theta[2], theta[2] * theta[2], delta[2], {0}, {0}};
  nd.c[0] = ng.c[0] = nc.c[0] = q0[0];
  nd.c[1] = ng.c[1] = nc.c[1] = q0[1];
  double s[NS] = {0}, k1[NS] = {0}, k2[NS] = {0}, k3[NS] = {0}, k4[NS] = {0}, tmp[NS] = {0};
  s[0] = q0[0]; s[1] = q0[1];
  s[4] = P.cx - P.radius; s[5] = P.cy; s[6] = 0.0; s[7] = P.radius * P.omega;
  if (grow(&nd, s, s + ID) || grow(&nc, s, s + IC) || grow(&ng, s, s + IG)) return 1;
  int a[4], b[4];
  memcpy(states, s, 4 * sizeof(double));
  nodes[0] = nd.k; nodes[1] = nc.k; nodes[2] = ng.k;
  double h2 = 0.5 * h, h6 = h / 6.0;
  for (long i = 0; i < n; ++i) {
    double t = i * h;
    int m = segments(&nd, &nc, &ng, a, b);
    rhs(&P, &nd, &nc, &ng, t, s, k1);
    for (int g = 0; g < m; ++g) for (int j = a[g]; j < b[g]; ++j) tmp[j] = s[j] + h2 * k1[j];
    rhs(&P, &nd, &nc, &ng, t + h2, tmp, k2);
    for (int g = 0; g < m; ++g) for (int j = a[g]; j < b[g]; ++j) tmp[j] = s[j] + h2 * k2[j];
    rhs(&P, &nd, &nc, &ng, t + h2, tmp, k3);
    for (int g = 0; g < m; ++g) for (int j = a[g]; j < b[g]; ++j) tmp[j] = s[j] + h * k3[j];
    rhs(&P, &nd, &nc, &ng, t + h, tmp, k4);
    double total = 0.0;
    for (int g = 0; g < m; ++g)
      for (int j = a[g]; j < b[g]; ++j) { s[j] += h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]); total += s[j]; }
    if (!isfinite(total)) return 2;
    if (grow(&nd, s, s + ID) || grow(&nc, s, s + IC) || grow(&ng, s, s + IG)) return 1;
    memcpy(states + 4 * (i + 1), s, 4 * sizeof(double));
    nodes[3 * (i + 1)] = nd.k; nodes[3 * (i + 1) + 1] = nc.k; nodes[3 * (i + 1) + 2] = ng.k;
  }
  return 0;
}

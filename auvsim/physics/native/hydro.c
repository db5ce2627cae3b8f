/* Compiled twin of auvsim/physics/hydrodynamics.py for MuJoCo's mjcb_passive.
 *
 * Same equations, same order of operations; tests/physics/test_native.py checks it against the
 * Python functions on random states and tests/physics/test_reference.py against an independent
 * integration. Configuration is global, like MuJoCo's callbacks: auvsim_configure()
 * before stepping. Body frame FRD, world NED, SI units.
 *
 * The fleet entry points (auvsim_fleet_configure, auvsim_fleet_passive) apply the same
 * per-body force code to N independent free bodies of one model, each with its own
 * parameters, current and disturbance wrench (auvsim/physics/fleet.py).
 *
 * The ocean (auvsim/physics/ocean.py, its Python reference): a current with a depth profile
 * and a horizontal gradient around a base vector that Python's Gauss-Markov processes
 * update between steps, Airy wave components, the water's material acceleration (local and
 * convective) in the Froude-Krylov and added-mass terms, the free surface (submerged
 * fraction of the ellipsoid hull, closed form). Without an Ocean (NULL) the arithmetic is
 * the still-water code's, operation for operation.
 */
#include <math.h>
#include <string.h>
#include <mujoco/mujoco.h>

/* Coefficient indices: keep in the order of auvsim.physics.native_hydro.COEFFICIENT_ORDER. */
enum {
  C_Xuu, C_Xvv, C_Xww, C_Xrr, C_Xqq, C_Xdrdr, C_Xdsds,
  C_Yv, C_Yr, C_Yvv, C_Yrr, C_Ydr,
  C_Zw, C_Zq, C_Zww, C_Zqq, C_Zds,
  C_Kp, C_Kpp,
  C_Mw, C_Mq, C_Mww, C_Mqq, C_Mds,
  C_Nv, C_Nr, C_Nvv, C_Nrr, C_Ndr,
  N_COEFFICIENTS
};

/* All doubles, no padding: the fleet passes an (N, AUVSIM_PARAMS_DOUBLES) array of them. */
typedef struct {
  double c[N_COEFFICIENTS];
  double mass, inertia[3], total[6], weight, buoyancy, r_cb[3];
} Params;

int auvsim_params_doubles(void) { return (int)(sizeof(Params) / sizeof(double)); }

/* Keep in the field order of auvsim.physics.native_hydro.OceanStruct. */
typedef struct {
  const double* base;      /* 3: NED current, horizontal part at profile factor 1 [m/s] (borrowed) */
  int profile;             /* 0 uniform, 1 power law, 2 table */
  int ntable;
  double exponent, reference_depth;
  const double* table;     /* 2 ntable: depths [m], then factors */
  double gradient[4];      /* d(cn, ce)/d(n, e), row-major [1/s] */
  int nwaves;
  int free_surface;
  int nblocks;             /* wave components in blocks of 4 (the last padded with zeros) */
  const double* waves;     /* WAVE_FIELDS x 4 nblocks, field-major (see enum below) */
  double* anchor;          /* ANCHOR_FIELDS x 4 nblocks + 8: the lattice anchor (mutable) */
  double cell[3];          /* lattice spacing: horizontal [m], depth [m], time [s] */
  double water_depth;      /* h of the waves [m] (E = e^{-2kh}); 0: deep water */
  double semi[3];          /* hull ellipsoid semi-axes, body [m] */
  double centre[3];        /* its centre from the centre of gravity, body [m] (= r_cb) */
  double displaced_mass;   /* B / g [kg] (Froude-Krylov) */
  double radiation[4];     /* B33 [N s/m], B55 [N m s], k3, k5 [rad/m]; zeros: none */
} Ocean;

/* What the ocean adds to one body's wrench: the water's material acceleration in body
 * axes, its Froude-Krylov force, the submerged fraction and its centroid offset. */
typedef struct {
  double accel[3], fk[3], fraction, cb[3], heave_damping, pitch_damping;
} Terms;

#define POWER_LAW_FLOOR 1e-3

/* ---------------------------------------------------------------- waves: the kernel
 * Per component i (native_hydro.wave_arrays): A amplitude, W omega, K k, KC k cos beta,
 * KS k sin beta, PH phase, E e^{-2kh} (0 in deep water); with s = omega a / (1 - E): VN
 * s cos beta, VE s sin beta, VD s; AN, AE, AD the same times omega; J1..J5 the same times
 * k times cos^2, cos sin, sin^2, cos, sin of beta. */
enum { WA, WW, WK, WKC, WKS, WPH, WE, WVN, WVE, WVD, WAN, WAE, WAD, WJ1, WJ2, WJ3, WJ4, WJ5,
       WAVE_FIELDS };
/* The anchor: cos and sin of the phase and the depth factors e^{-kd}, E e^{kd} at the
 * lattice point nearest the call (north, east, time; depth), then its keys. */
enum { ACA, ASA, ADA, AUA, ANCHOR_FIELDS };

/* The wave phase and depth factors are evaluated exactly (sincos, exp) only at the points
 * of a lattice in (north, east, time) and depth, whose spacing Python chooses so that the
 * phase lies within 0.5 rad and k times the depth within 0.1 of the nearest point
 * (native_hydro.wave_lattice); from there the remainder is a Taylor series, summed to
 * below 1e-16 (sin to x^15, cos to x^16 on |x| <= 0.5, e^x to x^9 on |x| <= 0.1). The
 * anchor is a pure function of the lattice point, so a call's result depends on its
 * position and time only, not on the calls before it. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define WAVE_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define WAVE_CLONES
#endif
typedef double v4d __attribute__((vector_size(32)));
typedef double v4du __attribute__((vector_size(32), aligned(8)));  /* unaligned loads */
#define V4(x) ((v4d){(x), (x), (x), (x)})
#define LOAD4(ptr) ((v4d)(*(const v4du*)(ptr)))

/* sin x, cos x for |x| <= 0.5 (Taylor to x^15, x^16) */
static inline __attribute__((always_inline)) void sincos_small(v4d x, v4d* s, v4d* c) {
  v4d x2 = x * x;
  v4d ps = V4(-1.0 / 1307674368000.0);
  ps = V4(1.0 / 6227020800.0) + x2 * ps;
  ps = V4(-1.0 / 39916800.0) + x2 * ps;
  ps = V4(1.0 / 362880.0) + x2 * ps;
  ps = V4(-1.0 / 5040.0) + x2 * ps;
  ps = V4(1.0 / 120.0) + x2 * ps;
  ps = V4(-1.0 / 6.0) + x2 * ps;
  *s = x + x * x2 * ps;
  v4d pc = V4(1.0 / 20922789888000.0);
  pc = V4(-1.0 / 87178291200.0) + x2 * pc;
  pc = V4(1.0 / 479001600.0) + x2 * pc;
  pc = V4(-1.0 / 3628800.0) + x2 * pc;
  pc = V4(1.0 / 40320.0) + x2 * pc;
  pc = V4(-1.0 / 720.0) + x2 * pc;
  pc = V4(1.0 / 24.0) + x2 * pc;
  pc = V4(-0.5) + x2 * pc;
  *c = V4(1.0) + x2 * pc;
}

/* even and odd parts of e^x for |x| <= 0.1 (Taylor to x^9): e^{+-x} = even +- odd */
static inline __attribute__((always_inline)) void exp_parts(v4d x, v4d* even, v4d* odd) {
  v4d x2 = x * x;
  v4d pe = V4(1.0 / 40320.0);
  pe = V4(1.0 / 720.0) + x2 * pe;
  pe = V4(1.0 / 24.0) + x2 * pe;
  pe = V4(0.5) + x2 * pe;
  *even = V4(1.0) + x2 * pe;
  v4d po = V4(1.0 / 362880.0);
  po = V4(1.0 / 5040.0) + x2 * po;
  po = V4(1.0 / 120.0) + x2 * po;
  po = V4(1.0 / 6.0) + x2 * po;
  *odd = x + x * x2 * po;
}

/* Sums over the components at (dn, de, dt, dd) from the anchor: out[0..2] velocity (NED),
 * [3..5] its local time derivative, [6..10] the gradient sums a1, a2, a3, b1, b2, [11] the
 * elevation (summed only if `elevation`: the free surface alone reads it; 0 otherwise). */
WAVE_CLONES
static void wave_sums(int nblocks, const double* W, const double* anchor, double dn, double de,
                      double dt, double dd, int elevation, double* out) {
  const int stride = 4 * nblocks;
  v4d sum[12];
  for (int j = 0; j < 12; j++) sum[j] = V4(0.0);
  for (int b = 0; b < nblocks; b++) {
    const int i = 4 * b;
#define F(field) LOAD4(W + (field) * stride + i)
#define AF(field) LOAD4(anchor + (field) * stride + i)
    v4d sd, cd, even, odd;
    sincos_small(F(WKC) * V4(dn) + F(WKS) * V4(de) - F(WW) * V4(dt), &sd, &cd);
    v4d ca = AF(ACA), sa = AF(ASA);
    v4d ct = ca * cd - sa * sd, st = sa * cd + ca * sd;
    exp_parts(F(WK) * V4(dd), &even, &odd);
    v4d down = AF(ADA) * (even - odd), up = AF(AUA) * (even + odd);
    v4d plus = down + up, minus = down - up;  /* cosh, sinh k(h - d) profiles */
    v4d pc = plus * ct, ps = plus * st, ms = minus * st, mc = minus * ct;
    sum[0] += F(WVN) * pc;
    sum[1] += F(WVE) * pc;
    sum[2] -= F(WVD) * ms;
    sum[3] += F(WAN) * ps;
    sum[4] += F(WAE) * ps;
    sum[5] += F(WAD) * mc;
    sum[6] += F(WJ1) * ps;
    sum[7] += F(WJ2) * ps;
    sum[8] += F(WJ3) * ps;
    sum[9] += F(WJ4) * mc;
    sum[10] += F(WJ5) * mc;
    if (elevation) sum[11] += F(WA) * ct;
#undef F
#undef AF
  }
  for (int j = 0; j < 12; j++) out[j] = (sum[j][0] + sum[j][1]) + (sum[j][2] + sum[j][3]);
}

/* The anchor of the lattice point nearest (n, e, t) and depth d (recomputed when the point
 * changes); returns the offsets from it in dn, de, dt, dd. */
static void wave_anchor(const Ocean* O, double n, double e, double t, double d, double* dn,
                        double* de, double* dt, double* dd) {
  const int stride = 4 * O->nblocks;
  const double* W = O->waves;
  double* A = O->anchor;
  double* key = A + ANCHOR_FIELDS * stride;  /* jn, je, jt, valid, jd, valid */
  double jn = floor(n / O->cell[0] + 0.5), je = floor(e / O->cell[0] + 0.5);
  double jt = floor(t / O->cell[2] + 0.5), jd = floor(d / O->cell[1] + 0.5);
  double na = jn * O->cell[0], ea = je * O->cell[0], ta = jt * O->cell[2];
  double da = jd * O->cell[1];
  if (!(key[3] == 1.0 && key[0] == jn && key[1] == je && key[2] == jt)) {
    for (int i = 0; i < stride; i++) {
      double theta = W[WKC * stride + i] * na + W[WKS * stride + i] * ea
                   - W[WW * stride + i] * ta + W[WPH * stride + i];
      A[ACA * stride + i] = cos(theta);
      A[ASA * stride + i] = sin(theta);
    }
    key[0] = jn; key[1] = je; key[2] = jt; key[3] = 1.0;
  }
  if (!(key[5] == 1.0 && key[4] == jd)) {
    for (int i = 0; i < stride; i++) {
      double down = exp(-W[WK * stride + i] * da), bed = W[WE * stride + i];
      A[ADA * stride + i] = down;
      A[AUA * stride + i] = bed > 0 ? bed / down : 0.0;
    }
    key[4] = jd; key[5] = 1.0;
  }
  *dn = n - na; *de = e - ea; *dt = t - ta; *dd = d - da;
}

typedef struct {
  Params p;
  const mjModel* model;
  const Ocean* ocean;
  int body, qvel_adr, act_adr[3];
  double current_ned[3];
  double external[6];
} Config;

static Config config;

static double sgnsq(double x) { return x * fabs(x); }

void auvsim_configure(const double* c, const double* rigid, const double* total,
                      double weight, double buoyancy, const double* r_cb,
                      const mjModel* model, int body, int qvel_adr, const int* act_adr,
                      const double* current_ned) {
  memcpy(config.p.c, c, sizeof(config.p.c));
  config.p.mass = rigid[0];
  memcpy(config.p.inertia, rigid + 3, 3 * sizeof(double));
  memcpy(config.p.total, total, 6 * sizeof(double));
  config.p.weight = weight;
  config.p.buoyancy = buoyancy;
  memcpy(config.p.r_cb, r_cb, 3 * sizeof(double));
  config.model = model;
  config.body = body;
  config.qvel_adr = qvel_adr;
  memcpy(config.act_adr, act_adr, 3 * sizeof(int));
  memcpy(config.current_ned, current_ned, 3 * sizeof(double));
}

/* The active configuration's disturbance wrench, written in place from Python between
 * steps (one slice assignment per control step instead of a call). */
double* auvsim_external_slot(void) { return config.external; }

/* nu[6] body velocity, down[3] NED down axis in body, current_b[3]; out[6] solver wrench. */
static void solver_wrench(const Params* P, const double* nu, const double* down, double rudder,
                          double stern, double thrust, const double* current_b,
                          const double* external, const Terms* T, double* out) {
  const double* c = P->c;
  const double m = P->mass, ix = P->inertia[0], iy = P->inertia[1], iz = P->inertia[2];
  double u = nu[0], v = nu[1], w = nu[2], p = nu[3], q = nu[4], r = nu[5];
  double cu = current_b[0], cv = current_b[1], cw = current_b[2];
  double ur = u - cu, vr = v - cv, wr = w - cw;
  /* The paper's forms, physical at low and reverse u and bit for bit the paper's for u > 0
   * below 45 deg of incidence (hydrodynamics.hydrodynamic_wrench): fins u|u|, damping |u|,
   * the axial-drag increments the axial share phi of the flow. */
  double uu = sgnsq(ur), au = fabs(ur), phi;
  double cross2 = vr * vr + wr * wr + (iy * q * q + iz * r * r) / m;
  if (ur * ur >= cross2)
    phi = ur >= 0 ? 1.0 : -1.0;
  else
    phi = ur / sqrt(cross2);

  double hydro[6];
  hydro[0] = c[C_Xuu] * sgnsq(ur) + c[C_Xvv] * vr * vr * phi + c[C_Xww] * wr * wr * phi
           + c[C_Xrr] * r * r * phi + c[C_Xqq] * q * q * phi
           + uu * (c[C_Xdrdr] * rudder * rudder + c[C_Xdsds] * stern * stern);
  hydro[1] = c[C_Yv] * au * vr + (c[C_Yr] + m) * ur * r + c[C_Yvv] * sgnsq(vr)
           + c[C_Yrr] * sgnsq(r) + c[C_Ydr] * uu * rudder;
  hydro[2] = c[C_Zw] * au * wr + (c[C_Zq] - m) * ur * q + c[C_Zww] * sgnsq(wr)
           + c[C_Zqq] * sgnsq(q) + c[C_Zds] * uu * stern;
  hydro[3] = c[C_Kp] * au * p + c[C_Kpp] * sgnsq(p);
  hydro[4] = c[C_Mw] * ur * wr + c[C_Mq] * au * q + c[C_Mww] * sgnsq(wr)
           + c[C_Mqq] * sgnsq(q) + c[C_Mds] * uu * stern;
  hydro[5] = c[C_Nv] * ur * vr + c[C_Nr] * au * r + c[C_Nvv] * sgnsq(vr)
           + c[C_Nrr] * sgnsq(r) + c[C_Ndr] * uu * rudder;

  double b = P->buoyancy, xb = P->r_cb[0], yb = P->r_cb[1], zb = P->r_cb[2];
  if (T) {
    for (int i = 0; i < 6; i++) hydro[i] *= T->fraction;
    if (T->heave_damping != 0.0 || T->pitch_damping != 0.0) {  /* wave radiation */
      double heave = -T->heave_damping * (down[0] * ur + down[1] * vr + down[2] * wr);
      for (int i = 0; i < 3; i++) hydro[i] += heave * down[i];
      hydro[4] -= T->pitch_damping * q;
    }
    b *= T->fraction;
    xb += T->cb[0];
    yb += T->cb[1];
    zb += T->cb[2];
  }
  double fx = -b * down[0], fy = -b * down[1], fz = -b * down[2];
  if (T) {  /* Froude-Krylov at the same centroid: the undisturbed pressure's force */
    fx = T->fk[0] - b * down[0];
    fy = T->fk[1] - b * down[1];
    fz = T->fk[2] - b * down[2];
  }
  double buoy[6] = {fx, fy, fz, yb * fz - zb * fy, zb * fx - xb * fz, xb * fy - yb * fx};

  double cor[6] = {m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u),
                   (iz - iy) * q * r, (ix - iz) * r * p, (iy - ix) * p * q};
  double rigid[6] = {m, m, m, ix, iy, iz};
  double cdot[3] = {-(q * cw - r * cv), -(r * cu - p * cw), -(p * cv - q * cu)};
  if (T) {
    for (int i = 0; i < 3; i++) cdot[i] += T->accel[i];
  }

  double added[6], mass[6];
  for (int i = 0; i < 6; i++) {
    added[i] = P->total[i] - rigid[i];
    mass[i] = P->total[i];
  }
  if (T && T->fraction != 1.0) {  /* the water entrained by the wet part */
    for (int i = 0; i < 6; i++) {
      added[i] *= T->fraction;
      mass[i] = rigid[i] + added[i];
    }
  }

  for (int i = 0; i < 6; i++) {
    double tau = hydro[i] + buoy[i] - cor[i] + external[i];
    if (i < 3) tau += P->weight * down[i] + added[i] * cdot[i];
    if (i == 0) tau += thrust;
    double nu_dot = tau / mass[i];
    out[i] = rigid[i] * nu_dot + cor[i] - (i < 3 ? P->weight * down[i] : 0.0);
  }
}

void auvsim_solver_wrench(const double* nu, const double* down, double rudder, double stern,
                          double thrust, const double* current_b, const double* external,
                          double* out) {
  solver_wrench(&config.p, nu, down, rudder, stern, thrust, current_b, external, NULL, out);
}

/* ---------------------------------------------------------------- ocean */
static void profile_factor(const Ocean* O, double d, double* f, double* df) {
  *f = 1.0;
  *df = 0.0;
  if (O->profile == 1) {
    double D = O->reference_depth, a = O->exponent, ratio = (D - d) / D;
    if (ratio > 1.0) ratio = 1.0;
    if (ratio < 0.0) ratio = 0.0;
    *f = pow(ratio, a);
    if (d > 0 && d < D) *df = -a / D * pow(ratio > POWER_LAW_FLOOR ? ratio : POWER_LAW_FLOOR, a - 1.0);
  } else if (O->profile == 2) {
    int n = O->ntable;
    const double *z = O->table, *v = O->table + n;
    if (d <= z[0]) {
      *f = v[0];
    } else if (d >= z[n - 1]) {
      *f = v[n - 1];
    } else {
      int i = 0;
      while (i < n - 2 && d >= z[i + 1]) i++;
      double slope = (v[i + 1] - v[i]) / (z[i + 1] - z[i]);
      *f = v[i] + (d - z[i]) * slope;
      *df = slope;
    }
  }
}

/* Water velocity c (NED) at position pos and time t, and the terms the body's wrench needs
 * (body frame via R, FRD -> NED row-major): the water's material acceleration
 * Dc/Dt = dc/dt + J c (J = dc/dp: the current's profile slope and gradient, the waves'
 * orbital gradient, symmetric and traceless), the submerged fraction and its centroid. */
static void ocean_terms(const Ocean* O, const mjtNum* R, const mjtNum* pos, double t,
                        double* current_b, Terms* T) {
  double c[3] = {0, 0, O->base[2]}, acc[3] = {0, 0, 0}, eta = 0.0;
  double n = pos[0], e = pos[1], d = pos[2];
  double f, df;
  profile_factor(O, d, &f, &df);
  const double* g = O->gradient;
  c[0] = O->base[0] * f + (g[0] * n + g[1] * e);
  c[1] = O->base[1] * f + (g[2] * n + g[3] * e);
  /* J row-major over (n, e, d): the current's part */
  double J[9] = {g[0], g[1], O->base[0] * df, g[2], g[3], O->base[1] * df, 0, 0, 0};
  double dpos = d > 0 ? d : 0.0;
  if (O->water_depth > 0 && dpos > O->water_depth) dpos = O->water_depth;
  double a1 = 0, a2 = 0, a3 = 0, b1 = 0, b2 = 0;
  if (O->nwaves) {
    double dn, de, dt, dd, sums[12];
    wave_anchor(O, n, e, t, dpos, &dn, &de, &dt, &dd);
    wave_sums(O->nblocks, O->waves, O->anchor, dn, de, dt, dd, O->free_surface, sums);
    for (int i = 0; i < 3; i++) {
      c[i] += sums[i];
      acc[i] += sums[3 + i];
    }
    a1 = sums[6]; a2 = sums[7]; a3 = sums[8]; b1 = sums[9]; b2 = sums[10];
    eta = sums[11];
  }
  J[0] -= a1; J[1] -= a2; J[2] -= b1;
  J[3] -= a2; J[4] -= a3; J[5] -= b2;
  J[6] -= b1; J[7] -= b2; J[8] += a1 + a3;
  for (int i = 0; i < 3; i++) acc[i] += J[3 * i] * c[0] + J[3 * i + 1] * c[1] + J[3 * i + 2] * c[2];
  double fraction = 1.0;
  for (int i = 0; i < 3; i++) T->cb[i] = 0.0;
  T->heave_damping = T->pitch_damping = 0.0;
  if (O->free_surface) {
    double w2 = 0.0, a2s[3];
    for (int i = 0; i < 3; i++) {
      a2s[i] = O->semi[i] * O->semi[i];
      w2 += a2s[i] * R[6 + i] * R[6 + i];
    }
    double depth = d + R[6] * O->centre[0] + R[7] * O->centre[1] + R[8] * O->centre[2];
    double w = sqrt(w2), tt = (depth + eta) / w;
    if (tt > 1.0) tt = 1.0;
    if (tt < -1.0) tt = -1.0;
    double volume = 2.0 + 3.0 * tt - tt * tt * tt;
    fraction = volume / 4.0;
    double zbar = volume <= 0 ? 0.0 : 3.0 * (1.0 - tt * tt) * (1.0 - tt * tt) / (4.0 * volume);
    for (int i = 0; i < 3; i++) T->cb[i] = zbar * a2s[i] * R[6 + i] / w;
    const double* rad = O->radiation;
    double h = depth + eta, heave, pitch;
    if (h >= 0.0) {
      heave = exp(-2.0 * rad[2] * h);
      pitch = exp(-2.0 * rad[3] * h);
    } else {
      heave = pitch = (1.0 - tt * tt) * (1.0 - tt * tt);
    }
    T->heave_damping = rad[0] * heave;
    T->pitch_damping = rad[1] * pitch;
  }
  T->fraction = fraction;
  double mfk = O->displaced_mass * fraction;
  for (int i = 0; i < 3; i++) {
    current_b[i] = R[i] * c[0] + R[3 + i] * c[1] + R[6 + i] * c[2];
    T->accel[i] = R[i] * acc[0] + R[3 + i] * acc[1] + R[6 + i] * acc[2];
    T->fk[i] = mfk * T->accel[i];
  }
}

void auvsim_set_ocean(const Ocean* ocean) { config.ocean = ocean; }

/* For tests: the ocean terms and the solver wrench of the active configuration's ocean at a
 * given pose (R row-major FRD -> NED), position, time and free-joint velocity qv. */
void auvsim_ocean_wrench(const double* R, const double* pos, double t, const double* qv,
                         double rudder, double stern, double thrust, const double* external,
                         double* current_b, double* terms, double* out) {
  double nu[6], down[3] = {R[6], R[7], R[8]};
  Terms T;
  ocean_terms(config.ocean, R, pos, t, current_b, &T);
  for (int i = 0; i < 3; i++) {
    nu[i] = R[i] * qv[0] + R[3 + i] * qv[1] + R[6 + i] * qv[2];
    nu[3 + i] = qv[3 + i];
  }
  solver_wrench(&config.p, nu, down, rudder, stern, thrust, current_b, external, &T, out);
  memcpy(terms, &T, sizeof(T));
}

/* The solver wrench of one free body into qfrc_passive; R = its xmat (FRD -> NED), qv its
 * qvel, act its (rudder, stern, thrust) activations. Returns 0 if the wrench is not finite
 * or beyond `limit` (nothing is then applied), 1 otherwise. */
static int apply_body(const Params* P, const mjtNum* R, const mjtNum* qv, double rudder,
                      double stern, double thrust, const double* cn, const double* external,
                      const Ocean* ocean, const mjtNum* pos, double time, double limit,
                      mjtNum* f) {
  double nu[6], current_b[3], down[3] = {R[6], R[7], R[8]}, out[6];
  Terms terms, *T = NULL;
  for (int i = 0; i < 3; i++) {
    nu[i] = R[i] * qv[0] + R[3 + i] * qv[1] + R[6 + i] * qv[2];
    current_b[i] = R[i] * cn[0] + R[3 + i] * cn[1] + R[6 + i] * cn[2];
    nu[3 + i] = qv[3 + i];
  }
  if (ocean) {
    ocean_terms(ocean, R, pos, time, current_b, &terms);
    T = &terms;
  }
  solver_wrench(P, nu, down, rudder, stern, thrust, current_b, external, T, out);
  if (limit > 0) {
    for (int i = 0; i < 6; i++)
      if (!(fabs(out[i]) <= limit)) return 0;  /* also catches NaN */
  }
  for (int i = 0; i < 3; i++) {
    f[i] += R[3 * i] * out[0] + R[3 * i + 1] * out[1] + R[3 * i + 2] * out[2];
    f[3 + i] += out[3 + i];
  }
  return 1;
}

void auvsim_passive(const mjModel* m, mjData* d) {
  if (m != config.model) return;
  const int* a = config.act_adr;
  apply_body(&config.p, d->xmat + 9 * config.body, d->qvel + config.qvel_adr, d->act[a[0]],
             d->act[a[1]], d->act[a[2]], config.current_ned, config.external, config.ocean,
             d->xpos + 3 * config.body, d->time, 0.0, d->qfrc_passive + config.qvel_adr);
}

/* ---------------------------------------------------------------- fleet: N bodies */
typedef struct {
  const mjModel* model;
  int n;
  const Params* params;     /* n */
  const int* body;          /* n: body id */
  const int* qvel_adr;      /* n: first dof of the free joint */
  const int* act_adr;       /* 3n: rudder, stern, thrust activation addresses */
  const double* current;    /* 3n: NED current [m/s] */
  const double* external;   /* 6n: body-frame disturbance wrench [N, N m] */
  int* active;              /* n: 1 = apply forces; set to 0 here when a wrench blows up */
  double limit;             /* |solver wrench| bound [N, N m] beyond which a body diverged */
  const Ocean* ocean;       /* n or NULL: each vehicle's ocean (auvsim_fleet_set_ocean) */
} Fleet;

static Fleet fleet;

/* Arrays are borrowed, not copied: the caller keeps them alive and may change their
 * contents between steps (external wrench, active flags). */
void auvsim_fleet_configure(const mjModel* model, int n, const double* params, const int* body,
                            const int* qvel_adr, const int* act_adr, const double* current,
                            const double* external, int* active, double limit) {
  fleet.model = model;
  fleet.n = n;
  fleet.params = (const Params*)params;
  fleet.body = body;
  fleet.qvel_adr = qvel_adr;
  fleet.act_adr = act_adr;
  fleet.current = current;
  fleet.external = external;
  fleet.active = active;
  fleet.limit = limit;
  fleet.ocean = NULL;
}

/* After auvsim_fleet_configure: n Ocean structs (borrowed), or NULL for still water. */
void auvsim_fleet_set_ocean(const Ocean* ocean) { fleet.ocean = ocean; }

void auvsim_fleet_passive(const mjModel* m, mjData* d) {
  if (m != fleet.model) return;
  for (int k = 0; k < fleet.n; k++) {
    if (!fleet.active[k]) continue;
    const int* a = fleet.act_adr + 3 * k;
    int adr = fleet.qvel_adr[k];
    if (!apply_body(fleet.params + k, d->xmat + 9 * fleet.body[k], d->qvel + adr,
                    d->act[a[0]], d->act[a[1]], d->act[a[2]], fleet.current + 3 * k,
                    fleet.external + 6 * k, fleet.ocean ? fleet.ocean + k : NULL,
                    d->xpos + 3 * fleet.body[k], d->time, fleet.limit, d->qfrc_passive + adr))
      fleet.active[k] = 0;
  }
}

/* Compiled twin of auvsim/hydrodynamics.py for MuJoCo's mjcb_passive.
 *
 * Same equations, same order of operations; tests/test_native.py checks it against the
 * Python functions on random states and tests/test_reference.py against an independent
 * integration. Configuration is global, like MuJoCo's callbacks: auvsim_configure()
 * before stepping. Body frame FRD, world NED, SI units.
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

typedef struct {
  double c[N_COEFFICIENTS];
  double mass, inertia[3], total[6], weight, buoyancy, r_cb[3];
} Params;

typedef struct {
  Params p;
  const mjModel* model;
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

void auvsim_set_external(const double* wrench) {
  memcpy(config.external, wrench, 6 * sizeof(double));
}

/* nu[6] body velocity, down[3] NED down axis in body, current_b[3]; out[6] solver wrench. */
void auvsim_solver_wrench(const double* nu, const double* down, double rudder, double stern,
                          double thrust, const double* current_b, const double* external,
                          double* out) {
  const Params* P = &config.p;
  const double* c = P->c;
  const double m = P->mass, ix = P->inertia[0], iy = P->inertia[1], iz = P->inertia[2];
  double u = nu[0], v = nu[1], w = nu[2], p = nu[3], q = nu[4], r = nu[5];
  double cu = current_b[0], cv = current_b[1], cw = current_b[2];
  double ur = u - cu, vr = v - cv, wr = w - cw, uu = ur * ur;

  double hydro[6];
  hydro[0] = c[C_Xuu] * sgnsq(ur) + c[C_Xvv] * vr * vr + c[C_Xww] * wr * wr
           + c[C_Xrr] * r * r + c[C_Xqq] * q * q
           + uu * (c[C_Xdrdr] * rudder * rudder + c[C_Xdsds] * stern * stern);
  hydro[1] = c[C_Yv] * ur * vr + (c[C_Yr] + m) * ur * r + c[C_Yvv] * sgnsq(vr)
           + c[C_Yrr] * sgnsq(r) + c[C_Ydr] * uu * rudder;
  hydro[2] = c[C_Zw] * ur * wr + (c[C_Zq] - m) * ur * q + c[C_Zww] * sgnsq(wr)
           + c[C_Zqq] * sgnsq(q) + c[C_Zds] * uu * stern;
  hydro[3] = c[C_Kp] * ur * p + c[C_Kpp] * sgnsq(p);
  hydro[4] = c[C_Mw] * ur * wr + c[C_Mq] * ur * q + c[C_Mww] * sgnsq(wr)
           + c[C_Mqq] * sgnsq(q) + c[C_Mds] * uu * stern;
  hydro[5] = c[C_Nv] * ur * vr + c[C_Nr] * ur * r + c[C_Nvv] * sgnsq(vr)
           + c[C_Nrr] * sgnsq(r) + c[C_Ndr] * uu * rudder;

  double b = P->buoyancy, xb = P->r_cb[0], yb = P->r_cb[1], zb = P->r_cb[2];
  double fx = -b * down[0], fy = -b * down[1], fz = -b * down[2];
  double buoy[6] = {fx, fy, fz, yb * fz - zb * fy, zb * fx - xb * fz, xb * fy - yb * fx};

  double cor[6] = {m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u),
                   (iz - iy) * q * r, (ix - iz) * r * p, (iy - ix) * p * q};
  double rigid[6] = {m, m, m, ix, iy, iz};
  double cdot[3] = {-(q * cw - r * cv), -(r * cu - p * cw), -(p * cv - q * cu)};

  for (int i = 0; i < 6; i++) {
    double tau = hydro[i] + buoy[i] - cor[i] + external[i];
    if (i < 3) tau += P->weight * down[i] + (P->total[i] - rigid[i]) * cdot[i];
    if (i == 0) tau += thrust;
    double nu_dot = tau / P->total[i];
    out[i] = rigid[i] * nu_dot + cor[i] - (i < 3 ? P->weight * down[i] : 0.0);
  }
}

void auvsim_passive(const mjModel* m, mjData* d) {
  if (m != config.model) return;
  const mjtNum* R = d->xmat + 9 * config.body;  /* body FRD -> NED, row-major */
  const mjtNum* qv = d->qvel + config.qvel_adr;
  const double* cn = config.current_ned;
  double nu[6], current_b[3], down[3] = {R[6], R[7], R[8]}, out[6];
  for (int i = 0; i < 3; i++) {
    nu[i] = R[i] * qv[0] + R[3 + i] * qv[1] + R[6 + i] * qv[2];
    current_b[i] = R[i] * cn[0] + R[3 + i] * cn[1] + R[6 + i] * cn[2];
    nu[3 + i] = qv[3 + i];
  }
  auvsim_solver_wrench(nu, down, d->act[config.act_adr[0]], d->act[config.act_adr[1]],
                       d->act[config.act_adr[2]], current_b, config.external, out);
  mjtNum* f = d->qfrc_passive + config.qvel_adr;
  for (int i = 0; i < 3; i++) {
    f[i] += R[3 * i] * out[0] + R[3 * i + 1] * out[1] + R[3 * i + 2] * out[2];
    f[3 + i] += out[3 + i];
  }
}

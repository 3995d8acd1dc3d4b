// The touch-down pipeline's numerical core (pinhop/planning/touchdown.py), pure C.
//
// Three kernels, each the compiled twin of a Python reference the tests compare it with:
//   pk_impact_newton_euler  pinhop.planning.impact._newton_euler (section 3.3, the 9 x 9
//                           percussion system of docs/ERRATA.md item 4) and the kinetic
//                           energies before and after (Pinocchio's computeKineticEnergy);
//   pk_foot_fixed_dynamics  pinhop.planning.stance.foot_fixed_dynamics (the KKT solve of the
//                           foot-fixed equations of motion) as the fixed-base chain it is;
//   pk_stance_path          pinhop.planning.stance._check_path's decision (joint limits and
//                           knee / hip above the foothold at the check samples).
// Robot parameters come in one array laid out as PK_TD_PARAMS below (the Python wrapper
// packs it once per RobotParameters). No allocation; -ffp-contract=off arithmetic.

#include <cmath>
#include <cstdint>

#include "pk.h"

namespace {

// layout of the parameter array (pinhop/planning/touchdown_kernels.py packs it)
// (the COG levers A, B, C of eq. (2) last)
enum Param { L1, L2, L3, M1, M2, M3, I1, I2, I3, ALPHA, BETA, GAMMA, GRAV, LEVER_A, LEVER_B,
             LEVER_C, NPARAM };

// Solve a x = b in place (a: n x n row-major, b: n) by Gaussian elimination with partial
// pivoting (LAPACK's dgesv pivots the same way). Returns 0, or 1 for a singular matrix.
int solve_in_place(int n, double* a, double* b) {
  for (int k = 0; k < n; ++k) {
    int pivot = k;
    double best = std::fabs(a[k * n + k]);
    for (int i = k + 1; i < n; ++i) {
      const double m = std::fabs(a[i * n + k]);
      if (m > best) {
        best = m;
        pivot = i;
      }
    }
    if (!(best > 0.0)) return 1;
    if (pivot != k) {
      for (int j = 0; j < n; ++j) {
        const double t = a[k * n + j];
        a[k * n + j] = a[pivot * n + j];
        a[pivot * n + j] = t;
      }
      const double t = b[k];
      b[k] = b[pivot];
      b[pivot] = t;
    }
    const double inv = 1.0 / a[k * n + k];
    for (int i = k + 1; i < n; ++i) {
      const double f = a[i * n + k] * inv;
      if (f == 0.0) continue;
      for (int j = k + 1; j < n; ++j) a[i * n + j] -= f * a[k * n + j];
      b[i] -= f * b[k];
    }
  }
  for (int k = n - 1; k >= 0; --k) {
    double s = b[k];
    for (int j = k + 1; j < n; ++j) s -= a[k * n + j] * b[j];
    b[k] = s / a[k * n + k];
  }
  return 0;
}

// Link geometry of section 3.3 relative to F: knee K, hip H, link COGs G1..G3, and the
// maps L_i (2 x 3) with V_Gi = V_F + L_i u for the paper's rates u = (th12', th23', th3').
struct Chain {
  double kx, ky, hx, hy, g1x, g1y, g2x, g2y, g3x, g3y;
  double maps[3][2][3];
};

// The same operations, in the same order, as _newton_euler_system (pinhop/planning/impact.py).
void chain_of(const double* p, double theta12, double theta23, double theta3, Chain* c) {
  const double th2 = theta3 - theta23;
  const double th1 = th2 - theta12;
  const double c1 = std::cos(th1), s1 = std::sin(th1);
  const double c2 = std::cos(th2), s2 = std::sin(th2);
  const double c3 = std::cos(theta3), s3 = std::sin(theta3);
  const double l1 = p[L1], l2 = p[L2], l3 = p[L3];
  c->kx = l1 * c1;
  c->ky = l1 * s1;
  c->hx = c->kx + l2 * c2;
  c->hy = c->ky + l2 * s2;
  c->g1x = p[ALPHA] * l1 * c1;
  c->g1y = p[ALPHA] * l1 * s1;
  c->g2x = c->kx + p[BETA] * l2 * c2;
  c->g2y = c->ky + p[BETA] * l2 * s2;
  c->g3x = c->hx + p[GAMMA] * l3 * c3;
  c->g3y = c->hy + p[GAMMA] * l3 * s3;
  const double seg[3][3][2] = {
      {{c->g1x, c->g1y}, {0.0, 0.0}, {0.0, 0.0}},
      {{c->kx, c->ky}, {c->g2x - c->kx, c->g2y - c->ky}, {0.0, 0.0}},
      {{c->kx, c->ky}, {c->hx - c->kx, c->hy - c->ky}, {c->g3x - c->hx, c->g3y - c->hy}},
  };
  for (int i = 0; i < 3; ++i) {
    // perp(r) = (-r_y, r_x)
    const double p0[2] = {-seg[i][0][1], seg[i][0][0]};
    const double p1[2] = {-seg[i][1][1], seg[i][1][0]};
    const double p2[2] = {-seg[i][2][1], seg[i][2][0]};
    for (int r = 0; r < 2; ++r) {
      c->maps[i][r][0] = -p0[r];
      c->maps[i][r][1] = -p0[r] - p1[r];
      c->maps[i][r][2] = p0[r] + p1[r] + p2[r];
    }
  }
}

// Kinetic energy of the three links [J]: foot velocity (world), paper rates u.
double kinetic_energy(const double* p, const Chain& c, const double foot[2], const double u[3]) {
  const double w[3] = {-u[0] - u[1] + u[2], -u[1] + u[2], u[2]};
  const double masses[3] = {p[M1], p[M2], p[M3]};
  const double inertias[3] = {p[I1], p[I2], p[I3]};
  double energy = 0.0;
  for (int i = 0; i < 3; ++i) {
    double vel[2];
    for (int r = 0; r < 2; ++r) {
      const double* l = c.maps[i][r];
      vel[r] = foot[r] + l[0] * u[0] + l[1] * u[1] + l[2] * u[2];
    }
    energy += masses[i] * (vel[0] * vel[0] + vel[1] * vel[1]) + inertias[i] * w[i] * w[i];
  }
  return 0.5 * energy;
}

// The 9 x 9 system of _newton_euler_system: unknowns 0-2 rates after, 3-4 P_F, 5-6 P_K,
// 7-8 P_H; rows: each link's linear momentum (2 rows), then its angular momentum.
void impact_system(const double* p, const Chain& c, const double foot[2], const double u[3],
                   double* a, double* rhs) {
  for (int k = 0; k < 81; ++k) a[k] = 0.0;
  const double masses[3] = {p[M1], p[M2], p[M3]};
  const double inertias[3] = {p[I1], p[I2], p[I3]};
  const double w_minus[3] = {-u[0] - u[1] + u[2], -u[1] + u[2], u[2]};
  static const double rate_rows[3][3] = {{-1.0, -1.0, 1.0}, {0.0, -1.0, 1.0}, {0.0, 0.0, 1.0}};
  for (int i = 0; i < 3; ++i) {
    for (int r = 0; r < 2; ++r) {
      const double* l = c.maps[i][r];
      double* row = a + 9 * (2 * i + r);
      for (int k = 0; k < 3; ++k) row[k] = masses[i] * l[k];
      rhs[2 * i + r] = masses[i] * (foot[r] + l[0] * u[0] + l[1] * u[1] + l[2] * u[2]);
      row[3 + 2 * i + r] = -1.0;
      if (i < 2) row[5 + 2 * i + r] = 1.0;
    }
  }
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) a[9 * (6 + i) + k] = inertias[i] * rate_rows[i][k];
    rhs[6 + i] = inertias[i] * w_minus[i];
  }
  double* r6 = a + 54;
  double* r7 = a + 63;
  double* r8 = a + 72;
  r6[3] = -c.g1y;
  r6[4] = c.g1x;
  r6[5] = -(c.ky - c.g1y);
  r6[6] = c.kx - c.g1x;
  r7[5] = c.ky - c.g2y;
  r7[6] = -(c.kx - c.g2x);
  r7[7] = -(c.hy - c.g2y);
  r7[8] = c.hx - c.g2x;
  r8[7] = c.hy - c.g3y;
  r8[8] = -(c.hx - c.g3x);
}

// Moments about F, K, H of the links beyond each (Newton-Euler of the chain, the foot at
// rest): generalized forces on (theta1, theta12, theta23) for absolute angles (cos, sin),
// absolute rates w and accelerations e, gravity g; force: the sum of m_i (a_Gi - g) [N].
void chain_moments(const double* p, const double cs[3][2], const double w[3], const double e[3],
                   double g, double out[3], double force[2]) {
  const double lengths[3] = {p[L1], p[L2], p[L3]};
  const double ratios[3] = {p[ALPHA], p[BETA], p[GAMMA]};
  const double masses[3] = {p[M1], p[M2], p[M3]};
  const double inertias[3] = {p[I1], p[I2], p[I3]};
  double jx = 0.0, jy = 0.0, ax = 0.0, ay = 0.0;
  double joint[3][2], term[3][5];
  for (int i = 0; i < 3; ++i) {
    const double c = cs[i][0], s = cs[i][1];
    const double ux = -s * e[i] - c * w[i] * w[i], uy = c * e[i] - s * w[i] * w[i];
    const double r = ratios[i] * lengths[i];
    joint[i][0] = jx;
    joint[i][1] = jy;
    term[i][0] = jx + r * c;
    term[i][1] = jy + r * s;
    term[i][2] = masses[i] * (ax + r * ux);
    term[i][3] = masses[i] * (ay + r * uy + g);
    term[i][4] = inertias[i] * e[i];
    jx += lengths[i] * c;
    jy += lengths[i] * s;
    ax += lengths[i] * ux;
    ay += lengths[i] * uy;
  }
  force[0] = term[0][2] + term[1][2] + term[2][2];
  force[1] = term[0][3] + term[1][3] + term[2][3];
  for (int j = 0; j < 3; ++j) {
    double total = 0.0;
    for (int i = j; i < 3; ++i) {
      total += term[i][4] + (term[i][0] - joint[j][0]) * term[i][3] -
               (term[i][1] - joint[j][1]) * term[i][2];
    }
    out[j] = total;
  }
}

// pk_impact_newton_euler's work.
int64_t impact_core(const double* p, const double* q, const double* v, double* out) {
  // q_to_paper and v_to_paper (pinhop/model/coordinates.py)
  const double theta1 = std::atan2(q[3], q[2]);
  const double theta3 = theta1 + q[4] + q[5];
  Chain c;
  chain_of(p, q[4], q[5], theta3, &c);
  const double foot[2] = {q[2] * v[0] + -q[3] * v[1], q[3] * v[0] + q[2] * v[1]};
  const double u[3] = {v[3], v[4], v[2] + v[3] + v[4]};
  double a[81];
  impact_system(p, c, foot, u, a, out);
  if (solve_in_place(9, a, out) != 0) return 1;
  const double rest[2] = {0.0, 0.0};
  out[9] = kinetic_energy(p, c, foot, u);
  out[10] = kinetic_energy(p, c, rest, out);
  return 0;
}

// The foot's world acceleration is zero, so the joints move as a fixed-base chain:
// M (3 x 3, from the chain's moments at unit accelerations) and the bias h (rates and
// gravity) give the joint accelerations; a[0:2] = (w1 v_y, -w1 v_x) keeps the root's
// origin unaccelerated; R = sum m_i (a_Gi - g).
int64_t foot_fixed_core(const double* p, const double* q, const double* v, const double* tau,
                        double* out) {
  const double theta1 = std::atan2(q[3], q[2]);
  const double th[3] = {theta1, theta1 + q[4], theta1 + q[4] + q[5]};
  double cs[3][2];
  for (int i = 0; i < 3; ++i) {
    cs[i][0] = std::cos(th[i]);
    cs[i][1] = std::sin(th[i]);
  }
  const double w[3] = {v[2], v[2] + v[3], v[2] + v[3] + v[4]};
  const double zero[3] = {0.0, 0.0, 0.0};
  double bias[3], force[2], mass[9], rhs[3];
  chain_moments(p, cs, w, zero, p[GRAV], bias, force);
  // generalized (theta1, theta12, theta23) to absolute accelerations: columns of T^-1
  static const double unit[3][3] = {{1.0, 1.0, 1.0}, {0.0, 1.0, 1.0}, {0.0, 0.0, 1.0}};
  for (int j = 0; j < 3; ++j) {
    double column[3];
    chain_moments(p, cs, zero, unit[j], 0.0, column, force);
    for (int i = 0; i < 3; ++i) mass[3 * i + j] = column[i];
  }
  for (int i = 0; i < 3; ++i) rhs[i] = tau[2 + i] - bias[i];
  if (solve_in_place(3, mass, rhs) != 0) return 1;
  const double e[3] = {rhs[0], rhs[0] + rhs[1], rhs[0] + rhs[1] + rhs[2]};
  double moments[3];
  chain_moments(p, cs, w, e, p[GRAV], moments, force);
  out[0] = v[2] * v[1];
  out[1] = -v[2] * v[0];
  out[2] = rhs[0];
  out[3] = rhs[1];
  out[4] = rhs[2];
  out[5] = force[0];
  out[6] = force[1];
  return 0;
}

// X_G of a Pinocchio configuration, eq. (1): pinhop.planning.touchdown.cog_x.
double cog_x(const double* p, const double* q) {
  const double theta3 = std::atan2(q[3], q[2]) + q[4] + q[5];
  const double theta2 = theta3 - q[5];
  const double theta1 = theta2 - q[4];
  return q[0] + (p[LEVER_A] * std::cos(theta1) + p[LEVER_B] * std::cos(theta2) +
                 p[LEVER_C] * std::cos(theta3));
}

}  // namespace

// The impact of section 3.3 by the paper's Newton-Euler equations.
// q[6], v[5]: Pinocchio state just before the impact. out[11]: the system's unknowns
// (theta12dot+, theta23dot+, theta3dot+, P_F, P_K, P_H), then the kinetic energies before
// and after [J]. Returns 0, or 1 when the system is singular.
PK_API int64_t pk_impact_newton_euler(const double* p, const double* q, const double* v,
                                      double* out) {
  return impact_core(p, q, v, out);
}

// Foot-fixed forward dynamics: M a + h = tau + J^T R with J a + Jdot v = 0 at the ankle F
// (the root joint's origin). q[6], v[5], tau[5] (tau[0:2] unused: zero by contract).
// out[7]: the Pinocchio acceleration a (5) and the ground reaction R (world X, Y) [N].
// Returns 0, or 1 for a singular mass matrix.
PK_API int64_t pk_foot_fixed_dynamics(const double* p, const double* q, const double* v,
                                      const double* tau, double* out) {
  return foot_fixed_core(p, q, v, tau, out);
}

// The touch-down pipeline's numbers in one call (pinhop.planning.touchdown.plan_touchdown):
// the impact of q[6], v[5] (out[0:11] as pk_impact_newton_euler), the post-impact
// acceleration with the held torques tau[5] (out[11:16], pk_foot_fixed_dynamics at
// v_plus = (0, 0, x2 - x1 - x0, x0, x1)), and X_G of q and of the next take-off's q_to[6]
// (out[16], out[17], eq. (28)'s COG abscissas). Returns 0, or 1 for a singular system.
PK_API int64_t pk_touchdown(const double* p, const double* q, const double* v,
                            const double* tau, const double* q_to, double* out) {
  if (impact_core(p, q, v, out) != 0) return 1;
  const double v_plus[5] = {0.0, 0.0, out[2] - out[1] - out[0], out[0], out[1]};
  double dynamics[7];
  if (foot_fixed_core(p, q, v_plus, tau, dynamics) != 0) return 1;
  for (int k = 0; k < 5; ++k) out[11 + k] = dynamics[k];
  out[16] = cog_x(p, q);
  out[17] = cog_x(p, q_to);
  return 0;
}

// Number of doubles in the parameter array (the wrapper checks it).
PK_API int64_t pk_touchdown_param_count() { return NPARAM; }

// The first fault of a planned stance at n equally spaced samples of [0, duration] (numpy's
// linspace): coefficients[18]: the quintics of theta12, theta23, theta1 in s = t / T (c0..c5
// each); limits[4]: knee lower, upper, hip lower, upper [rad]; p: lengths l1, l2.
// fault[2]: (kind, sample) with kind 0 none, 1 knee limit, 2 hip limit (the first sample out
// of its limits), 3 knee, 4 hip below the foothold (the lowest sample, height <= 0).
PK_API void pk_stance_path(const double* p, const double* coefficients, double duration,
                           int64_t n, const double* limits, int64_t* fault) {
  fault[0] = 0;
  fault[1] = 0;
  if (n < 2) return;
  const double step = duration / static_cast<double>(n - 1);
  int64_t first_bad[2] = {-1, -1};
  int64_t lowest[2] = {0, 0};
  double low[2] = {INFINITY, INFINITY};
  for (int64_t k = 0; k < n; ++k) {
    const double t = k == n - 1 ? duration : static_cast<double>(k) * step + 0.0;
    const double s = t / duration;
    double angle[3];
    for (int j = 0; j < 3; ++j) {
      const double* c = coefficients + 6 * j;
      angle[j] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
    }
    for (int j = 0; j < 2; ++j) {
      if (first_bad[j] < 0 && (angle[j] < limits[2 * j] || angle[j] > limits[2 * j + 1])) {
        first_bad[j] = k;
      }
    }
    const double knee = p[L1] * std::sin(angle[2]);
    const double hip = knee + p[L2] * std::sin(angle[2] + angle[0]);
    // np.argmin: the first minimum (a NaN counts as the minimum, here as never below 0)
    if (knee < low[0]) {
      low[0] = knee;
      lowest[0] = k;
    }
    if (hip < low[1]) {
      low[1] = hip;
      lowest[1] = k;
    }
  }
  for (int j = 0; j < 2; ++j) {
    if (first_bad[j] >= 0) {
      fault[0] = 1 + j;
      fault[1] = first_bad[j];
      return;
    }
  }
  for (int j = 0; j < 2; ++j) {
    if (low[j] <= 0.0) {
      fault[0] = 3 + j;
      fault[1] = lowest[j];
      return;
    }
  }
}


// The flight planner's passes in scalar C (section 3.2.3): pinhop/planning/flight/passes.py
// operation for operation, so that a compiled plan equals the Python one to round-off.
//
// One call, pk_flight_iterate, runs the whole theta3dot_td iteration of one plan: per pass the
// boundary accelerations (eqs. 4-6), the two quintics, their values at the quadrature nodes,
// theta3* along the uncorrected plan (eq. 16), the foot pull-up gains (eqs. 22-27), eq. (17)
// along the corrected plan and the update of theta3dot_td (the paper's or the secant).
//
// Arithmetic: the same expressions in the same order as the Python (no FMA: the library is
// built with -ffp-contract=off), glibc's sin/cos/asin/atan2 as Python's math module calls
// them, IEEE remainder (exact), and math.fsum's exactly rounded sum. The small matrix
// products numpy hands to BLAS are summed as OpenBLAS's x86-64 FMA kernels sum them (the
// quintics at the nodes, evaluate_rows: then every pass equals the Python's to the bit) or
// term by term (the check grid in planner_check.cpp: its numbers agree to round-off).
//
// Where Python would raise something other than the planner's typed errors (math's domain
// error on cos(inf), ZeroDivisionError), the call returns PH_PLAN_FALLBACK and the caller
// runs the Python passes, so every such input gets exactly the Python path's behaviour.

#include "planner.h"

#include <utility>

namespace {

using namespace pk_planner;

// The per-plan problem (FlightProblem of passes.py), flattened; offsets into `problem`.
struct End {
  const double* inverse;  // 9, row-major
  const double* lc;       // 3
  const double* ls;       // 3
  const double* esin;     // 3
};

struct Problem {
  double T;
  End takeoff, touchdown;
  const double* forcing;    // (takeoff x, y, touch-down x, y)
  const double* shapes;     // theta12, 23, 3 at take-off, then at touch-down
  const double* to_rates;   // bo1, bo2, bo3, io13, io23, io33
  const double* td_rates;   // u1d0, u1dw, u2d0, u2dw, mud0, mudw
  const double* pullup;     // a, b, c, Y_G(t*) - y_target, knee sign
  const double* quad;       // d1, e12, e13, e23, d1 + d2, d1 + d2 + d3
  int n, m;                 // nodes N, star nodes M
  const double* evaluation; // 6 x (2N + 2(M + 1)), row-major
  const double* star_weights;  // M
  const double* corrected;     // (f, df, w) at each of the N nodes
  const double* w_star;        // N
};


End end_at(const double* p) { return End{p, p + 9, p + 12, p + 15}; }

Problem unpack(const double* p, const double* prof, int n, int m) {
  Problem f;
  f.T = p[0];
  f.takeoff = end_at(p + 1);
  f.touchdown = end_at(p + 19);
  f.forcing = p + 37;
  f.shapes = p + 41;
  f.to_rates = p + 47;
  f.td_rates = p + 53;
  f.pullup = p + 59;
  f.quad = p + 64;
  f.n = n;
  f.m = m;
  const int cols = 2 * n + 2 * (m + 1);
  f.evaluation = prof;
  f.star_weights = prof + 6 * cols;
  f.corrected = f.star_weights + m;
  f.w_star = f.corrected + 3 * n;
  return f;
}


// boundary_accelerations of passes.py: eqs. (4)-(6) at one end.
void boundary_accelerations(const End& e, const double* forcing, double u1, double u2,
                            double u3, double* out) {
  const double sq1 = u1 * u1, sq2 = u2 * u2, sq3 = u3 * u3;
  const double k1 = forcing[0] + e.lc[0] * sq1 + e.lc[1] * sq2 + e.lc[2] * sq3;
  const double k2 = forcing[1] + e.ls[0] * sq1 + e.ls[1] * sq2 + e.ls[2] * sq3;
  const double r12 = u2 - u1, r23 = u3 - u2;
  const double h12 = e.esin[0] * r12, h23 = e.esin[1] * r23, h13 = e.esin[2] * (r12 + r23);
  const double k3 = (h12 + h13) * u1 + (h12 + h23) * u2 + (h23 + h13) * u3;
  const double* i = e.inverse;
  out[0] = i[0] * k1 + i[1] * k2 + i[2] * k3;
  out[1] = i[3] * k1 + i[4] * k2 + i[5] * k3;
  out[2] = i[6] * k1 + i[7] * k2 + i[8] * k3;
}

// quintic_coefficients of planning/polynomials.py.
void quintic(double x0, double v0, double a0, double x1, double v1, double a1, double* c) {
  const double c2 = 0.5 * a0;
  const double r0 = x1 - (x0 + v0 + c2);
  const double r1 = v1 - (v0 + 2.0 * c2);
  const double r2 = a1 - 2.0 * c2;
  c[0] = x0;
  c[1] = v0;
  c[2] = c2;
  c[3] = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
  c[4] = -15.0 * r0 + 7.0 * r1 - r2;
  c[5] = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
}

// steer_quintics of passes.py: returns mu_G, writes both quintics (12 numbers).
double steer_quintics(const Problem& f, double w, double* coefficients) {
  const double T = f.T, T2 = T * T;
  const double* d = f.td_rates;
  const double* o = f.to_rates;
  const double u1d = d[0] + d[1] * w, u2d = d[2] + d[3] * w;
  const double mu = d[4] + d[5] * w;
  const double u1o = o[0] + o[3] * mu, u2o = o[1] + o[4] * mu, u3o = o[2] + o[5] * mu;
  double eo[3], ed[3];
  boundary_accelerations(f.takeoff, f.forcing, u1o, u2o, u3o, eo);
  boundary_accelerations(f.touchdown, f.forcing + 2, u1d, u2d, w, ed);
  const double* p = f.shapes;
  quintic(p[0], (u2o - u1o) * T, (eo[1] - eo[0]) * T2, p[3], (u2d - u1d) * T,
          (ed[1] - ed[0]) * T2, coefficients);
  quintic(p[1], (u3o - u2o) * T, (eo[2] - eo[1]) * T2, p[4], (w - u2d) * T,
          (ed[2] - ed[1]) * T2, coefficients + 6);
  return mu;
}

// Both quintics at every column of the evaluation matrix (numpy's product in passes.py).
// The sum as OpenBLAS's dgemm kernels form it on x86-64 with FMA (one fused multiply-add
// per term, in order): then the rows equal numpy's to the bit (3,000 random products
// checked); a BLAS that sums otherwise differs from them by round-off.
void evaluate_rows(const Problem& f, const double* coefficients, double* row12, double* row23) {
  const int cols = 2 * f.n + 2 * (f.m + 1);
  const double* e = f.evaluation;
  for (int j = 0; j < cols; ++j) {
    double s12 = coefficients[0] * e[j], s23 = coefficients[6] * e[j];
    for (int k = 1; k < 6; ++k) {
      const double ekj = e[k * cols + j];
      s12 = std::fma(coefficients[k], ekj, s12);
      s23 = std::fma(coefficients[6 + k], ekj, s23);
    }
    row12[j] = s12;
    row23[j] = s23;
  }
}



// One branch of eqs. (26)-(27): (K12, K23, zeta12*) (pullup.py _solutions).
struct Candidate {
  double K12, K23, zeta12;
};

// _solutions of planning/pullup.py: up to four candidates; returns their number, or a code.
int64_t pullup_candidates(double a, double b, double C1, double B1, double B2, double zeta3,
                          double theta12, double theta23, Candidate* out, Flags& flags) {
  const double A1 = a, A2 = b;
  if (std::fabs(B1) < 1e-12 * (std::fabs(B2) + std::fabs(a) + 1.0)) return PH_PLAN_B1_ZERO;
  const double A1B2 = A1 * A1 * B2 * B2;
  const double B1s = B1 * B1;
  const double qa = A1B2 - A2 * A2 * B1s;
  const double qb = 2.0 * A2 * B1s * C1;
  const double qc = B1s * A1 * A1 - B1s * C1 * C1 - A1B2;
  double roots[2];
  int count = 0;
  if (std::fabs(qa) < 1e-14 * (std::fabs(qb) + std::fabs(qc))) {
    if (qb != 0.0) roots[count++] = -qc / qb;
  } else {
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc < 0.0) return 0;
    const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));
    flags.divisor(qa);
    roots[count++] = q / qa;
    if (q != 0.0) roots[count++] = qc / q;
  }
  int found = 0;
  for (int r = 0; r < count; ++r) {
    double x2 = roots[r];
    if (!(-1.0 - kUnitSlack <= x2 && x2 <= 1.0 + kUnitSlack)) continue;
    flags.divisor(B1);
    x2 = x2 < -1.0 ? -1.0 : (x2 > 1.0 ? 1.0 : x2);
    const double base = std::asin(x2);
    const double x1 = (C1 - A2 * x2) / A1;  // eq. (26)
    const double y1 = -B2 * std::cos(base) / B1;  // eq. (27)
    const double alpha2s[2] = {base, M_PI - base};
    const double alpha1s[2] = {std::atan2(x1, y1), std::atan2(x1, -y1)};
    for (int branch = 0; branch < 2; ++branch) {
      const double r23 = theta23 - zeta3 + alpha2s[branch];
      const double r12 = theta12 - alpha2s[branch] + alpha1s[branch];
      flags.angle(r23);
      flags.angle(r12);
      const double zeta23 = theta23 - std::remainder(r23, kTwoPi);
      const double zeta12 = theta12 - std::remainder(r12, kTwoPi);
      out[found++] = Candidate{zeta12 - theta12, zeta23 - theta23, zeta12};
    }
  }
  return found;
}

// pullup_gains of planning/pullup.py: the knee-preserving branch with the smallest |K|.
int64_t pullup_gains(const double* pull, double C1, double B1, double B2, double zeta3,
                     double theta12, double theta23, double* gains, double* detail,
                     Flags& flags) {
  Candidate c[4];
  const int64_t count =
      pullup_candidates(pull[0], pull[1], C1, B1, B2, zeta3, theta12, theta23, c, flags);
  if (count < 0) return count;
  if (count == 0) {
    detail[0] = C1;
    return PH_PLAN_NO_ROOT;
  }
  const double knee_sign = pull[4];
  int best = -1;
  double size = INFINITY;
  for (int i = 0; i < count; ++i) {
    const double kz = knee_sign * c[i].zeta12;
    const double ci = std::fabs(c[i].K12) + std::fabs(c[i].K23);
    if (0.0 < kz && kz < M_PI && ci < size) {
      best = i;
      size = ci;
    }
  }
  if (best < 0) {
    detail[0] = static_cast<double>(count);
    for (int i = 0; i < count; ++i) detail[1 + i] = c[i].zeta12;
    return PH_PLAN_KNEE_FLIPS;
  }
  gains[0] = c[best].K12;
  gains[1] = c[best].K23;
  return 0;
}

// math.fsum (CPython's msum: Shewchuk's partials, then the correctly rounded total). Finite
// inputs only; a non-finite partial sets the fallback (Python's own special cases decide).
double fsum(const double* x, const double* y, int count, Flags& flags) {
  double partials[kMaxNodes + 2];
  int n = 0;
  for (int j = 0; j < count; ++j) {
    double v = x[j] * y[j];
    int i = 0;
    for (int p = 0; p < n; ++p) {
      double u = partials[p];
      if (std::fabs(v) < std::fabs(u)) std::swap(u, v);
      const double hi = v + u;
      const double lo = u - (hi - v);
      if (lo != 0.0) partials[i++] = lo;
      v = hi;
    }
    n = i;
    if (v != 0.0) {
      if (!std::isfinite(v)) {
        flags.fallback = true;
        return v;
      }
      partials[n++] = v;
    }
  }
  double hi = 0.0, lo = 0.0;
  if (n > 0) {
    hi = partials[--n];
    while (n > 0) {
      const double v = hi, u = partials[--n];
      hi = v + u;
      lo = u - (hi - v);
      if (lo != 0.0) break;
    }
    if (n > 0 && ((lo < 0.0 && partials[n - 1] < 0.0) || (lo > 0.0 && partials[n - 1] > 0.0))) {
      const double u = lo * 2.0, v = hi + u;
      if (u == v - hi) hi = v;
    }
  }
  return hi;
}



// evaluate_pass of passes.py. ``star``: (zeta3*, zeta3dot*) or null for the uncorrected plan's.
int64_t evaluate_pass(const Problem& f, double w, const double* star, double* out,
                      double* detail, Flags& flags) {
  const double T = f.T;
  const double* k = f.quad;
  const int n = f.n, m = 2 * f.n + f.m + 1;  // m: where the rates on [0, s*] start
  double row12[4 * kMaxNodes + 4], row23[4 * kMaxNodes + 4];
  const double mu = steer_quintics(f, w, out + kKnee);
  evaluate_rows(f, out + kKnee, row12, row23);
  const double muT = mu * T;
  const double p3o = f.shapes[2];
  const double x12s = row12[m - 1], x23s = row23[m - 1];
  const double v12s = row12[m + f.m], v23s = row23[m + f.m];
  double zeta3, zeta3d;
  if (star == nullptr) {
    double acc = 0.0;
    for (int i = 0; i < f.m; ++i) {
      const double rate = theta3_rate(k, muT, row12[2 * n + i], row23[2 * n + i], row12[m + i],
                                      row23[m + i], flags);
      acc += f.star_weights[i] * rate;
    }
    zeta3 = p3o + acc;
    zeta3d = theta3_rate(k, muT, x12s, x23s, v12s, v23s, flags) / T;
  } else {
    zeta3 = star[0];
    zeta3d = star[1];
  }
  // foot pull-up, eqs. (22)-(27) with Ydot_F* = 0 and c cos(zeta3*) zeta3dot* ~ 0
  const double* pull = f.pullup;
  flags.angle(zeta3);
  const double C1 = pull[3] - pull[2] * std::sin(zeta3);
  const double B1 = pull[0] * (zeta3d - (v12s + v23s) / T);
  const double B2 = pull[1] * (zeta3d - v23s / T);
  const int64_t code =
      pullup_gains(pull, C1, B1, B2, zeta3, x12s, x23s, out + kK12, detail, flags);
  if (code < 0) return code;
  // eq. (17) along the corrected trajectories zeta12, zeta23 (eqs. 20-21)
  const double K12 = out[kK12], K23 = out[kK23];
  double acc = 0.0;
  for (int i = 0; i < n; ++i) {
    const double* c = f.corrected + 3 * i;  // f, df, w
    const double rate = theta3_rate(k, muT, row12[i] + K12 * c[0], row23[i] + K23 * c[0],
                                    row12[n + i] + K12 * c[1], row23[n + i] + K23 * c[1],
                                    flags);
    out[kIntegrand + i] = rate;
    acc += c[2] * rate;
  }
  const double theta3_real = p3o + acc;
  out[kW] = w;
  out[kMu] = mu;
  out[kResidual] = theta3_real - f.shapes[5];
  out[kTheta3Real] = theta3_real;
  out[kStar] = x12s;
  out[kStar + 1] = x23s;
  out[kStar + 2] = v12s;
  out[kStar + 3] = v23s;
  return 0;
}

// corrected_star of passes.py: (zeta3*, zeta3dot*) of a pass's corrected plan.
void corrected_star(const Problem& f, const double* out, double* star, Flags& flags) {
  const double* s = out + kStar;
  star[0] = f.shapes[2] + fsum(f.w_star, out + kIntegrand, f.n, flags);
  const double rate = theta3_rate(f.quad, out[kMu] * f.T, s[0] + out[kK12], s[1] + out[kK23],
                                  s[2], s[3], flags);
  star[1] = rate / f.T;
}


}  // namespace


// A hook for the tests: eq. (16) at one state, as analytic.theta3_rates computes it.
PK_API double pk_theta3_rate(const double* quadrature, double muT, double z12, double z23,
                             double r12, double r23) {
  Flags flags;
  return theta3_rate(quadrature, muT, z12, z23, r12, r23, flags);
}

// The theta3dot_td iteration of one plan (passes.py iterate).
//
// problem: the FlightProblem (kProblemSize numbers, see unpack), then theta3dot_td of the
// first pass and the tolerance. profile: see unpack. sizes: N, M, the pass limit, zeta3*
// from the previous pass (0/1), the secant update (0/1). out: the last pass (w, mu,
// residual, theta3_real, knee 6, hip 6, K12, K23, theta12*, theta23*, their s-rates,
// dtheta3/ds at the N nodes) in kResultSize numbers, then kDetailSize numbers for an error's
// message, kCheckSize for pk_flight_plan's check, then (w, residual, mu) per pass (``sizes[2]``
// at most). Returns the number of passes or a negative code.
PK_API int64_t pk_flight_iterate(const double* problem, const double* profile,
                                 const int64_t* sizes, double* out) {
  const int64_t n = sizes[0], m = sizes[1], limit = sizes[2];
  if (n < 1 || n > kMaxNodes || m < 1 || m > kMaxNodes || limit < 1) return PH_PLAN_BAD_SIZE;
  double* detail = out + kResultSize;
  double* history = detail + kDetailSize + kCheckSize;
  double w = problem[kProblemSize];
  const double tol = problem[kProblemSize + 1];
  const bool previous = sizes[3] != 0, secant = sizes[4] != 0;
  const Problem f = unpack(problem, profile, static_cast<int>(n), static_cast<int>(m));
  Flags flags;
  double star[2];
  bool have_star = false;
  double w_prev = 0.0, r_prev = 0.0, residual = 0.0;
  int64_t passes = 0;
  while (true) {
    const int64_t code = evaluate_pass(f, w, have_star ? star : nullptr, out, detail, flags);
    if (flags.fallback) return PH_PLAN_FALLBACK;
    if (code < 0) return code;
    residual = out[kResidual];
    if (!std::isfinite(residual)) {
      detail[0] = static_cast<double>(passes + 1);
      detail[1] = w;
      return PH_PLAN_NOT_FINITE;
    }
    history[3 * passes] = w;
    history[3 * passes + 1] = residual;
    history[3 * passes + 2] = out[kMu];
    ++passes;
    if (std::fabs(residual) < tol || passes >= limit) break;
    if (previous) {
      corrected_star(f, out, star, flags);
      if (flags.fallback) return PH_PLAN_FALLBACK;
      have_star = true;
    }
    double w_next;
    if (secant && passes > 1 && residual != r_prev) {
      w_next = w - residual * (w - w_prev) / (residual - r_prev);
    } else {
      w_next = w - residual / f.T;  // the paper's update
    }
    w_prev = w;
    r_prev = residual;
    w = w_next;
  }
  if (secant && !(std::fabs(residual) < tol)) {
    detail[0] = std::fabs(residual);
    return PH_PLAN_NOT_CONVERGED;
  }
  return passes;
}

// The size of the problem array pk_flight_iterate reads (the wrapper checks its layout).
PK_API int64_t pk_flight_problem_size() { return kProblemSize; }

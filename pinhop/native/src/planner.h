// Shared by the flight planner kernels (planner.cpp: the passes; planner_check.cpp: the
// check of the final plan and the one call per plan). See planner.cpp for the arithmetic.
#pragma once

#include <cmath>
#include <cstdint>

#include "pk.h"

namespace pk_planner {

// Error codes (pinhop/planning/flight/compiled_passes.py mirrors them).
constexpr int64_t PH_PLAN_NOT_FINITE = -1;    // detail: pass number, theta3dot_td
constexpr int64_t PH_PLAN_B1_ZERO = -2;       // foot pull-up: B1 = 0
constexpr int64_t PH_PLAN_NO_ROOT = -3;       // detail: C1
constexpr int64_t PH_PLAN_KNEE_FLIPS = -4;    // detail: count, the candidates' zeta12*
constexpr int64_t PH_PLAN_NOT_CONVERGED = -5; // detail: |residual|
constexpr int64_t PH_PLAN_FALLBACK = -9;      // let the Python passes decide
constexpr int64_t PH_PLAN_BAD_SIZE = -10;     // node counts out of range

constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kUnitSlack = 1e-12;  // pinhop/planning/pullup.py _UNIT_SLACK
constexpr int kMaxNodes = 64;
constexpr int kResultSize = 22 + kMaxNodes;  // Out below, then the N node values
constexpr int kDetailSize = 8;
constexpr int kCheckSize = 8;  // pk_flight_check's numbers, after the detail
constexpr int kMaxCheck = 256;  // check grid points
// Problem layout: T, take-off end (18), touch-down end (18), forcing 4, shapes 6, take-off
// rates 6, touch-down rates 6, pull-up 5, quadrature 6.
constexpr int kProblemSize = 1 + 18 + 18 + 4 + 6 + 6 + 6 + 5 + 6;

// One evaluated pass (PassResult of passes.py), as the out array holds it.
enum Out : int {
  kW = 0, kMu, kResidual, kTheta3Real, kKnee, kHip = kKnee + 6, kK12 = kHip + 6, kK23,
  kStar,  // theta12*, theta23*, their s-rates
  kIntegrand = kStar + 4,  // dtheta3/ds at the N nodes
};

// Where Python would raise an untyped error, the kernel defers to the Python passes.
struct Flags {
  bool fallback = false;  // Python would raise an untyped error (domain, division by zero)
  void angle(double x) { fallback |= std::isinf(x); }  // math.cos(inf) raises ValueError
  void divisor(double x) { fallback |= x == 0.0; }
};

// Eq. (16) at one state (analytic.theta3_rates): dtheta3/ds given mu_G T and s-rates.
inline double theta3_rate(const double* k, double muT, double z12, double z23, double r12,
                          double r23, Flags& flags) {
  flags.angle(z12);
  flags.angle(z23);
  flags.angle(z12 + z23);
  const double pp = k[1] * std::cos(z12);
  const double rr = k[2] * std::cos(z12 + z23);
  const double ss = pp + k[3] * std::cos(z23) + rr;
  const double den = k[5] + ss + ss;
  flags.divisor(den);
  return (muT + (k[4] + ss + pp) * r23 + (k[0] + pp + rr) * r12) / den;
}

}  // namespace pk_planner

// pk_flight_iterate (planner.cpp), which pk_flight_plan (planner_check.cpp) calls.
PK_API int64_t pk_flight_iterate(const double* problem, const double* profile,
                                 const int64_t* sizes, double* out);

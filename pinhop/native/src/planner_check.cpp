// The final flight plan on its check grid (planner.py check_numbers), and pk_flight_plan:
// the passes and the check in one call. Same arithmetic rules as planner.cpp.
#include "planner.h"

namespace {

using namespace pk_planner;

// The check grid of the final plan (planner.py _check_plan), per clearance fraction s*.
struct CheckGrid {
  int points;
  const double* powers;       // points x 6: s^k
  const double* f;            // points: the pull-up profile
  const double* integration;  // points x N: dtheta3/ds at the nodes -> theta3(s) - theta3^to
  const double* s;            // points
};

// refine_extremum of grids.py: (time, value) of the extremum near grid index i.
void refine_extremum(const CheckGrid& g, double T, const double* y, int i, double* out,
                     Flags& flags) {
  const double* s = g.s;
  if (i == 0 || i == g.points - 1) {
    out[0] = s[i] * T;
    out[1] = y[i];
    return;
  }
  const double h1 = (s[i] - s[i - 1]) * T, h2 = (s[i + 1] - s[i]) * T;
  flags.divisor(h1);
  flags.divisor(h2);
  const double d1 = (y[i] - y[i - 1]) / h1;
  const double d2 = (y[i + 1] - y[i]) / h2;
  const double curv = (d2 - d1) / (h1 + h2);
  if (curv == 0.0) {
    out[0] = s[i] * T;
    out[1] = y[i];
    return;
  }
  const double slope = d1 + curv * h1;
  const double x = -slope / (2.0 * curv);
  const double low = x < h2 ? x : h2;       // Python's min(h2, x)
  const double tau = low > -h1 ? low : -h1;  // and max(-h1, that)
  out[0] = s[i] * T + tau;
  out[1] = y[i] + slope * tau + curv * tau * tau;
}

// numpy's argmin / argmax: the first NaN, else the first extremum.
template <bool kMax>
int arg_extremum(const double* y, int count) {
  int best = 0;
  for (int i = 0; i < count; ++i) {
    if (std::isnan(y[i])) return i;
    if (kMax ? y[i] > y[best] : y[i] < y[best]) best = i;
  }
  return best;
}

}  // namespace

// The final plan on the check grid (planner.py _check_plan), from a pass's out array (see
// pk_flight_iterate). grid: points, then s^0..s^5 (points x 6), f, the integration matrix
// (points x N), s. cog: theta3^to, Y_G^to, T Ydot_G^to, g T^2 / 2, the levers a, b, c, T.
// check: foot-minimum time and height, foot-apex time and height, min and max of zeta12,
// of zeta23. Returns 0, or PH_PLAN_FALLBACK where Python would raise an untyped error.
PK_API int64_t pk_flight_check(const double* pass, int64_t n, const double* grid,
                               const double* cog, double* check) {
  const int points = static_cast<int>(grid[0]);
  if (n < 1 || n > kMaxNodes || points < 3 || points > kMaxCheck) return PH_PLAN_BAD_SIZE;
  const CheckGrid g{points, grid + 1, grid + 1 + 6 * points, grid + 1 + 7 * points,
                    grid + 1 + (7 + n) * points};
  const double* q12 = pass + kKnee;
  const double* q23 = pass + kHip;
  const double K12 = pass[kK12], K23 = pass[kK23];
  const double* rate = pass + kIntegrand;
  Flags flags;
  double foot[kMaxCheck], z12[kMaxCheck], z23[kMaxCheck];
  for (int i = 0; i < points; ++i) {
    const double* pw = g.powers + 6 * i;
    double a12 = 0.0, a23 = 0.0;
    for (int k = 0; k < 6; ++k) {
      a12 += pw[k] * q12[k];
      a23 += pw[k] * q23[k];
    }
    z12[i] = a12 + K12 * g.f[i];
    z23[i] = a23 + K23 * g.f[i];
    double th3 = 0.0;
    for (int j = 0; j < n; ++j) th3 += g.integration[n * i + j] * rate[j];
    th3 += cog[0];
    const double th2 = th3 - z23[i], th1 = th2 - z12[i];
    const double si = g.s[i];
    const double yg = cog[1] + si * cog[2] - si * si * cog[3];
    flags.angle(th1);
    flags.angle(th2);
    flags.angle(th3);
    foot[i] = yg - (cog[4] * std::sin(th1) + cog[5] * std::sin(th2) + cog[6] * std::sin(th3));
  }
  const double T = cog[7];
  refine_extremum(g, T, foot, arg_extremum<false>(foot, points), check, flags);
  refine_extremum(g, T, foot, arg_extremum<true>(foot, points), check + 2, flags);
  check[4] = z12[arg_extremum<false>(z12, points)];
  check[5] = z12[arg_extremum<true>(z12, points)];
  check[6] = z23[arg_extremum<false>(z23, points)];
  check[7] = z23[arg_extremum<true>(z23, points)];
  return flags.fallback ? PH_PLAN_FALLBACK : 0;
}

// pk_flight_iterate, then on success pk_flight_check of its last pass (one call per plan):
// ``problem`` holds check's ``cog`` after theta3dot_td and the tolerance, and the check's
// numbers go after the detail in ``out``.
PK_API int64_t pk_flight_plan(const double* problem, const double* profile,
                              const int64_t* sizes, const double* grid, double* out) {
  const int64_t passes = pk_flight_iterate(problem, profile, sizes, out);
  if (passes < 0) return passes;
  double* check = out + kResultSize + kDetailSize;
  const int64_t code = pk_flight_check(out, sizes[0], grid, problem + kProblemSize + 2, check);
  return code < 0 ? code : passes;
}

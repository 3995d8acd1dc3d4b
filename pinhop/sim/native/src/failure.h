// The failure criteria: a code, its numbers in failure_value (diverged, low COG with the
// cheap COG as a guard, tilt, penetration, rolled or tipped foot, slip).
// A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

// True when the COG is surely more than `min` above the terrain under it: the cheap COG
// (within 1e-9 m of Pinocchio's, its measured error being < 1e-12 m) at least 1 mm more
// than `min` above a piece of the terrain that holds every abscissa within 1e-9 m of it.
// False: Pinocchio's COG decides (near the threshold, over an edge, a callback terrain).
inline bool PhRun::cog_surely_above(double min) const {
  const PlanarCog& cog = pm->cog;
  const Terrain& ground = terrain();
  if (!(cog.error < 1e-12) || ground.fn_height != nullptr) return false;
  double x, y;
  cog.at(q.data(), x, y);
  const double near = 1e-9;
  if (ground.piece(x - near) != ground.piece(x + near)) return false;
  double highest = std::max(ground.height(x - near), ground.height(x + near));
  return y - near - highest > min + 1e-3;
}

inline int PhRun::check(const double* torque) {
  double q0 = q[0], q1 = q[1], c1 = q[2], s1 = q[3], q4 = q[4], q5 = q[5];
  double speed = 0.0;
  for (int i = 0; i < 5; ++i) speed = std::max(speed, std::fabs(v[i]));
  failure_value[0] = failure_value[1] = failure_value[2] = 0.0;
  if (!(std::isfinite(q0 + q1 + c1 + s1 + q4 + q5) && speed < cfg.diverged)) {
    failure_value[0] = speed;
    return FAILURE_DIVERGED;
  }
  if (!std::isnan(cfg.min_cog) && !cog_surely_above(cfg.min_cog)) {
    const auto& com = pinocchio::centerOfMass(work, data, q);
    double height = com[1] - terrain().height(com[0]);
    if (height < cfg.min_cog) { failure_value[0] = height; return FAILURE_LOW_COG; }
  }
  if (!std::isnan(cfg.max_tilt)) {
    double theta3 = std::atan2(s1, c1) + q4 + q5;
    double tilt = std::fabs(wrap_angle(theta3 - 0.5 * kPi));
    if (tilt > cfg.max_tilt) { failure_value[0] = tilt; return FAILURE_TILT; }
  }
  if (!has_contact) return FAILURE_NONE;
  double depth = contact.penetration, normal = contact.normal;
  if (!std::isnan(cfg.max_pen) && depth > cfg.max_pen) {
    failure_value[0] = depth;
    return FAILURE_PENETRATION;
  }
  if (mode == PIVOT) {
    double turned = pivot_rotation(foot);
    if (!std::isnan(cfg.max_tip) && std::fabs(turned) > cfg.max_tip) {
      failure_value[0] = turned; failure_value[1] = pivot[0]; failure_value[2] = pivot[1];
      return FAILURE_ROLLED;
    }
  } else if (!std::isnan(cfg.zmp_tol)) {
    double tau_a = torque[2], toe = cfg.toe, heel = cfg.heel, tol = cfg.zmp_tol;
    if (tau_a > (toe + tol) * normal + 1e-9 || tau_a < -(heel + tol) * normal - 1e-9) {
      failure_value[0] = tau_a; failure_value[1] = normal;
      return FAILURE_TIPPED;
    }
  }
  if (!std::isnan(cfg.max_slip) && slip > cfg.max_slip) {
    failure_value[0] = slip;
    return FAILURE_SLIPPED;
  }
  return FAILURE_NONE;
}

}  // namespace

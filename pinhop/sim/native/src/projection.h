// The flight projection: the ballistic invariants of a flight (the COG's parabola and the
// angular momentum about the COG, a push's share over a pushed step) and the projection
// of a step's end onto them. A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

inline void PhRun::inv_start(double t0, const Vec& q0, const Vec& v0) {
  const auto& ag = pinocchio::ccrba(work, data_inv, q0, v0);
  inv_t0 = t0;
  inv_com0[0] = data_inv.com[0][0]; inv_com0[1] = data_inv.com[0][1];
  Eigen::Matrix<double, 6, 1> momentum = ag * v0;
  inv_vcom0[0] = momentum[0] / cfg.mass;
  inv_vcom0[1] = momentum[1] / cfg.mass;
  inv_mu = momentum[5];
  inv_acc[0] = inv_acc[1] = inv_mudot = 0.0;
}

// A pushed flight step's start: the invariants restarted at the state with the push's
// share over the step (the COG's acceleration F / m, the rate (p - c) x F of mu_G).
inline void PhRun::inv_push_start() {
  inv_start(t, q, v);
  double m = cfg.mass;
  inv_acc[0] = push_force[0] / m; inv_acc[1] = push_force[1] / m;
  double cx = data_inv.com[0][0], cy = data_inv.com[0][1];
  inv_mudot = (push_world[0] - cx) * push_force[1] - (push_world[1] - cy) * push_force[0];
}

inline void PhRun::inv_project(double at, Vec& qp, Vec& vp) {
  double tau = at - inv_t0;
  const auto& ag = pinocchio::ccrba(work, data_inv, qp, vp);
  double px = data_inv.hg.linear()[0], py = data_inv.hg.linear()[1];
  double mu = data_inv.hg.angular()[2];
  double m = cfg.mass, gx = cfg.gravity[0] + inv_acc[0], gy = cfg.gravity[1] + inv_acc[1];
  double vx0 = inv_vcom0[0], vy0 = inv_vcom0[1];
  double r0 = m * (vx0 + gx * tau) - px;
  double r1 = m * (vy0 + gy * tau) - py;
  double r2 = inv_mu + inv_mudot * tau - mu;
  double a = ag(0, 0), b = ag(0, 1), c = ag(0, 2);
  double d = ag(1, 0), e = ag(1, 1), f = ag(1, 2);
  double g = ag(5, 0), h = ag(5, 1), i = ag(5, 2);
  double co0 = e * i - f * h, co1 = f * g - d * i, co2 = d * h - e * g;
  double det = a * co0 + b * co1 + c * co2;
  double x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det;
  double x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det;
  double x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det;
  double com_x = data_inv.com[0][0], com_y = data_inv.com[0][1];
  vp[0] += x0; vp[1] += x1; vp[2] += x2;
  qp[0] += inv_com0[0] + (vx0 + 0.5 * gx * tau) * tau - com_x;
  qp[1] += inv_com0[1] + (vy0 + 0.5 * gy * tau) * tau - com_y;
}

}  // namespace

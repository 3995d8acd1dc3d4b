// The pivoting foot (PIVOT mode): the switch from FLAT when the ankle torque leaves the
// support's window, the strut's force and its linearisation, the pivot dragged along the
// surface when its force leaves the friction cone, the mode's events, its state in and out.
// Oracle: tests/sim/oracle/pivot.py. A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

inline Contact PhRun::pivot_force(double x, double y, double ux, double uy) const {
  Contact c;
  double rx = x - pivot[0], ry = y - pivot[1];
  double L = std::hypot(rx, ry);
  double ex = rx / L, ey = ry / L, px = -ey, py = ex;
  double trial = cfg.k * (pivot_length - L) - cfg.c * (ex * ux + ey * uy);
  double f_a = trial > 0.0 ? trial : 0.0, f_p = -pivot_tau / L;
  c.fx = f_a * ex + f_p * px;
  c.fy = f_a * ey + f_p * py;
  double nx = pivot_normal[0], ny = pivot_normal[1];
  c.frame = Frame{nx, ny, ny, -nx};
  c.normal = c.fx * nx + c.fy * ny;
  c.tangential = c.fx * ny - c.fy * nx;
  c.penetration = pivot_length - L;
  c.normal_trial = trial;
  c.tangential_trial = c.tangential;
  c.pivot = true; c.pushing = trial > 0.0;
  c.ex = ex; c.ey = ey; c.length = L; c.u_cross = px * ux + py * uy; c.tau = pivot_tau;
  return c;
}

// -dF/dp = k e e^T - (tau/L^2 - c u.e_perp/L) e e_perp^T - (f_a/L) e_perp e_perp^T
//          - (tau/L^2) e_perp e^T, -dF/du = c e e^T (the axial terms only while pushing)
inline Linearization PhRun::pivot_linearize(const Contact& ct) const {
  Linearization L;
  double e[2] = {ct.ex, ct.ey}, p[2] = {-ct.ey, ct.ex};
  double len = ct.length, w = ct.tau / (len * len);
  double k = ct.pushing ? cfg.k : 0.0, c = ct.pushing ? cfg.c : 0.0;
  double f_a = ct.pushing ? ct.normal_trial : 0.0;
  double a = w - c * ct.u_cross / len, b = f_a / len;
  L.f[0] = ct.fx; L.f[1] = ct.fy;
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      L.k[i][j] = k * e[i] * e[j] - a * e[i] * p[j] - b * p[i] * p[j] - w * p[i] * e[j];
      L.c[i][j] = c * e[i] * e[j];
    }
  }
  return L;
}

// FLAT -> PIVOT when the ankle torque leaves the support's window
// [-N behind, N ahead]: about the support's front end (the foot turning clockwise) or
// its rear end (counter-clockwise)
inline void PhRun::maybe_pivot(double tau) {
  if (mode != LOADED || !has_contact) return;
  double n = contact.normal;
  Support sp = support(foot[0], foot[1]);
  double turn = 0.0, arm = 0.0;
  if (tau > sp.ahead * n + 1e-9) { turn = -1.0; arm = sp.ahead; }
  else if (tau < -sp.behind * n - 1e-9) { turn = 1.0; arm = -sp.behind; }
  if (turn == 0.0) return;
  Frame f = frame_of(sp.slope);
  pivot[0] = foot[0] + arm * f.tx;
  pivot[1] = sp.h + arm * f.ty;
  pivot_normal[0] = f.nx; pivot_normal[1] = f.ny;
  pivot_length = std::hypot(foot[0] - pivot[0], foot[1] - pivot[1]);
  pivot_angle = std::atan2(foot[1] - pivot[1], foot[0] - pivot[0]);
  pivot_turn = turn; pivot_tau = tau;
  mode = PIVOT;
  contact = pivot_force(foot[0], foot[1], vel[0], vel[1]);
}

// After a pivoting step: P held by friction, or dragged along the surface when the force
// at P leaves the cone |F.t| <= mu F.n: to where the strut's axial force puts it back on
// the cone's edge, f_a* = f_p (s mu e_perp.n - e_perp.t) / (e.t - s mu e.n) (s: the side),
// the strut k (L0 - L') = k (L0 - L) - (f_a - f_a*). Returns true when P moved (the
// distance added to the stance's slip).
inline bool PhRun::pivot_drag(const double* p, const double* u) {
  Contact c = pivot_force(p[0], p[1], u[0], u[1]);
  double mu = cfg.mu, nx = pivot_normal[0], ny = pivot_normal[1], tx = ny, ty = -nx;
  if (!(c.normal > 0.0) || std::fabs(c.tangential) <= mu * c.normal || !c.pushing)
    return false;
  double side = c.tangential > 0.0 ? 1.0 : -1.0;
  double qx = -c.ey, qy = c.ex, f_p = -c.tau / c.length;
  double et = c.ex * tx + c.ey * ty, en = c.ex * nx + c.ey * ny;
  double den = et - side * mu * en;
  if (std::fabs(den) < 1e-12 || std::fabs(et) < 1e-12) return false;
  double target = f_p * (side * mu * (qx * nx + qy * ny) - (qx * tx + qy * ty)) / den;
  double shed = c.normal_trial - std::max(target, 0.0);
  if (!(shed > 0.0)) return false;
  // |A - P - d t| = L + shed / k, the root nearer to P
  double rt = c.length * et, grown = c.length + shed / cfg.k;
  double d = rt - std::copysign(std::sqrt(rt * rt + grown * grown - c.length * c.length), rt);
  pivot[0] += d * tx; pivot[1] += d * ty;
  slip += std::fabs(d);
  return true;
}

// the foot's rotation about P since the switch [rad]
inline double PhRun::pivot_rotation(const double* p) const {
  return wrap_angle(std::atan2(p[1] - pivot[1], p[0] - pivot[0]) - pivot_angle);
}

// PIVOT's events: back flat (turned back past the switch), lift-off (the strut longer
// than at rest by the lift-off clearance, the ankle above the surface at P: a foot hanging
// over an edge stays on it, turning, until it has tipped)
inline double PhRun::pivot_event(int kind, const double* p) const {
  if (kind == EVENT_FLAT) return -pivot_turn * pivot_rotation(p);
  double rx = p[0] - pivot[0], ry = p[1] - pivot[1];
  double above = rx * pivot_normal[0] + ry * pivot_normal[1];
  return std::min(std::hypot(rx, ry) - pivot_length - cfg.lift_off, above);
}

inline void PhRun::pivot_in(const PhState* st) {
  pivot[0] = st->pivot[0]; pivot[1] = st->pivot[1];
  pivot_normal[0] = st->pivot_normal[0]; pivot_normal[1] = st->pivot_normal[1];
  pivot_length = st->pivot_length; pivot_angle = st->pivot_angle;
  pivot_turn = st->pivot_turn; pivot_tau = st->pivot_tau;
}

inline void PhRun::pivot_out(PhState* st) const {
  st->pivot[0] = pivot[0]; st->pivot[1] = pivot[1];
  st->pivot_normal[0] = pivot_normal[0]; st->pivot_normal[1] = pivot_normal[1];
  st->pivot_length = pivot_length; st->pivot_angle = pivot_angle;
  st->pivot_turn = pivot_turn; st->pivot_tau = pivot_tau;
}

// at a step's start: enter PIVOT, or take the step's ankle torque in it
inline void PhRun::pivot_hook(double tau) {
  if (mode == PIVOT) {
    pivot_tau = tau;
    contact = pivot_force(foot[0], foot[1], vel[0], vel[1]);
  } else {
    maybe_pivot(tau);
  }
}

}  // namespace

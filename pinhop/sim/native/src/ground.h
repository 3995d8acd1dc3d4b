// The compliant ground under a flat foot: the sole's support over the terrain (the carrying
// surface's line and the supported sole behind and ahead of the ankle), the contact frame,
// the penetration, the Kelvin-Voigt normal force with the stick spring capped by Coulomb
// friction, its linearisation for the implicit step, and the dragged stick point.
// Oracle: tests/sim/oracle/ground.py. A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

// The ground under the sole with the ankle at (x, y): the carrying surface's line and the
// supported sole (the surfaces within reach() of the ankle carry it, the highest of them).
inline Support PhRun::support(double x, double y) const {
  const Terrain& T = terrain();
  Support s;
  s.behind = cfg.heel; s.ahead = cfg.toe;
  if (T.fn_height != nullptr) { s.h = T.fn_height(x); s.slope = T.fn_slope(x); return s; }
  double xh = x - cfg.heel, xt = x + cfg.toe;
  size_t ia = T.piece(x), i0 = T.piece(xh);
  size_t i1 = static_cast<size_t>(std::lower_bound(T.edges.begin(), T.edges.end(), xt) -
                                  T.edges.begin());
  bool one = true;
  for (size_t i = i0 + 1; i <= i1 && one; ++i) one = T.joined(i);
  if (one) { s.h = T.line(ia, x); s.slope = T.slope[ia]; return s; }  // one surface
  chains.clear();
  for (size_t i = i0; i <= i1; ++i) {
    double lo = std::max(xh, T.x0(i)), hi = std::min(xt, T.x1(i));
    double top = std::max(T.line(i, lo), T.line(i, hi));
    if (i == i0 || !T.joined(i)) chains.push_back(Chain{lo, hi, top, i, i});
    Chain& c = chains.back();
    c.hi = hi; c.top = std::max(c.top, top); c.last = i;
  }
  // the highest surfaces within reach carry the sole (the ankle's own always counts); the
  // carrying line is the one under the ankle, or the nearest piece of a carrying surface
  double best = -kInf, ceiling = y + reach();
  for (const Chain& c : chains)
    if ((ia >= c.first && ia <= c.last) || c.top <= ceiling) best = std::max(best, c.top);
  double lo = kInf, hi = -kInf, gap = kInf;
  size_t carrier = ia;
  bool under = false;
  for (const Chain& c : chains) {
    bool own = ia >= c.first && ia <= c.last;
    if (c.top < best - 1e-9 || (!own && c.top > ceiling)) continue;
    lo = std::min(lo, c.lo); hi = std::max(hi, c.hi);
    if (own) { carrier = ia; under = true; continue; }
    double d = c.hi <= x ? x - c.hi : c.lo - x;
    if (!under && d < gap) { gap = d; carrier = c.hi <= x ? c.last : c.first; }
  }
  s.h = T.line(carrier, x); s.slope = T.slope[carrier];
  double tx = 1.0 / std::hypot(1.0, s.slope);  // the sole's length per unit of x
  if (lo > xh) s.behind = (x - lo) / tx;
  if (hi < xt) s.ahead = (hi - x) / tx;
  return s;
}

inline Frame PhRun::frame_of(double slope) {
  if (slope == 0.0) return Frame{0.0, 1.0, 1.0, 0.0};
  double norm = std::hypot(1.0, slope);
  double nx = -slope / norm, ny = 1.0 / norm;
  return Frame{nx, ny, ny, -nx};
}

inline Frame PhRun::frame_at(double x, double y) const { return frame_of(support(x, y).slope); }

inline double PhRun::penetration(double x, double y) const {
  Support sp = support(x, y);
  return (sp.h - y) * frame_of(sp.slope).ny;
}

inline double PhRun::psi(double x, double y, double ux, double uy) const {
  Support sp = support(x, y);
  Frame f = frame_of(sp.slope);
  double d = (sp.h - y) * f.ny;
  double d_dot = -(f.nx * ux + f.ny * uy);
  return cfg.k * d + std::min(cfg.c * d_dot, 0.0);
}

inline Contact PhRun::force(double x, double y, double ux, double uy, double ax, double ay) const {
  if (mode == PIVOT) return pivot_force(x, y, ux, uy);
  Contact c;
  Support sp = support(x, y);
  Frame f = frame_of(sp.slope);
  c.frame = f;
  double d = (sp.h - y) * f.ny;
  double trial = cfg.k * d - cfg.c * (f.nx * ux + f.ny * uy);
  double f_n = (d > 0.0 && trial > 0.0) ? trial : 0.0;
  double s = f.tx * (x - ax) + f.ty * (y - ay);
  double f_t_trial = -cfg.kt * s - cfg.ct * (f.tx * ux + f.ty * uy);
  double cap = cfg.mu * f_n;
  bool sliding = std::fabs(f_t_trial) > cap;
  double f_t = sliding ? std::copysign(cap, f_t_trial) : f_t_trial;
  c.fx = f_n * f.nx + f_t * f.tx;
  c.fy = f_n * f.ny + f_t * f.ty;
  c.normal = f_n;
  c.tangential = f_t;
  c.penetration = d;
  c.normal_trial = trial;
  c.tangential_trial = f_t_trial;
  c.sliding = sliding;
  return c;
}

inline Linearization PhRun::linearize(const Contact& ct, double slide_sign) const {
  if (ct.pivot) return pivot_linearize(ct);
  Linearization L;
  const Frame& f = ct.frame;
  double f_n = ct.normal_trial;
  if (slide_sign == 0.0) {
    double f_t = ct.tangential_trial;
    L.f[0] = f_n * f.nx + f_t * f.tx;
    L.f[1] = f_n * f.ny + f_t * f.ty;
    double k = cfg.k, kt = cfg.kt, c = cfg.c, c_t = cfg.ct;
    double kxy = (k - kt) * f.nx * f.ny, cxy = (c - c_t) * f.nx * f.ny;
    L.k[0][0] = k * f.nx * f.nx + kt * f.tx * f.tx; L.k[0][1] = kxy;
    L.k[1][0] = kxy; L.k[1][1] = k * f.ny * f.ny + kt * f.ty * f.ty;
    L.c[0][0] = c * f.nx * f.nx + c_t * f.tx * f.tx; L.c[0][1] = cxy;
    L.c[1][0] = cxy; L.c[1][1] = c * f.ny * f.ny + c_t * f.ty * f.ty;
    return L;
  }
  double ax = f.nx + slide_sign * cfg.mu * f.tx, ay = f.ny + slide_sign * cfg.mu * f.ty;
  L.f[0] = f_n * ax; L.f[1] = f_n * ay;
  double k = cfg.k, c = cfg.c;
  L.k[0][0] = k * (ax * f.nx); L.k[0][1] = k * (ax * f.ny);
  L.k[1][0] = k * (ay * f.nx); L.k[1][1] = k * (ay * f.ny);
  L.c[0][0] = c * (ax * f.nx); L.c[0][1] = c * (ax * f.ny);
  L.c[1][0] = c * (ay * f.nx); L.c[1][1] = c * (ay * f.ny);
  return L;
}

inline void PhRun::dragged_anchor(double x, double y, double& ax, double& ay, double normal) const {
  Frame f = frame_at(x, y);
  double s = f.tx * (x - ax) + f.ty * (y - ay);
  double s_cap = cfg.mu * std::max(normal, 0.0) / cfg.kt;
  if (std::fabs(s) <= s_cap) return;
  double shift = s - std::copysign(s_cap, s);
  ax = ax + shift * f.tx;
  ay = ay + shift * f.ty;
}

}  // namespace

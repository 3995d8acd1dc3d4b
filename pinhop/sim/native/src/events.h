// The contact events: their event functions per mode, the events pending at a step's end,
// their location inside the step (Illinois) and the mode change at one.
// A part of api.cpp's one translation unit (see there).
#pragma once

#include "ground.h"
#include "integrator.h"
#include "pivot.h"
#include "projection.h"
#include "run.h"

namespace {

inline double PhRun::event_value(int kind, const double* p, const double* u) const {
  if (mode == PIVOT) return pivot_event(kind, p);
  if (kind == EVENT_TOUCHDOWN) return penetration(p[0], p[1]);
  if (kind == EVENT_TAKEOFF) return -penetration(p[0], p[1]) - cfg.lift_off;
  if (kind == EVENT_RELOAD) return psi(p[0], p[1], u[0], u[1]);
  return -psi(p[0], p[1], u[0], u[1]);  // unload
}

inline int PhRun::pending_events(const double* p, const double* u, bool clip_events, int* out) const {
  int kinds[2], nk = 0, n = 0;
  if (mode == FLIGHT) { kinds[nk++] = EVENT_TOUCHDOWN; }
  else if (mode == LOADED) { kinds[nk++] = EVENT_UNLOAD; }
  else if (mode == PIVOT) { kinds[nk++] = EVENT_TAKEOFF; kinds[nk++] = EVENT_FLAT; }
  else { kinds[nk++] = EVENT_TAKEOFF; kinds[nk++] = EVENT_RELOAD; }
  for (int j = 0; j < nk; ++j) {
    int kind = kinds[j];
    bool phase = kind == EVENT_TOUCHDOWN || kind == EVENT_TAKEOFF;
    if ((clip_events || phase) && event_value(kind, p, u) > 0.0) out[n++] = kind;
  }
  return n;
}

inline void PhRun::adv(double s, double t0, bool project, Vec& qs, Vec& vs) {
  advance(s, qs, vs);
  if (project) inv_project(t0 + s, qs, vs);
}

// Illinois on the step length; false with error set when there is no sign change
inline bool PhRun::locate(int kind, double upper, double f_lo, double f_hi, double t0,
                          bool project, double& root) {
  double lo = 0.0, hi = upper, tol = cfg.event_tol;
  if (!(std::isfinite(f_lo) && std::isfinite(f_hi)) || f_lo > 0.0 || f_hi <= 0.0) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "event location: no sign change over the step (f(0) = %.3g, f(%.3g s) = %.3g)",
                  f_lo, upper, f_hi);
    error = buf;
    return false;
  }
  int last = 0;
  for (int it = 0; it < 60; ++it) {
    if (hi - lo <= tol) break;
    double mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
    if (!(lo < mid && mid < hi)) mid = 0.5 * (lo + hi);
    adv(mid, t0, project, sq, sv);
    double p[2], u[2];
    foot_state(sq, sv, p, u);
    double f_mid = event_value(kind, p, u);
    if (f_mid > 0.0) {
      hi = mid; f_hi = f_mid;
      if (last == 1) f_lo *= 0.5;
      last = 1;
    } else {
      lo = mid; f_lo = f_mid;
      if (last == -1) f_hi *= 0.5;
      last = -1;
    }
  }
  root = hi;
  return true;
}

inline void PhRun::change_mode(int ev) {
  if (ev == EVENT_UNLOAD) { mode = UNLOADED; return; }
  if (ev == EVENT_FLAT) { mode = LOADED; anchor[0] = foot[0]; anchor[1] = foot[1]; return; }
  if (ev == EVENT_TAKEOFF) {
    mode = FLIGHT; has_contact = false; last_zmp = NAN;
    event_kind = EVENT_TAKEOFF; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
    if (cfg.projection) inv_start(t, q, v);
    return;
  }
  anchor[0] = foot[0]; anchor[1] = foot[1];  // the stick point: where the foot meets it
  if (ev == EVENT_RELOAD) { mode = LOADED; return; }
  // the ground before (in flight) and after the touch-down (stance: the sole's reach)
  double before = support(step_start_x, foot[1]).h;
  mode = LOADED;
  double depth = penetration(foot[0], foot[1]);
  double jump = std::fabs(support(foot[0], foot[1]).h - before);
  if (!explicit_euler() && depth > cfg.riser_depth && jump > 0.0) {
    failure = FAILURE_RISER; failure_value[0] = foot[0]; failure_value[1] = depth;
  }
  slip = 0.0;
  event_kind = EVENT_TOUCHDOWN; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
}

}  // namespace

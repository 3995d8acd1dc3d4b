// The run's state in and out of PhState, and a run's initial mode.
// A part of api.cpp's one translation unit (see there).
#pragma once

#include "ground.h"
#include "pivot.h"
#include "projection.h"
#include "run.h"

namespace {

inline void PhRun::foot_state(const Vec& qs, const Vec& vs, double* p, double* u) {
  double c = qs[2], s = qs[3];
  p[0] = qs[0]; p[1] = qs[1];
  u[0] = c * vs[0] - s * vs[1];
  u[1] = s * vs[0] + c * vs[1];
}

inline void PhRun::load_state(const PhState* st) {
  t = st->t;
  for (int i = 0; i < 6; ++i) q[i] = st->q[i];
  for (int i = 0; i < 5; ++i) v[i] = st->v[i];
  mode = st->mode;
  anchor[0] = st->anchor[0]; anchor[1] = st->anchor[1];
  slip = st->slip; step_start_x = st->step_start_x; last_zmp = st->last_zmp;
  inv_t0 = st->inv_t0;
  inv_com0[0] = st->inv_com0[0]; inv_com0[1] = st->inv_com0[1];
  inv_vcom0[0] = st->inv_vcom0[0]; inv_vcom0[1] = st->inv_vcom0[1];
  inv_mu = st->inv_mu;
  command_time = st->command_time; due_at = st->due_at;
  steps = st->steps;
  fresh = st->fresh != 0; recorded = st->recorded != 0;
  push_joint = st->push_joint;
  push_point[0] = st->push_point[0]; push_point[1] = st->push_point[1];
  push_force[0] = st->push_force[0]; push_force[1] = st->push_force[1];
  pivot_in(st);
  foot_state(q, v, foot, vel);
  has_contact = mode != FLIGHT;
  if (has_contact) contact = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
  event_kind = EVENT_NONE; failure = FAILURE_NONE;
}

inline void PhRun::store_state(PhState* st) const {
  st->t = t;
  for (int i = 0; i < 6; ++i) st->q[i] = q[i];
  for (int i = 0; i < 5; ++i) st->v[i] = v[i];
  st->mode = mode;
  st->anchor[0] = anchor[0]; st->anchor[1] = anchor[1];
  st->slip = slip; st->step_start_x = step_start_x; st->last_zmp = last_zmp;
  st->inv_t0 = inv_t0;
  st->inv_com0[0] = inv_com0[0]; st->inv_com0[1] = inv_com0[1];
  st->inv_vcom0[0] = inv_vcom0[0]; st->inv_vcom0[1] = inv_vcom0[1];
  st->inv_mu = inv_mu;
  st->command_time = command_time; st->due_at = due_at;
  st->force[0] = has_contact ? contact.fx : 0.0;
  st->force[1] = has_contact ? contact.fy : 0.0;
  pivot_out(st);
  st->steps = steps;
  st->event_kind = event_kind; st->event_t = event_t;
  st->event_foot[0] = event_foot[0]; st->event_foot[1] = event_foot[1];
  st->failure = failure;
  for (int i = 0; i < 3; ++i) st->failure_value[i] = failure_value[i];
  st->fresh = fresh ? 1 : 0; st->recorded = recorded ? 1 : 0;
}

// The initial mode from the state (the stick point at the foot).
inline void PhRun::start(PhState* st) {
  t = st->t;
  for (int i = 0; i < 6; ++i) q[i] = st->q[i];
  for (int i = 0; i < 5; ++i) v[i] = st->v[i];
  step_start_x = q[0];
  anchor[0] = q[0]; anchor[1] = q[1];
  slip = 0.0; last_zmp = NAN; steps = 0; command_time = t; due_at = t;
  foot_state(q, v, foot, vel);
  mode = LOADED;  // a foot that starts in the ground stands (the sole's stance reach)
  Contact c = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
  double depth = c.penetration, trial = c.normal_trial;
  if (depth < 0.0 || (depth == 0.0 && trial < 0.0)) mode = FLIGHT;
  else mode = trial >= 0.0 ? LOADED : UNLOADED;
  has_contact = mode != FLIGHT;
  contact = c;
  inv_t0 = 0; inv_com0[0] = inv_com0[1] = inv_vcom0[0] = inv_vcom0[1] = inv_mu = 0;
  if (mode == FLIGHT && cfg.projection) inv_start(t, q, v);
  event_kind = EVENT_NONE; failure = FAILURE_NONE;
  fresh = true; recorded = false;
  store_state(st);
  st->log_size = 0;
}

}  // namespace

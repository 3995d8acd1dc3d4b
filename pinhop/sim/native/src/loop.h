// The loop: steps until something discrete needs Python (a touch-down or take-off, a
// schedule's expiry, a held command's control instant, a failure, the end, a full log
// chunk), a log row per step. A part of api.cpp's one translation unit (see there).
#pragma once

#include "actuator.h"
#include "commands.h"
#include "failure.h"
#include "run.h"
#include "state.h"
#include "step.h"

namespace {

// The command at a step's start: a fresh source's first, or at a control instant a
// schedule's at the state (a held command goes back to Python: false).
inline bool PhRun::control_instant(bool schedule, bool periodic, double period, double tol) {
  if (fresh) {
    cmd = command_now();
    command_time = t;
    due_at = periodic ? t + period : t;
    fresh = false;
  } else if (!periodic || t >= due_at - tol) {
    // a control instant: a held command goes back to Python, a schedule is
    // evaluated here
    if (!schedule) return false;
    cmd = command_at();
    command_time = t;
    due_at = periodic ? t + period : t;
  }
  return true;
}

// Log row `row`: the state at a step's start with the law's torques, the ground force and
// the ZMP (the last one kept in last_zmp).
inline void PhRun::record(const PhLog* log, int64_t row, const Law& law) {
  double* log_t = static_cast<double*>(log->t);
  double* log_q = static_cast<double*>(log->q);
  double* log_v = static_cast<double*>(log->v);
  double* log_tau = static_cast<double*>(log->tau);
  int8_t* log_phase = static_cast<int8_t*>(log->phase);
  double* log_foot = static_cast<double*>(log->foot);
  double* log_grf = static_cast<double*>(log->grf);
  double* log_zmp = static_cast<double*>(log->zmp);
  uint8_t* log_zmp_valid = static_cast<uint8_t*>(log->zmp_valid);
  uint8_t* log_saturated = static_cast<uint8_t*>(log->saturated);
  double fx = has_contact ? contact.fx : 0.0, fy = has_contact ? contact.fy : 0.0;
  bool zmp_ok = has_contact && fy > 0.0;
  double zmp = zmp_ok ? law.torque[2] / fy : NAN;
  log_t[row] = t;
  for (int i = 0; i < 6; ++i) log_q[6 * row + i] = q[i];
  for (int i = 0; i < 5; ++i) log_v[5 * row + i] = v[i];
  for (int i = 0; i < 5; ++i) log_tau[5 * row + i] = law.torque[i];
  log_phase[row] = mode != FLIGHT ? 1 : 0;
  log_foot[2 * row] = foot[0]; log_foot[2 * row + 1] = foot[1];
  log_grf[2 * row] = fx; log_grf[2 * row + 1] = fy;
  log_zmp[row] = zmp_ok ? zmp : 0.0;
  log_zmp_valid[row] = zmp_ok ? 1 : 0;
  for (int j = 0; j < 3; ++j) log_saturated[3 * row + j] = law.saturated[j] ? 1 : 0;
  last_zmp = zmp;
}

// Step from `st` until something needs Python (an R_* code of layout.py).
inline int PhRun::run(PhState* st, const PhSource* source, const PhLog* log, double t_end) {
  src = source;
  load_state(st);
  int64_t size = st->log_size;
  const double tol = cfg.event_tol;
  const bool schedule = src->kind == SOURCE_SCHEDULE;
  const double limit = schedule ? src->valid_until : kInf;
  const double period = cfg.control_period;
  const bool periodic = !std::isnan(period);
  int code = R_END;
  try {
    while (true) {
      Law law;
      if (!recorded) {
        if (schedule && t >= limit) { code = R_EXPIRED; break; }
        if (size >= st->log_limit) { code = R_BUFFER; break; }
        if (!control_instant(schedule, periodic, period, tol)) { code = R_CONTROL; break; }
        law = actuator_law(cmd, t - command_time);
        record(log, size, law);
        ++size;
        recorded = true;
        int failed = check(law.torque);
        if (failed) { failure = failed; code = R_FAILED; break; }
        if (st->record_only || st->poll_every_step) { code = R_RECORDED; break; }
      } else {
        law = actuator_law(cmd, t - command_time);
      }
      if (t >= t_end - tol) { code = R_END; break; }
      // steps end on the schedule's expiry and on the control instants
      double horizon = std::min(t_end, limit);
      if (periodic) horizon = std::min(horizon, due_at);
      if (!step_once(cmd, law, horizon)) { code = R_ERROR; break; }
      recorded = false;
      if (std::fabs(t - horizon) <= tol) t = horizon;  // instants are exact
      if (event_kind != EVENT_NONE) { code = R_EVENT; break; }
    }
  } catch (const std::exception& exc) {
    error = exc.what();
    code = R_ERROR;
  }
  store_state(st);
  st->log_size = size;
  return code;
}

}  // namespace

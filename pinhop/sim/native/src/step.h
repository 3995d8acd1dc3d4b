// One step: the force law's linearisation at its start, the implicit step, the stance's
// stick or slide at its end, the first contact event inside it; and a step split once at
// an unloading or reloading of the ground. A part of api.cpp's one translation unit (see there).
#pragma once

#include "events.h"
#include "run.h"

namespace {

// A step's start: the pivoting foot's hook, the ground's linearisation (in stance) and the
// integrator's setup. True when the foot is loaded (the ground in the implicit solve).
inline bool PhRun::begin_step(const Law& law) {
  step_start_x = q[0];
  if (has_contact) pivot_hook(law.torque[2]);
  bool loaded = (mode == LOADED || mode == PIVOT) && has_contact;
  Linearization lin;
  if (loaded) lin = linearize(contact, 0.0);
  prepare(q, v, law, loaded ? &lin : nullptr);
  return loaded;
}

// The end of a loaded step with no event in it: the ground force there (`end`), the pivot
// dragged; when the stick failed over the step, the step redone sliding, the friction at
// its cap, the stick point dragged (the step's end p1, u1 and its pending events updated).
// True when `end` holds the force at the step's end.
inline bool PhRun::end_loaded(const Law& law, double step, bool clip_events, double* p1,
                              double* u1, int* events, int& ne, Contact& end) {
  end = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
  if (mode == PIVOT && pivot_drag(p1, u1)) end = pivot_force(p1[0], p1[1], u1[0], u1[1]);
  if (!end.sliding) return true;
  // stick failed over this step: redo it sliding, the friction at its cap
  double sign = std::copysign(1.0, end.tangential_trial);
  Linearization slide = linearize(contact, sign);
  prepare(q, v, law, &slide);
  advance(step, q1, v1);
  foot_state(q1, v1, p1, u1);
  ne = pending_events(p1, u1, clip_events, events);
  if (ne != 0) return false;
  double normal = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]).normal_trial;
  double ax = anchor[0], ay = anchor[1];
  dragged_anchor(p1[0], p1[1], ax, ay, normal);
  slip += std::hypot(ax - anchor[0], ay - anchor[1]);
  anchor[0] = ax; anchor[1] = ay;
  end = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
  return true;
}

// The first of the `ne` pending events inside the step: each located, the step shortened
// to the earliest and taken again (q1, v1, p1, u1 at its end). False on an error.
inline bool PhRun::first_event(double& step, double t0, bool project, double* p1, double* u1,
                               const int* events, int ne, int& event) {
  double best = kInf;
  double p0[2] = {foot[0], foot[1]}, u0[2] = {vel[0], vel[1]};
  for (int j = 0; j < ne; ++j) {
    int kind = events[j];
    double start = std::min(event_value(kind, p0, u0), 0.0);
    double end_value = event_value(kind, p1, u1);
    double root;
    if (!locate(kind, step, start, end_value, t0, project, root)) return false;
    if (root < best) { best = root; event = kind; }
  }
  step = best;
  adv(step, t0, project, q1, v1);
  foot_state(q1, v1, p1, u1);
  return true;
}

// One step of `step` or up to the first mode change; false on an error.
inline bool PhRun::substep(const Law& law, double step, bool clip_events, double& used,
                           int& event) {
  bool loaded = begin_step(law);
  // an external force changes the flight's invariants: they restart at each pushed
  // step's start with the push's share, and again at its end
  bool project = mode == FLIGHT && cfg.projection;
  if (project && push_joint > 0) inv_push_start();
  double t0 = t;
  adv(step, t0, project, q1, v1);
  double p1[2], u1[2];
  foot_state(q1, v1, p1, u1);
  int events[2];
  int ne = pending_events(p1, u1, clip_events, events);
  bool have_end = false;
  Contact end;
  if (loaded && ne == 0) have_end = end_loaded(law, step, clip_events, p1, u1, events, ne, end);
  event = ne ? events[0] : EVENT_NONE;
  if (ne && !explicit_euler() && !first_event(step, t0, project, p1, u1, events, ne, event))
    return false;
  q = q1; v = v1;
  foot[0] = p1[0]; foot[1] = p1[1]; vel[0] = u1[0]; vel[1] = u1[1];
  t += step;
  if (event != EVENT_NONE) { change_mode(event); have_end = false; }
  if (push_joint > 0 && mode == FLIGHT && cfg.projection) inv_start(t, q, v);
  if (mode != FLIGHT) {
    contact = have_end ? end : force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
    has_contact = true;
  }
  used = step;
  return true;
}

// One step up to t_end at most. A touch-down or take-off ends it there; an unloading or
// reloading of the ground splits it once, the rest taken with the other force law.
inline bool PhRun::step_once(const Command& c, const Law& law, double t_end) {
  double step = std::min(mode == FLIGHT ? cfg.dt_flight : cfg.dt_stance, t_end - t);
  double used; int event;
  if (!substep(law, step, true, used, event)) return false;
  steps += 1;
  if (event == EVENT_NONE || event == EVENT_TOUCHDOWN || event == EVENT_TAKEOFF) return true;
  double rest = step - used;
  if (rest > cfg.event_tol) {
    Law law2 = actuator_law(c, t - command_time);
    if (!substep(law2, rest, false, used, event)) return false;
    // the rest was not split: settle the force law on the state it ends in
    if (has_contact && contact.penetration > 0.0) {
      if (mode == LOADED && contact.normal_trial < 0.0) {
        mode = UNLOADED;
      } else if (mode == UNLOADED && contact.normal_trial > 0.0) {
        change_mode(EVENT_RELOAD);
        contact = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
      }
    }
  }
  return true;
}

}  // namespace

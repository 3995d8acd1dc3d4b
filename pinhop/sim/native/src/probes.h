// The primitives' entry points, for the oracle tests (tests/sim/test_oracle_*.py and
// friends): the cheap COG, the ABA, the external force, the ground force and its
// linearisation, the sole's support, the pivoting foot, one integrator step, the flight
// projection, the event location and the actuator law, each alone. Included once, at the
// end of api.cpp (its one translation unit).
#pragma once

#include "aba.h"
#include "run.h"

namespace {

Eigen::Map<const Vec> cvec(const double* p, int n) { return Eigen::Map<const Vec>(p, n); }

void law_from(const double* in, Law& law) {
  for (int i = 0; i < 5; ++i) {
    law.torque[i] = in[i]; law.kp[i] = in[5 + i]; law.kd[i] = in[10 + i];
    law.rate[i] = in[15 + i];
  }
  law.saturated[0] = law.saturated[1] = law.saturated[2] = false;
}

void contact_out(const Contact& c, double* out) {
  double values[12] = {c.fx, c.fy, c.normal, c.tangential, c.penetration, c.normal_trial,
                       c.tangential_trial, c.sliding ? 1.0 : 0.0, c.frame.nx, c.frame.ny,
                       c.frame.tx, c.frame.ty};
  std::memcpy(out, values, sizeof values);
}

}  // namespace

extern "C" {

// The cheap COG of the low-COG check at q (out: x, y, and its error measured at the build).
PH_API void ph_cog_estimate(void* model, const double* q, double* out) {
  const PlanarCog& cog = static_cast<PhModel*>(model)->cog;
  cog.at(q, out[0], out[1]);
  out[2] = cog.error;
}

// The step's ABA with an armature (out: acceleration, nv); `reference`: Pinocchio's own.
PH_API void ph_aba(void* run, const double* q, const double* v, const double* tau,
                   const double* armature, int reference, double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  r->work.armature = cvec(armature, 5);
  Vec qv(cvec(q, 6)), vv(cvec(v, 5)), tv(cvec(tau, 5));
  Vec a = reference ? pinocchio::aba(r->work, r->data, qv, vv, tv)
                    : accelerations(r->work, r->data, r->body_inertia, qv, vv, tv);
  r->work.armature.setZero();
  std::memcpy(out, a.data(), sizeof(double) * 5);
}

// The generalized force of an external force at a point of a body (out: nv).
PH_API void ph_push_generalized(void* run, const double* q, int joint, const double* point,
                                const double* force, double* out) {
  static_cast<PhRun*>(run)->push_generalized(Vec(cvec(q, 6)), joint, point, force, out);
}

// The ground force at a foot state (out: 12, see contact_out).
PH_API void ph_ground_force(void* run, const double* foot, const double* velocity,
                            const double* anchor, double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  contact_out(r->force(foot[0], foot[1], velocity[0], velocity[1], anchor[0], anchor[1]), out);
}

// Its linearisation (out: f 2, k 2 x 2, c 2 x 2).
PH_API void ph_ground_linearize(void* run, const double* foot, const double* velocity,
                                const double* anchor, double slide_sign, double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  Contact c = r->force(foot[0], foot[1], velocity[0], velocity[1], anchor[0], anchor[1]);
  Linearization L = r->linearize(c, slide_sign);
  double values[10] = {L.f[0], L.f[1], L.k[0][0], L.k[0][1], L.k[1][0], L.k[1][1],
                       L.c[0][0], L.c[0][1], L.c[1][0], L.c[1][1]};
  std::memcpy(out, values, sizeof values);
}

// The ground under the sole with the ankle at (x, y) in flight (stance: 1) (out: h, slope,
// behind, ahead).
PH_API void ph_ground_support(void* run, double x, double y, int stance, double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  r->mode = stance ? LOADED : FLIGHT;
  Support s = r->support(x, y);
  double values[4] = {s.h, s.slope, s.behind, s.ahead};
  std::memcpy(out, values, sizeof values);
}

// The pivoting foot's force and its linearisation at a foot state (pivot: P 2, rest length,
// ankle torque, the surface normal at P 2; out: 12 as contact_out, then 10 as
// ph_ground_linearize).
PH_API void ph_pivot_force(void* run, const double* foot, const double* velocity,
                           const double* pivot, double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  r->pivot[0] = pivot[0]; r->pivot[1] = pivot[1]; r->pivot_length = pivot[2];
  r->pivot_tau = pivot[3]; r->pivot_normal[0] = pivot[4]; r->pivot_normal[1] = pivot[5];
  Contact c = r->pivot_force(foot[0], foot[1], velocity[0], velocity[1]);
  contact_out(c, out);
  Linearization L = r->pivot_linearize(c);
  double values[10] = {L.f[0], L.f[1], L.k[0][0], L.k[0][1], L.k[1][0], L.k[1][1],
                       L.c[0][0], L.c[0][1], L.c[1][0], L.c[1][1]};
  std::memcpy(out + 12, values, sizeof values);
}

// One step of the configured integrator from (q, v) with the law (20: torque, kp, kd,
// rate) and an optional ground linearisation (10, as ph_ground_linearize; NULL in flight).
PH_API void ph_step(void* run, const double* q, const double* v, const double* law,
                    const double* lin, double step, double* q_out, double* v_out) {
  PhRun* r = static_cast<PhRun*>(run);
  Law l; law_from(law, l);
  Linearization L;
  if (lin != nullptr) {
    L.f[0] = lin[0]; L.f[1] = lin[1];
    L.k[0][0] = lin[2]; L.k[0][1] = lin[3]; L.k[1][0] = lin[4]; L.k[1][1] = lin[5];
    L.c[0][0] = lin[6]; L.c[0][1] = lin[7]; L.c[1][0] = lin[8]; L.c[1][1] = lin[9];
  }
  r->prepare(Vec(cvec(q, 6)), Vec(cvec(v, 5)), l, lin != nullptr ? &L : nullptr);
  Vec qo(6), vo(5);
  r->advance(step, qo, vo);
  std::memcpy(q_out, qo.data(), sizeof(double) * 6);
  std::memcpy(v_out, vo.data(), sizeof(double) * 5);
}

// The flight projection: invariants of (t0, q0, v0), (q, v) at time t projected.
PH_API void ph_project(void* run, double t0, const double* q0, const double* v0, double t,
                       const double* q, const double* v, double* q_out, double* v_out) {
  PhRun* r = static_cast<PhRun*>(run);
  r->inv_start(t0, Vec(cvec(q0, 6)), Vec(cvec(v0, 5)));
  Vec qp(cvec(q, 6)), vp(cvec(v, 5));
  r->inv_project(t, qp, vp);
  std::memcpy(q_out, qp.data(), sizeof(double) * 6);
  std::memcpy(v_out, vp.data(), sizeof(double) * 5);
}

// Event location: the step length in (0, step] at which `kind` happens on a step from the
// state (mode, anchor, invariants as given) with the law; 0 with ph_error set when it does
// not happen over the step.
PH_API int ph_locate(void* run, PhState* state, const double* law, double step, int kind,
                     double* root) {
  PhRun* r = static_cast<PhRun*>(run);
  r->load_state(state);
  Law l; law_from(law, l);
  bool loaded = r->mode == LOADED || r->mode == PIVOT;
  Linearization L;
  if (loaded) L = r->linearize(r->contact, 0.0);
  r->prepare(r->q, r->v, l, loaded ? &L : nullptr);
  bool project = r->mode == FLIGHT && r->cfg.projection;
  Vec qs(6), vs(5);
  r->adv(step, r->t, project, qs, vs);
  double p0[2] = {r->foot[0], r->foot[1]}, u0[2] = {r->vel[0], r->vel[1]}, p1[2], u1[2];
  PhRun::foot_state(qs, vs, p1, u1);
  double start = std::min(r->event_value(kind, p0, u0), 0.0);
  return r->locate(kind, step, start, r->event_value(kind, p1, u1), r->t, project, *root) ? 1 : 0;
}

// The actuator law at the state with the source's command (held command or schedule at
// the state's time) `elapsed` seconds after it was given (out: 20 as ph_step's law, then
// 3 saturation flags).
PH_API void ph_actuator_law(void* run, PhState* state, const PhSource* source, double elapsed,
                            double* out) {
  PhRun* r = static_cast<PhRun*>(run);
  r->load_state(state);
  r->src = source;
  Command c = r->command_now();
  Law l = r->actuator_law(c, elapsed);
  for (int i = 0; i < 5; ++i) {
    out[i] = l.torque[i]; out[5 + i] = l.kp[i]; out[10 + i] = l.kd[i]; out[15 + i] = l.rate[i];
  }
  for (int j = 0; j < 3; ++j) out[20 + j] = l.saturated[j] ? 1.0 : 0.0;
}

}  // extern "C"

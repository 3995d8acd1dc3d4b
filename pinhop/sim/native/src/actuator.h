// The actuator law. A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

// PD + feed-forward with the references interpolated over `elapsed`, the ankle dropped
// in flight and clipped to the ZMP window (or bounds) in stance, knee and hip saturated
// by the drive's torque-speed line: |tau| <= effort (1 - w / w_max) clamped to [0, 1] in
// the driving direction (tau and the joint rate w of one sign), |tau| <= effort when
// braking. A clipped or saturated torque is a constant over the step (no PD terms in the
// implicit solve).
inline Law PhRun::actuator_law(const Command& c, double elapsed) const {
  double c1 = q[2], s1 = q[3], knee_q = q[4], hip_q = q[5];
  double ankle_v = v[2], knee_v = v[3], hip_v = v[4];
  double kp_a = c.kp[0], kp_k = c.kp[1], kp_h = c.kp[2];
  double kd_a = c.kd[0], kd_k = c.kd[1], kd_h = c.kd[2];
  double qr_a = c.qr[0], qr_k = c.qr[1], qr_h = c.qr[2];
  double vr_a = c.vr[0], vr_k = c.vr[1], vr_h = c.vr[2];
  double ff_a = c.tau[0], ff_k = c.tau[1], ff_h = c.tau[2];
  if (elapsed != 0.0) {
    qr_a = qr_a + vr_a * elapsed; qr_k = qr_k + vr_k * elapsed; qr_h = qr_h + vr_h * elapsed;
  }
  double r_ankle = vr_a - ankle_v, r_knee = vr_k - knee_v, r_hip = vr_h - hip_v;
  double knee = ff_k + kp_k * (qr_k - knee_q) + kd_k * r_knee;
  double hip = ff_h + kp_h * (qr_h - hip_q) + kd_h * r_hip;
  double ankle = 0.0;
  if (mode == FLIGHT) {
    kp_a = 0.0; kd_a = 0.0;  // the massless foot: no ankle torque in flight
  } else {
    double raw = ff_a + kp_a * wrap_angle(qr_a - std::atan2(s1, c1)) + kd_a * r_ankle;
    ankle = raw;
    if (c.window) {
      double r_y = std::max(has_contact ? contact.normal : 0.0, 0.0);  // along the ground
      ankle = std::min(std::max(raw, c.wlo * r_y), c.whi * r_y);
    } else if (c.bounds) {
      ankle = std::min(std::max(raw, c.blo), c.bhi);
    }
    // clipped, or the foot pivoting (its cross force -tau / L): a constant torque
    if (ankle != raw || mode == PIVOT) { kp_a = 0.0; kd_a = 0.0; }
  }
  Law law{{0, 0, ankle, knee, hip}, {0, 0, kp_a, kp_k, kp_h}, {0, 0, kd_a, kd_k, kd_h},
          {0, 0, r_ankle, r_knee, r_hip}, {false, false, false}};
  for (int j = 1; j < 3; ++j) {  // knee, hip (the ankle's torque is the ground's)
    double effort = cfg.effort[j], limit = cfg.speed_limit[j];
    if (!(effort < kInf)) continue;
    double w = v[2 + j];
    double up = 1.0, down = 1.0;
    if (limit < kInf) { up = clamp01(1.0 - w / limit); down = clamp01(1.0 + w / limit); }
    double hi = effort * up, lo = -effort * down;
    double tau = law.torque[2 + j];
    if (tau > hi || tau < lo) {
      law.torque[2 + j] = tau > hi ? hi : lo;
      law.kp[2 + j] = 0.0; law.kd[2 + j] = 0.0;
      law.saturated[j] = true;
    }
  }
  return law;
}

}  // namespace

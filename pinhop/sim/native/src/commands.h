// The commands: a schedule (CommandSchedule.command: the references interpolated at the
// run's time, the sinkage correction of the foothold) or one held JointCommand.
// A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

inline Command PhRun::command_at() const {  // CommandSchedule.command at the current state
  Command out;
  const double* rows = static_cast<const double*>(src->rows);
  double tp = t - src->start;
  long n = static_cast<long>(src->n);
  double step = src->step;
  if (tp >= src->duration) {
    const double* last = rows + 12 * (n - 1);
    for (int j = 0; j < 3; ++j) { out.qr[j] = last[j]; out.vr[j] = 0.0; out.tau[j] = last[9 + j]; }
  } else {
    double s = std::max(tp, 0.0) / step;
    // min(int(s), n - 2) of the Python, clamped before the cast (no overflow)
    long i = s >= static_cast<double>(n - 2) ? n - 2 : static_cast<long>(s);
    double w = s - static_cast<double>(i);
    double w2 = w * w, w3 = w2 * w;
    double h00 = 2 * w3 - 3 * w2 + 1, h10 = w3 - 2 * w2 + w, h01 = -2 * w3 + 3 * w2,
           h11 = w3 - w2, u = 1 - w;
    const double* a = rows + 12 * i;
    const double* b = a + 12;
    for (int j = 0; j < 3; ++j) {
      out.qr[j] = h00 * a[j] + h10 * a[3 + j] + h01 * b[j] + h11 * b[3 + j];
      out.vr[j] = u * a[6 + j] + w * b[6 + j];
      out.tau[j] = u * a[9 + j] + w * b[9 + j];
    }
  }
  if (src->has_sink) {
    double dx = q[0] - src->foothold[0], dy = q[1] - src->foothold[1];
    double a = src->levers[0], b = src->levers[1];
    double theta1 = out.qr[0], theta2 = theta1 + out.qr[1];
    double s1 = a * std::sin(theta1), c1 = a * std::cos(theta1);
    double s2 = b * std::sin(theta2), c2 = b * std::cos(theta2);
    double j00 = s1, j01 = s1 + s2, j10 = -c1, j11 = -c1 - c2;
    double det = j00 * j11 - j01 * j10;
    if (!(std::fabs(det) < 1e-9)) {
      double d0 = (j11 * -dx - j01 * -dy) / det;
      double d1 = (-j10 * -dx + j00 * -dy) / det;
      double r0 = out.qr[0], r1 = out.qr[1], r2 = out.qr[2];
      out.qr[0] = r0 + (-d0 - d1); out.qr[1] = r1 + d0; out.qr[2] = r2 + d1;
    }
  }
  for (int j = 0; j < 3; ++j) { out.kp[j] = src->kp[j]; out.kd[j] = src->kd[j]; }
  out.window = src->has_window != 0;
  out.wlo = src->window[0]; out.whi = src->window[1];
  return out;
}

inline Command PhRun::command_held() const {  // one JointCommand
  Command out;
  for (int j = 0; j < 3; ++j) {
    out.tau[j] = src->tau_ff[j]; out.qr[j] = src->q_ref[j]; out.vr[j] = src->v_ref[j];
    out.kp[j] = src->kp[j]; out.kd[j] = src->kd[j];
  }
  out.window = src->has_window != 0;
  out.wlo = src->window[0]; out.whi = src->window[1];
  out.bounds = src->has_bounds != 0;
  out.blo = src->bounds[0]; out.bhi = src->bounds[1];
  return out;
}

inline Command PhRun::command_now() const {
  return src->kind == SOURCE_SCHEDULE ? command_at() : command_held();
}

}  // namespace

// The integrators over Pinocchio's dynamics: the linearly implicit step (the PD gains and
// the ground's linearisation taken implicitly: through the armature of the ABA when the
// ground's stiffness is isotropic, else a dense 5 x 5 solve with CRBA and the nonlinear
// effects) and the explicit semi-implicit Euler baseline.
// Oracle: tests/sim/oracle/integrator.py. A part of api.cpp's one translation unit (see there).
#pragma once

#include "aba.h"
#include "push.h"
#include "run.h"

namespace {

inline void PhRun::prepare(const Vec& q, const Vec& v, const Law& law, const Linearization* lin) {
  iq = q; iv = v; idense = false; iflight = (lin == nullptr);
  for (int i = 0; i < 5; ++i) {
    ikd[i] = law.kd[i]; ikp[i] = law.kp[i]; itau[i] = law.torque[i];
    ig1[i] = law.kp[i] * law.rate[i];
  }
  if (push_joint > 0) {
    double gen[5];
    push_generalized(q, push_joint, push_point, push_force, gen);
    for (int i = 0; i < 5; ++i) itau[i] += gen[i];
  }
  if (lin == nullptr) return;
  double c = q[2], s = q[3];
  double fx = lin->f[0], fy = lin->f[1];
  itau[0] += c * fx + s * fy;  // J^T F = R(theta1)^T F on v[0:2]
  itau[1] += c * fy - s * fx;
  if (explicit_euler()) return;
  if (lin->k[0][1] == 0.0 && lin->k[1][0] == 0.0 && lin->c[0][1] == 0.0 &&
      lin->c[1][0] == 0.0 && lin->k[0][0] == lin->k[1][1] && lin->c[0][0] == lin->c[1][1]) {
    double k_iso = lin->k[0][0], c_iso = lin->c[0][0];
    ikp[0] += k_iso; ikp[1] += k_iso; ikd[0] += c_iso; ikd[1] += c_iso;
    ig1[0] -= k_iso * v[0]; ig1[1] -= k_iso * v[1];
    return;
  }
  Eigen::Matrix2d rot; rot << c, -s, s, c;
  Eigen::Matrix2d K, C;
  K << lin->k[0][0], lin->k[0][1], lin->k[1][0], lin->k[1][1];
  C << lin->c[0][0], lin->c[0][1], lin->c[1][0], lin->c[1][1];
  Eigen::Matrix2d k_local = rot.transpose() * K * rot;
  Eigen::Matrix2d c_local = rot.transpose() * C * rot;
  ig1.head<2>() -= k_local * v.head<2>();
  work.armature.setZero();
  pinocchio::crba(work, data, q);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  mass = data.M;
  const Vec& h = pinocchio::nonLinearEffects(work, data, q, v);
  damping.setZero(); stiffness.setZero();
  for (int i = 0; i < 5; ++i) { damping(i, i) = ikd[i]; stiffness(i, i) = ikp[i]; }
  damping.topLeftCorner<2, 2>() += c_local;
  stiffness.topLeftCorner<2, 2>() += k_local;
  f0 = itau - h;
  idense = true;
}

inline void PhRun::advance(double step, Vec& q_out, Vec& v_out) {
  if (explicit_euler()) {
    // the naive baseline: every force explicit, v+ = v + s a, q+ = q (+) s v+
    work.armature.setZero();
    const Vec& a = accelerations(work, data, body_inertia, iq, iv, itau);
    v_out = iv + step * a;
    dq = step * v_out;
    pinocchio::integrate(work, iq, dq, q_out);
    return;
  }
  // theta per DOF times the step (flight), or the step itself (stance)
  double theta[5];
  if (iflight) {
    for (int i = 0; i < 5; ++i) {
      double ratio = cfg.floor[i] / std::max(step * ikd[i], 1e-300);
      theta[i] = (1.0 - std::min(0.5, ratio)) * step;
    }
  } else {
    for (int i = 0; i < 5; ++i) theta[i] = step;
  }
  if (!idense) {
    for (int i = 0; i < 5; ++i) {
      work.armature[i] = theta[i] * (ikd[i] + (0.5 * step) * ikp[i]);
      tmp[i] = itau[i] + theta[i] * ig1[i];
    }
    const Vec& a = accelerations(work, data, body_inertia, iq, iv, tmp);
    for (int i = 0; i < 5; ++i) dv[i] = step * a[i];
  } else {
    Eigen::Matrix<double, 5, 5> matrix;
    Eigen::Matrix<double, 5, 1> rhs;
    for (int i = 0; i < 5; ++i) {
      for (int j = 0; j < 5; ++j)
        matrix(i, j) = mass(i, j) + theta[i] * (damping(i, j) + (0.5 * step) * stiffness(i, j));
      rhs[i] = step * f0[i] + (step * theta[i]) * ig1[i];
    }
    dv = matrix.partialPivLu().solve(rhs);
  }
  v_out = iv + dv;
  for (int i = 0; i < 5; ++i) dq[i] = step * (iv[i] + 0.5 * dv[i]);
  pinocchio::integrate(work, iq, dq, q_out);
}

}  // namespace

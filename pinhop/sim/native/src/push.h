// An external force (world axes, N) at a point of a body (joint frame coordinates, m),
// as the generalized force J^T F of that point's Jacobian: with Pinocchio's joint
// Jacobian in LOCAL_WORLD_ALIGNED (the joint origin's velocity and the angular velocity,
// world axes), v_p = v_o + omega x r, r = R p, so tau = J_lin^T F + J_ang^T (r x F).
// Oracle: pinhop.sim.disturbance. A part of api.cpp's one translation unit (see there).
#pragma once

#include "run.h"

namespace {

inline void PhRun::push_generalized(const Vec& q, int joint, const double* point, const double* f,
                                     double* out) {
  push_jacobian.setZero();
  pinocchio::computeJointJacobians(work, data_push, q);
  pinocchio::getJointJacobian(work, data_push, joint, pinocchio::LOCAL_WORLD_ALIGNED,
                              push_jacobian);
  const auto& rot = data_push.oMi[joint].rotation();
  double rx = rot(0, 0) * point[0] + rot(0, 1) * point[1];
  double ry = rot(1, 0) * point[0] + rot(1, 1) * point[1];
  double moment = rx * f[1] - ry * f[0];
  push_world[0] = data_push.oMi[joint].translation()[0] + rx;
  push_world[1] = data_push.oMi[joint].translation()[1] + ry;
  for (int i = 0; i < 5; ++i)
    out[i] = push_jacobian(0, i) * f[0] + push_jacobian(1, i) * f[1] +
             push_jacobian(5, i) * moment;
}

}  // namespace

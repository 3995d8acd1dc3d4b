// The cheap COG of the low-COG check. A part of api.cpp's one translation unit (see there).
#pragma once

#include "common.h"

namespace {

// A cheap COG of the planar chain for the low-COG check: the bodies' COGs composed in 2-D
// from the joint placements (rotations about z), the levers and the masses, without
// Pinocchio's forward kinematics (no 3-D transforms). `error` is its largest distance from
// Pinocchio's centerOfMass over sample configurations, measured when the model is built
// (inf: not a planar chain, never used); the check uses it only far from its threshold.
struct PlanarCog {
  double rot[3][2] = {}, pos[3][2] = {}, lever[3][2] = {}, mass[3] = {}, total = 0;
  double error = std::numeric_limits<double>::infinity();

  explicit PlanarCog(const Model& model) {
    for (int j = 0; j < 3; ++j) {
      const auto& placement = model.jointPlacements[j + 1];
      rot[j][0] = placement.rotation()(0, 0); rot[j][1] = placement.rotation()(1, 0);
      pos[j][0] = placement.translation()[0]; pos[j][1] = placement.translation()[1];
      const auto& inertia = model.inertias[j + 1];
      lever[j][0] = inertia.lever()[0]; lever[j][1] = inertia.lever()[1];
      mass[j] = inertia.mass();
      total += mass[j];
    }
    Data data(model);
    Eigen::VectorXd q(6);
    double worst = 0.0;
    for (int i = 0; i < 125; ++i) {  // a 5 x 5 x 5 grid of the three angles
      double a = -3.0 + 1.5 * (i % 5), b = -2.9 + 1.45 * ((i / 5) % 5), c = -2.8 + 1.4 * (i / 25);
      q << 0.7 - 0.01 * i, 0.3 + 0.02 * i, std::cos(a), std::sin(a), b, c;
      const auto& exact = pinocchio::centerOfMass(model, data, q);
      double x, y;
      at(q.data(), x, y);
      worst = std::max({worst, std::fabs(x - exact[0]), std::fabs(y - exact[1])});
    }
    if (worst < 1e-12) error = worst;
  }

  void at(const double* q, double& x, double& y) const {
    // frame of body 1: placement 1 times the planar joint (x, y, cos, sin)
    double c = rot[0][0] * q[2] - rot[0][1] * q[3], s = rot[0][1] * q[2] + rot[0][0] * q[3];
    double ox = pos[0][0] + rot[0][0] * q[0] - rot[0][1] * q[1];
    double oy = pos[0][1] + rot[0][1] * q[0] + rot[0][0] * q[1];
    double sx = 0.0, sy = 0.0;
    for (int j = 0; j < 3; ++j) {
      if (j > 0) {  // frame of body j: the previous frame times placement j times Rz(q)
        ox += c * pos[j][0] - s * pos[j][1];
        oy += s * pos[j][0] + c * pos[j][1];
        double pc = c * rot[j][0] - s * rot[j][1], ps = s * rot[j][0] + c * rot[j][1];
        double qc = std::cos(q[3 + j]), qs = std::sin(q[3 + j]);
        c = pc * qc - ps * qs; s = ps * qc + pc * qs;
      }
      sx += mass[j] * (ox + c * lever[j][0] - s * lever[j][1]);
      sy += mass[j] * (oy + s * lever[j][0] + c * lever[j][1]);
    }
    x = sx / total; y = sy / total;
  }
};

}  // namespace

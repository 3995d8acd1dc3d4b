// What every part of the compiled step uses: the boundary (ph_layout.h, generated from
// pinhop/sim/native/layout.py at build time; the loader checks every field of it),
// Pinocchio's headers, the robot's joint collection and the model types, and small
// numerics. A part of api.cpp's one translation unit (see there).
#pragma once

#include "ph_layout.h"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#define PH_API __attribute__((visibility("default")))

namespace pinocchio {
// The joints this robot uses, instead of Pinocchio's default collection of 25: the
// Boost.Variant dispatch over 25 types is most of the compile time (about 100 s against
// 25 s here) and a little of the run time. Pinocchio 4 needs the mimic joint in any
// collection (its model and data look for mimics).
template<typename _Scalar, int _Options>
struct HopperJointCollectionTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef JointModelPlanarTpl<Scalar, Options> JointModelPlanar;
  typedef JointModelMimicTpl<Scalar, Options, ::pinocchio::HopperJointCollectionTpl>
      JointModelMimic;
  typedef boost::variant<JointModelRZ, JointModelPlanar, boost::recursive_wrapper<JointModelMimic>>
      JointModelVariant;
  typedef JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef JointDataPlanarTpl<Scalar, Options> JointDataPlanar;
  typedef JointDataMimicTpl<Scalar, Options, ::pinocchio::HopperJointCollectionTpl>
      JointDataMimic;
  typedef boost::variant<JointDataRZ, JointDataPlanar, boost::recursive_wrapper<JointDataMimic>>
      JointDataVariant;
};
}  // namespace pinocchio

namespace {

const double kPi = 3.14159265358979323846;
const double kInf = std::numeric_limits<double>::infinity();

// Python's float modulo (the sign of the divisor).
double py_mod(double a, double b) {
  double m = std::fmod(a, b);
  if (m != 0.0) {
    if ((b < 0.0) != (m < 0.0)) m += b;
  } else {
    m = std::copysign(0.0, b);
  }
  return m;
}
double wrap_angle(double a) { return py_mod(a + kPi, 2.0 * kPi) - kPi; }
double clamp01(double x) { return std::min(std::max(x, 0.0), 1.0); }

using Vec = Eigen::VectorXd;

typedef pinocchio::ModelTpl<double, 0, pinocchio::HopperJointCollectionTpl> Model;
typedef pinocchio::DataTpl<double, 0, pinocchio::HopperJointCollectionTpl> Data;

typedef Data::Inertia::Matrix6 Matrix6;

}  // namespace

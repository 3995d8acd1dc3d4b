// The step's articulated-body algorithm.
//
// Pinocchio's ABA (local convention: pinocchio/src/algorithm/aba.hxx, abaLocalConvention)
// for the joint accelerations only, operation for operation the same for ddq, with two
// savings: the bodies' 6 x 6 inertia matrices (Yaba's start) are built once per run, not
// at every call, and the bodies' accelerations and forces after the backward pass, which
// the step never reads, are not computed. A test holds it equal to pinocchio::aba bit for
// bit (tests/sim/test_native_aba.py). A part of api.cpp's one translation unit (see there).
#pragma once

#include "common.h"

namespace {

struct AccelerationPass1 : pinocchio::fusion::JointUnaryVisitorBase<AccelerationPass1> {
  typedef boost::fusion::vector<const Model&, Data&, const Vec&, const Vec&> ArgsType;
  template <typename JointModel>
  static void algo(const pinocchio::JointModelBase<JointModel>& jmodel,
                   pinocchio::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const Model& model, Data& data, const Vec& q, const Vec& v) {
    const auto i = jmodel.id();
    jmodel.calc(jdata.derived(), q, v);
    const auto parent = model.parents[i];
    data.liMi[i] = model.jointPlacements[i] * jdata.M();
    data.v[i] = jdata.v();
    if (parent > 0) data.v[i] += data.liMi[i].actInv(data.v[parent]);
    data.a_gf[i] = jdata.c() + (data.v[i] ^ jdata.v());
    data.h[i] = model.inertias[i] * data.v[i];
    data.f[i] = data.v[i].cross(data.h[i]);  // -f_ext; Yaba[i] is set by the caller
  }
};

struct AccelerationPass3 : pinocchio::fusion::JointUnaryVisitorBase<AccelerationPass3> {
  typedef boost::fusion::vector<const Model&, Data&> ArgsType;
  template <typename JointModel>
  static void algo(const pinocchio::JointModelBase<JointModel>& jmodel,
                   pinocchio::JointDataBase<typename JointModel::JointDataDerived>& jdata,
                   const Model& model, Data& data) {
    const auto i = jmodel.id();
    const auto parent = model.parents[i];
    data.a_gf[i] += data.liMi[i].actInv(data.a_gf[parent]);
    jmodel.jointVelocitySelector(data.ddq).noalias() =
        jdata.Dinv() * jmodel.jointVelocitySelector(data.u) -
        jdata.UDinv().transpose() * data.a_gf[i].toVector();
    data.a_gf[i] += jdata.S() * jmodel.jointVelocitySelector(data.ddq);
  }
};

// The joint accelerations of pinocchio::aba(model, data, q, v, tau) (`inertia`: each
// body's model.inertias[i].matrix(), index 0 unused).
const Vec& accelerations(const Model& model, Data& data, const Matrix6* inertia, const Vec& q,
                         const Vec& v, const Vec& tau) {
  typedef pinocchio::impl::AbaLocalConventionBackwardStep<double, 0,
                                                         pinocchio::HopperJointCollectionTpl>
      Pass2;
  data.v[0].setZero();
  data.a_gf[0] = -model.gravity;
  data.f[0].setZero();
  data.u = tau;
  const auto n = static_cast<pinocchio::JointIndex>(model.njoints);
  for (pinocchio::JointIndex i = 1; i < n; ++i) {
    AccelerationPass1::run(model.joints[i], data.joints[i],
                           AccelerationPass1::ArgsType(model, data, q, v));
    data.Yaba[i] = inertia[i];
  }
  for (pinocchio::JointIndex i = n - 1; i > 0; --i)
    Pass2::run(model.joints[i], data.joints[i], Pass2::ArgsType(model, data));
  for (pinocchio::JointIndex i = 1; i < n; ++i)
    AccelerationPass3::run(model.joints[i], data.joints[i], AccelerationPass3::ArgsType(model, data));
  return data.ddq;
}

}  // namespace

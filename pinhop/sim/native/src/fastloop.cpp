// pinhop's physics step: the one implementation of the simulator's continuous dynamics.
//
// What is here: the compliant ground over a piecewise-linear terrain (Kelvin-Voigt normal
// force, a stick spring capped by Coulomb friction), the linearly implicit step and the
// explicit (semi-implicit Euler) baseline over Pinocchio's dynamics, the projection of a
// flight onto its ballistic invariants, the location of contact events inside a step
// (Illinois), the actuator law (PD + feed-forward with the ZMP window and the drive's
// torque-speed limit), the failure criteria, and the loop that strings them together
// until something discrete needs Python (pinhop.sim.backends.compiled): a touch-down or
// take-off, a schedule's expiry, a held command's control instant, a failure, the end, a
// full log chunk. The dynamics are Pinocchio's (aba, crba, nonLinearEffects, ccrba,
// centerOfMass, integrate) through its header-only C++ API.
//
// The boundary (structures, return codes, failure codes, event kinds, modes) comes from
// ph_layout.h, generated from pinhop/sim/native/layout.py at build time; the loader checks
// every field of it. The compiled model (PhModel: Pinocchio's Model and the terrain) is
// immutable once built; each run has its own PhRun (its Data, a scratch copy of the model
// for the armature, the run's state), so runs on one model need no lock.
//
// A slow Python oracle of every primitive lives in tests/sim/oracle/ (the tests compare
// them primitive by primitive and over whole runs).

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

typedef double (*TerrainFn)(double);

// A piecewise-linear height profile: piece i (between edges[i-1] and edges[i], the
// right-hand piece at an edge) is h(x) = base[i] + slope[i] (x - ref[i]). Or any profile
// through two callbacks (height, slope) into Python: general, and about 3x slower.
struct Terrain {
  std::vector<double> edges, ref, base, slope;
  TerrainFn fn_height = nullptr, fn_slope = nullptr;
  size_t piece(double x) const {
    return static_cast<size_t>(std::upper_bound(edges.begin(), edges.end(), x) - edges.begin());
  }
  double height(double x) const {
    if (fn_height != nullptr) return fn_height(x);
    size_t i = piece(x);
    return base[i] + slope[i] * (x - ref[i]);
  }
  double slope_at(double x) const {
    if (fn_slope != nullptr) return fn_slope(x);
    return slope[piece(x)];
  }
  // piece i's line (extended beyond the piece), its ends, and whether pieces i - 1 and i
  // meet without a jump at edges[i - 1] (one surface: a kink, not a step)
  double line(size_t i, double x) const { return base[i] + slope[i] * (x - ref[i]); }
  double x0(size_t i) const { return i == 0 ? -kInf : edges[i - 1]; }
  double x1(size_t i) const { return i + 1 == ref.size() ? kInf : edges[i]; }
  bool joined(size_t i) const {
    double e = edges[i - 1];
    return std::fabs(line(i - 1, e) - line(i, e)) <= 1e-9;
  }
};

// The ground under the sole (pinhop.sim.terrain.sole_support): the carrying surface's line
// (height h at the ankle's x, slope), the supported sole behind and ahead of the ankle
// (along the sole; negative when the support ends short of the ankle).
struct Support { double h = 0, slope = 0, behind = 0, ahead = 0; };

struct Frame { double nx, ny, tx, ty; };

struct Contact {  // the ground force at one state (tests/sim/oracle/ground.py ContactForce)
  double fx = 0, fy = 0, normal = 0, tangential = 0, penetration = 0, normal_trial = 0,
         tangential_trial = 0;
  bool sliding = false;
  Frame frame{0, 1, 1, 0};
  // PIVOT mode (the foot rotating about P): the strut's direction e = (A - P) / L, its
  // length, u . e_perp, the ankle torque, and whether the axial force pushes
  bool pivot = false, pushing = false;
  double ex = 0, ey = 0, length = 0, u_cross = 0, tau = 0;
};

struct Linearization { double f[2]; double k[2][2]; double c[2][2]; };

struct Command {
  double tau[3], qr[3], vr[3], kp[3], kd[3];
  bool window = false, bounds = false;
  double wlo = 0, whi = 0, blo = 0, bhi = 0;
};

struct Law { double torque[5], kp[5], kd[5], rate[5]; bool saturated[3]; };

using Vec = Eigen::VectorXd;

typedef pinocchio::ModelTpl<double, 0, pinocchio::HopperJointCollectionTpl> Model;
typedef pinocchio::DataTpl<double, 0, pinocchio::HopperJointCollectionTpl> Data;

// Pinocchio's ABA (local convention: pinocchio/src/algorithm/aba.hxx, abaLocalConvention)
// for the joint accelerations only, operation for operation the same for ddq, with two
// savings: the bodies' 6 x 6 inertia matrices (Yaba's start) are built once per run, not
// at every call, and the bodies' accelerations and forces after the backward pass, which
// the step never reads, are not computed. A test holds it equal to pinocchio::aba bit for bit.
typedef Data::Inertia::Matrix6 Matrix6;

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

// The compiled model: immutable once built, shared by any number of runs.
struct PhModel {
  Model model;
  Terrain terrain;
  PlanarCog cog{model};
};

// One run: its own Data and scratch model (the armature of the implicit solve), the
// settings, the state.
struct PhRun {
  const PhModel* pm;
  Model work;  // the model with the step's armature
  Data data;
  Data data_inv;  // the flight invariants' own data
  Data data_push;  // the external force's own data
  PhConfig cfg;
  std::string error;

  Matrix6 body_inertia[4];  // each body's 6 x 6 inertia matrix (for accelerations(), 0 unused)

  explicit PhRun(const PhModel* m) : pm(m), work(m->model), data(work), data_inv(work), data_push(work) {
    work.armature.setZero();
    std::memset(&cfg, 0, sizeof cfg);
    body_inertia[0].setZero();
    for (int i = 1; i < 4; ++i) body_inertia[i] = work.inertias[i].matrix();
  }
  const Terrain& terrain() const { return pm->terrain; }

  // ---- ground -----------------------------------------------------------------------
  // The sole (heel..toe) over the terrain: its support and the carrying surface's line, from
  // which the penetration is measured (pinhop.sim.terrain.sole_support; a callback terrain:
  // the line under the ankle, the whole sole).
  struct Chain { double lo, hi, top; size_t first, last; };
  mutable std::vector<Chain> chains;

  // surfaces above the ankle by more than this do not carry the sole: 0 in flight (a free
  // foot is caught by ground it comes down on), 2 cm in stance (a standing sole sinks in)
  double reach() const { return mode == FLIGHT ? 0.0 : 0.02; }
  Support support(double x, double y) const {
    const Terrain& T = terrain();
    Support s;
    s.behind = cfg.heel; s.ahead = cfg.toe;
    if (T.fn_height != nullptr) { s.h = T.fn_height(x); s.slope = T.fn_slope(x); return s; }
    double xh = x - cfg.heel, xt = x + cfg.toe;
    size_t ia = T.piece(x), i0 = T.piece(xh);
    size_t i1 = static_cast<size_t>(std::lower_bound(T.edges.begin(), T.edges.end(), xt) -
                                    T.edges.begin());
    bool one = true;
    for (size_t i = i0 + 1; i <= i1 && one; ++i) one = T.joined(i);
    if (one) { s.h = T.line(ia, x); s.slope = T.slope[ia]; return s; }  // one surface
    chains.clear();
    for (size_t i = i0; i <= i1; ++i) {
      double lo = std::max(xh, T.x0(i)), hi = std::min(xt, T.x1(i));
      double top = std::max(T.line(i, lo), T.line(i, hi));
      if (i == i0 || !T.joined(i)) chains.push_back(Chain{lo, hi, top, i, i});
      Chain& c = chains.back();
      c.hi = hi; c.top = std::max(c.top, top); c.last = i;
    }
    // the highest surfaces within reach carry the sole (the ankle's own always counts); the
    // carrying line is the one under the ankle, or the nearest piece of a carrying surface
    double best = -kInf, ceiling = y + reach();
    for (const Chain& c : chains)
      if ((ia >= c.first && ia <= c.last) || c.top <= ceiling) best = std::max(best, c.top);
    double lo = kInf, hi = -kInf, gap = kInf;
    size_t carrier = ia;
    bool under = false;
    for (const Chain& c : chains) {
      bool own = ia >= c.first && ia <= c.last;
      if (c.top < best - 1e-9 || (!own && c.top > ceiling)) continue;
      lo = std::min(lo, c.lo); hi = std::max(hi, c.hi);
      if (own) { carrier = ia; under = true; continue; }
      double d = c.hi <= x ? x - c.hi : c.lo - x;
      if (!under && d < gap) { gap = d; carrier = c.hi <= x ? c.last : c.first; }
    }
    s.h = T.line(carrier, x); s.slope = T.slope[carrier];
    double tx = 1.0 / std::hypot(1.0, s.slope);  // the sole's length per unit of x
    if (lo > xh) s.behind = (x - lo) / tx;
    if (hi < xt) s.ahead = (hi - x) / tx;
    return s;
  }
  static Frame frame_of(double slope) {
    if (slope == 0.0) return Frame{0.0, 1.0, 1.0, 0.0};
    double norm = std::hypot(1.0, slope);
    double nx = -slope / norm, ny = 1.0 / norm;
    return Frame{nx, ny, ny, -nx};
  }
  Frame frame_at(double x, double y) const { return frame_of(support(x, y).slope); }
  double penetration(double x, double y) const {
    Support sp = support(x, y);
    return (sp.h - y) * frame_of(sp.slope).ny;
  }
  double psi(double x, double y, double ux, double uy) const {
    Support sp = support(x, y);
    Frame f = frame_of(sp.slope);
    double d = (sp.h - y) * f.ny;
    double d_dot = -(f.nx * ux + f.ny * uy);
    return cfg.k * d + std::min(cfg.c * d_dot, 0.0);
  }
  Contact force(double x, double y, double ux, double uy, double ax, double ay) const {
    if (mode == PIVOT) return pivot_force(x, y, ux, uy);
    Contact c;
    Support sp = support(x, y);
    Frame f = frame_of(sp.slope);
    c.frame = f;
    double d = (sp.h - y) * f.ny;
    double trial = cfg.k * d - cfg.c * (f.nx * ux + f.ny * uy);
    double f_n = (d > 0.0 && trial > 0.0) ? trial : 0.0;
    double s = f.tx * (x - ax) + f.ty * (y - ay);
    double f_t_trial = -cfg.kt * s - cfg.ct * (f.tx * ux + f.ty * uy);
    double cap = cfg.mu * f_n;
    bool sliding = std::fabs(f_t_trial) > cap;
    double f_t = sliding ? std::copysign(cap, f_t_trial) : f_t_trial;
    c.fx = f_n * f.nx + f_t * f.tx;
    c.fy = f_n * f.ny + f_t * f.ty;
    c.normal = f_n;
    c.tangential = f_t;
    c.penetration = d;
    c.normal_trial = trial;
    c.tangential_trial = f_t_trial;
    c.sliding = sliding;
    return c;
  }

  // PIVOT: the massless foot a strut from P (the support's end) to the ankle A. Along it
  // f_a = max(0, k (L0 - L) - c L_dot), across it -tau / L (the ankle torque tau's
  // reaction), F = f_a e + (-tau / L) e_perp with e = (A - P) / L, e_perp = (-e_y, e_x).
  double pivot[2] = {0, 0}, pivot_length = 0, pivot_angle = 0, pivot_turn = 0, pivot_tau = 0;
  double pivot_normal[2] = {0, 1};

  Contact pivot_force(double x, double y, double ux, double uy) const {
    Contact c;
    double rx = x - pivot[0], ry = y - pivot[1];
    double L = std::hypot(rx, ry);
    double ex = rx / L, ey = ry / L, px = -ey, py = ex;
    double trial = cfg.k * (pivot_length - L) - cfg.c * (ex * ux + ey * uy);
    double f_a = trial > 0.0 ? trial : 0.0, f_p = -pivot_tau / L;
    c.fx = f_a * ex + f_p * px;
    c.fy = f_a * ey + f_p * py;
    double nx = pivot_normal[0], ny = pivot_normal[1];
    c.frame = Frame{nx, ny, ny, -nx};
    c.normal = c.fx * nx + c.fy * ny;
    c.tangential = c.fx * ny - c.fy * nx;
    c.penetration = pivot_length - L;
    c.normal_trial = trial;
    c.tangential_trial = c.tangential;
    c.pivot = true; c.pushing = trial > 0.0;
    c.ex = ex; c.ey = ey; c.length = L; c.u_cross = px * ux + py * uy; c.tau = pivot_tau;
    return c;
  }
  // -dF/dp = k e e^T - (tau/L^2 - c u.e_perp/L) e e_perp^T - (f_a/L) e_perp e_perp^T
  //          - (tau/L^2) e_perp e^T, -dF/du = c e e^T (the axial terms only while pushing)
  Linearization pivot_linearize(const Contact& ct) const {
    Linearization L;
    double e[2] = {ct.ex, ct.ey}, p[2] = {-ct.ey, ct.ex};
    double len = ct.length, w = ct.tau / (len * len);
    double k = ct.pushing ? cfg.k : 0.0, c = ct.pushing ? cfg.c : 0.0;
    double f_a = ct.pushing ? ct.normal_trial : 0.0;
    double a = w - c * ct.u_cross / len, b = f_a / len;
    L.f[0] = ct.fx; L.f[1] = ct.fy;
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) {
        L.k[i][j] = k * e[i] * e[j] - a * e[i] * p[j] - b * p[i] * p[j] - w * p[i] * e[j];
        L.c[i][j] = c * e[i] * e[j];
      }
    }
    return L;
  }
  // FLAT -> PIVOT when the ankle torque leaves the support's window
  // [-N behind, N ahead]: about the support's front end (the foot turning clockwise) or
  // its rear end (counter-clockwise)
  void maybe_pivot(double tau) {
    if (mode != LOADED || !has_contact) return;
    double n = contact.normal;
    Support sp = support(foot[0], foot[1]);
    double turn = 0.0, arm = 0.0;
    if (tau > sp.ahead * n + 1e-9) { turn = -1.0; arm = sp.ahead; }
    else if (tau < -sp.behind * n - 1e-9) { turn = 1.0; arm = -sp.behind; }
    if (turn == 0.0) return;
    Frame f = frame_of(sp.slope);
    pivot[0] = foot[0] + arm * f.tx;
    pivot[1] = sp.h + arm * f.ty;
    pivot_normal[0] = f.nx; pivot_normal[1] = f.ny;
    pivot_length = std::hypot(foot[0] - pivot[0], foot[1] - pivot[1]);
    pivot_angle = std::atan2(foot[1] - pivot[1], foot[0] - pivot[0]);
    pivot_turn = turn; pivot_tau = tau;
    mode = PIVOT;
    contact = pivot_force(foot[0], foot[1], vel[0], vel[1]);
  }
  // After a pivoting step: P held by friction, or dragged along the surface when the force
  // at P leaves the cone |F.t| <= mu F.n: to where the strut's axial force puts it back on
  // the cone's edge, f_a* = f_p (s mu e_perp.n - e_perp.t) / (e.t - s mu e.n) (s: the side),
  // the strut k (L0 - L') = k (L0 - L) - (f_a - f_a*). Returns true when P moved (the
  // distance added to the stance's slip).
  bool pivot_drag(const double* p, const double* u) {
    Contact c = pivot_force(p[0], p[1], u[0], u[1]);
    double mu = cfg.mu, nx = pivot_normal[0], ny = pivot_normal[1], tx = ny, ty = -nx;
    if (!(c.normal > 0.0) || std::fabs(c.tangential) <= mu * c.normal || !c.pushing)
      return false;
    double side = c.tangential > 0.0 ? 1.0 : -1.0;
    double qx = -c.ey, qy = c.ex, f_p = -c.tau / c.length;
    double et = c.ex * tx + c.ey * ty, en = c.ex * nx + c.ey * ny;
    double den = et - side * mu * en;
    if (std::fabs(den) < 1e-12 || std::fabs(et) < 1e-12) return false;
    double target = f_p * (side * mu * (qx * nx + qy * ny) - (qx * tx + qy * ty)) / den;
    double shed = c.normal_trial - std::max(target, 0.0);
    if (!(shed > 0.0)) return false;
    // |A - P - d t| = L + shed / k, the root nearer to P
    double rt = c.length * et, grown = c.length + shed / cfg.k;
    double d = rt - std::copysign(std::sqrt(rt * rt + grown * grown - c.length * c.length), rt);
    pivot[0] += d * tx; pivot[1] += d * ty;
    slip += std::fabs(d);
    return true;
  }
  // the foot's rotation about P since the switch [rad]
  double pivot_rotation(const double* p) const {
    return wrap_angle(std::atan2(p[1] - pivot[1], p[0] - pivot[0]) - pivot_angle);
  }
  // PIVOT's events: back flat (turned back past the switch), lift-off (the strut longer
  // than at rest by the lift-off clearance, the ankle above the surface at P: a foot hanging
  // over an edge stays on it, turning, until it has tipped)
  double pivot_event(int kind, const double* p) const {
    if (kind == EVENT_FLAT) return -pivot_turn * pivot_rotation(p);
    double rx = p[0] - pivot[0], ry = p[1] - pivot[1];
    double above = rx * pivot_normal[0] + ry * pivot_normal[1];
    return std::min(std::hypot(rx, ry) - pivot_length - cfg.lift_off, above);
  }
  void pivot_in(const PhState* st) {
    pivot[0] = st->pivot[0]; pivot[1] = st->pivot[1];
    pivot_normal[0] = st->pivot_normal[0]; pivot_normal[1] = st->pivot_normal[1];
    pivot_length = st->pivot_length; pivot_angle = st->pivot_angle;
    pivot_turn = st->pivot_turn; pivot_tau = st->pivot_tau;
  }
  void pivot_out(PhState* st) const {
    st->pivot[0] = pivot[0]; st->pivot[1] = pivot[1];
    st->pivot_normal[0] = pivot_normal[0]; st->pivot_normal[1] = pivot_normal[1];
    st->pivot_length = pivot_length; st->pivot_angle = pivot_angle;
    st->pivot_turn = pivot_turn; st->pivot_tau = pivot_tau;
  }
  // at a step's start: enter PIVOT, or take the step's ankle torque in it
  void pivot_hook(double tau) {
    if (mode == PIVOT) {
      pivot_tau = tau;
      contact = pivot_force(foot[0], foot[1], vel[0], vel[1]);
    } else {
      maybe_pivot(tau);
    }
  }
  Linearization linearize(const Contact& ct, double slide_sign) const {
    if (ct.pivot) return pivot_linearize(ct);
    Linearization L;
    const Frame& f = ct.frame;
    double f_n = ct.normal_trial;
    if (slide_sign == 0.0) {
      double f_t = ct.tangential_trial;
      L.f[0] = f_n * f.nx + f_t * f.tx;
      L.f[1] = f_n * f.ny + f_t * f.ty;
      double k = cfg.k, kt = cfg.kt, c = cfg.c, c_t = cfg.ct;
      double kxy = (k - kt) * f.nx * f.ny, cxy = (c - c_t) * f.nx * f.ny;
      L.k[0][0] = k * f.nx * f.nx + kt * f.tx * f.tx; L.k[0][1] = kxy;
      L.k[1][0] = kxy; L.k[1][1] = k * f.ny * f.ny + kt * f.ty * f.ty;
      L.c[0][0] = c * f.nx * f.nx + c_t * f.tx * f.tx; L.c[0][1] = cxy;
      L.c[1][0] = cxy; L.c[1][1] = c * f.ny * f.ny + c_t * f.ty * f.ty;
      return L;
    }
    double ax = f.nx + slide_sign * cfg.mu * f.tx, ay = f.ny + slide_sign * cfg.mu * f.ty;
    L.f[0] = f_n * ax; L.f[1] = f_n * ay;
    double k = cfg.k, c = cfg.c;
    L.k[0][0] = k * (ax * f.nx); L.k[0][1] = k * (ax * f.ny);
    L.k[1][0] = k * (ay * f.nx); L.k[1][1] = k * (ay * f.ny);
    L.c[0][0] = c * (ax * f.nx); L.c[0][1] = c * (ax * f.ny);
    L.c[1][0] = c * (ay * f.nx); L.c[1][1] = c * (ay * f.ny);
    return L;
  }
  void dragged_anchor(double x, double y, double& ax, double& ay, double normal) const {
    Frame f = frame_at(x, y);
    double s = f.tx * (x - ax) + f.ty * (y - ay);
    double s_cap = cfg.mu * std::max(normal, 0.0) / cfg.kt;
    if (std::fabs(s) <= s_cap) return;
    double shift = s - std::copysign(s_cap, s);
    ax = ax + shift * f.tx;
    ay = ay + shift * f.ty;
  }

  // ---- integrators ------------------------------------------------------------------
  Vec iq = Vec::Zero(6), iv = Vec::Zero(5), ikd = Vec::Zero(5), ikp = Vec::Zero(5),
      itau = Vec::Zero(5), ig1 = Vec::Zero(5), tmp = Vec::Zero(5), dv = Vec::Zero(5),
      dq = Vec::Zero(5);
  bool iflight = true, idense = false;
  Eigen::Matrix<double, 5, 5> mass, damping, stiffness;
  Eigen::Matrix<double, 5, 1> f0;

  bool explicit_euler() const { return cfg.integrator == INTEGRATOR_EULER; }

  // ---- external force ---------------------------------------------------------------
  // An external force (world axes, N) at a point of a body (joint frame coordinates, m),
  // as the generalized force J^T F of that point's Jacobian: with Pinocchio's joint
  // Jacobian in LOCAL_WORLD_ALIGNED (the joint origin's velocity and the angular velocity,
  // world axes), v_p = v_o + omega x r, r = R p, so tau = J_lin^T F + J_ang^T (r x F).
  int push_joint = 0;
  double push_point[2] = {0, 0}, push_force[2] = {0, 0}, push_world[2] = {0, 0};
  Eigen::Matrix<double, 6, 5> push_jacobian;

  void push_generalized(const Vec& q, int joint, const double* point, const double* f,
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

  void prepare(const Vec& q, const Vec& v, const Law& law, const Linearization* lin) {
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

  void advance(double step, Vec& q_out, Vec& v_out) {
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

  // ---- flight invariants ------------------------------------------------------------
  double inv_t0 = 0, inv_com0[2] = {0, 0}, inv_vcom0[2] = {0, 0}, inv_mu = 0;
  // a push's share of the invariants over one step: COG acceleration F / m and the rate
  // of mu_G, (p - c) x F (zero but within a pushed flight step)
  double inv_acc[2] = {0, 0}, inv_mudot = 0;

  void inv_start(double t0, const Vec& q0, const Vec& v0) {
    const auto& ag = pinocchio::ccrba(work, data_inv, q0, v0);
    inv_t0 = t0;
    inv_com0[0] = data_inv.com[0][0]; inv_com0[1] = data_inv.com[0][1];
    Eigen::Matrix<double, 6, 1> momentum = ag * v0;
    inv_vcom0[0] = momentum[0] / cfg.mass;
    inv_vcom0[1] = momentum[1] / cfg.mass;
    inv_mu = momentum[5];
    inv_acc[0] = inv_acc[1] = inv_mudot = 0.0;
  }
  void inv_project(double at, Vec& qp, Vec& vp) {
    double tau = at - inv_t0;
    const auto& ag = pinocchio::ccrba(work, data_inv, qp, vp);
    double px = data_inv.hg.linear()[0], py = data_inv.hg.linear()[1];
    double mu = data_inv.hg.angular()[2];
    double m = cfg.mass, gx = cfg.gravity[0] + inv_acc[0], gy = cfg.gravity[1] + inv_acc[1];
    double vx0 = inv_vcom0[0], vy0 = inv_vcom0[1];
    double r0 = m * (vx0 + gx * tau) - px;
    double r1 = m * (vy0 + gy * tau) - py;
    double r2 = inv_mu + inv_mudot * tau - mu;
    double a = ag(0, 0), b = ag(0, 1), c = ag(0, 2);
    double d = ag(1, 0), e = ag(1, 1), f = ag(1, 2);
    double g = ag(5, 0), h = ag(5, 1), i = ag(5, 2);
    double co0 = e * i - f * h, co1 = f * g - d * i, co2 = d * h - e * g;
    double det = a * co0 + b * co1 + c * co2;
    double x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det;
    double x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det;
    double x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det;
    double com_x = data_inv.com[0][0], com_y = data_inv.com[0][1];
    vp[0] += x0; vp[1] += x1; vp[2] += x2;
    qp[0] += inv_com0[0] + (vx0 + 0.5 * gx * tau) * tau - com_x;
    qp[1] += inv_com0[1] + (vy0 + 0.5 * gy * tau) * tau - com_y;
  }

  // ---- the run's state --------------------------------------------------------------
  double t = 0;
  Vec q = Vec::Zero(6), v = Vec::Zero(5);
  int mode = FLIGHT;
  double anchor[2] = {0, 0}, slip = 0, step_start_x = 0, last_zmp = NAN;
  double foot[2] = {0, 0}, vel[2] = {0, 0};
  bool has_contact = false;
  Contact contact;
  int64_t steps = 0;
  int event_kind = EVENT_NONE; double event_t = 0, event_foot[2] = {0, 0};
  int failure = FAILURE_NONE; double failure_value[3] = {0, 0, 0};
  double command_time = 0, due_at = 0;
  bool fresh = true, recorded = false;
  Command cmd;

  static void foot_state(const Vec& qs, const Vec& vs, double* p, double* u) {
    double c = qs[2], s = qs[3];
    p[0] = qs[0]; p[1] = qs[1];
    u[0] = c * vs[0] - s * vs[1];
    u[1] = s * vs[0] + c * vs[1];
  }

  // ---- commands ---------------------------------------------------------------------
  const PhSource* src = nullptr;

  Command command_at() const {  // CommandSchedule.command at the current state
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

  Command command_held() const {  // one JointCommand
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

  Command command_now() const {
    return src->kind == SOURCE_SCHEDULE ? command_at() : command_held();
  }

  // ---- the actuator law -------------------------------------------------------------
  // PD + feed-forward with the references interpolated over `elapsed`, the ankle dropped
  // in flight and clipped to the ZMP window (or bounds) in stance, knee and hip saturated
  // by the drive's torque-speed line: |tau| <= effort (1 - w / w_max) clamped to [0, 1] in
  // the driving direction (tau and the joint rate w of one sign), |tau| <= effort when
  // braking. A clipped or saturated torque is a constant over the step (no PD terms in the
  // implicit solve).
  Law actuator_law(const Command& c, double elapsed) const {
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

  // ---- failure criteria: a code, its numbers in failure_value ----------------------
  // True when the COG is surely more than `min` above the terrain under it: the cheap COG
  // (within 1e-9 m of Pinocchio's, its measured error being < 1e-12 m) at least 1 mm more
  // than `min` above a piece of the terrain that holds every abscissa within 1e-9 m of it.
  // False: Pinocchio's COG decides (near the threshold, over an edge, a callback terrain).
  bool cog_surely_above(double min) const {
    const PlanarCog& cog = pm->cog;
    const Terrain& ground = terrain();
    if (!(cog.error < 1e-12) || ground.fn_height != nullptr) return false;
    double x, y;
    cog.at(q.data(), x, y);
    const double near = 1e-9;
    if (ground.piece(x - near) != ground.piece(x + near)) return false;
    double highest = std::max(ground.height(x - near), ground.height(x + near));
    return y - near - highest > min + 1e-3;
  }
  int check(const double* torque) {
    double q0 = q[0], q1 = q[1], c1 = q[2], s1 = q[3], q4 = q[4], q5 = q[5];
    double speed = 0.0;
    for (int i = 0; i < 5; ++i) speed = std::max(speed, std::fabs(v[i]));
    failure_value[0] = failure_value[1] = failure_value[2] = 0.0;
    if (!(std::isfinite(q0 + q1 + c1 + s1 + q4 + q5) && speed < cfg.diverged)) {
      failure_value[0] = speed;
      return FAILURE_DIVERGED;
    }
    if (!std::isnan(cfg.min_cog) && !cog_surely_above(cfg.min_cog)) {
      const auto& com = pinocchio::centerOfMass(work, data, q);
      double height = com[1] - terrain().height(com[0]);
      if (height < cfg.min_cog) { failure_value[0] = height; return FAILURE_LOW_COG; }
    }
    if (!std::isnan(cfg.max_tilt)) {
      double theta3 = std::atan2(s1, c1) + q4 + q5;
      double tilt = std::fabs(wrap_angle(theta3 - 0.5 * kPi));
      if (tilt > cfg.max_tilt) { failure_value[0] = tilt; return FAILURE_TILT; }
    }
    if (!has_contact) return FAILURE_NONE;
    double depth = contact.penetration, normal = contact.normal;
    if (!std::isnan(cfg.max_pen) && depth > cfg.max_pen) {
      failure_value[0] = depth;
      return FAILURE_PENETRATION;
    }
    if (mode == PIVOT) {
      double turned = pivot_rotation(foot);
      if (!std::isnan(cfg.max_tip) && std::fabs(turned) > cfg.max_tip) {
        failure_value[0] = turned; failure_value[1] = pivot[0]; failure_value[2] = pivot[1];
        return FAILURE_ROLLED;
      }
    } else if (!std::isnan(cfg.zmp_tol)) {
      double tau_a = torque[2], toe = cfg.toe, heel = cfg.heel, tol = cfg.zmp_tol;
      if (tau_a > (toe + tol) * normal + 1e-9 || tau_a < -(heel + tol) * normal - 1e-9) {
        failure_value[0] = tau_a; failure_value[1] = normal;
        return FAILURE_TIPPED;
      }
    }
    if (!std::isnan(cfg.max_slip) && slip > cfg.max_slip) {
      failure_value[0] = slip;
      return FAILURE_SLIPPED;
    }
    return FAILURE_NONE;
  }

  // ---- events -----------------------------------------------------------------------
  double event_value(int kind, const double* p, const double* u) const {
    if (mode == PIVOT) return pivot_event(kind, p);
    if (kind == EVENT_TOUCHDOWN) return penetration(p[0], p[1]);
    if (kind == EVENT_TAKEOFF) return -penetration(p[0], p[1]) - cfg.lift_off;
    if (kind == EVENT_RELOAD) return psi(p[0], p[1], u[0], u[1]);
    return -psi(p[0], p[1], u[0], u[1]);  // unload
  }

  int pending_events(const double* p, const double* u, bool clip_events, int* out) const {
    int kinds[2], nk = 0, n = 0;
    if (mode == FLIGHT) { kinds[nk++] = EVENT_TOUCHDOWN; }
    else if (mode == LOADED) { kinds[nk++] = EVENT_UNLOAD; }
    else if (mode == PIVOT) { kinds[nk++] = EVENT_TAKEOFF; kinds[nk++] = EVENT_FLAT; }
    else { kinds[nk++] = EVENT_TAKEOFF; kinds[nk++] = EVENT_RELOAD; }
    for (int j = 0; j < nk; ++j) {
      int kind = kinds[j];
      bool phase = kind == EVENT_TOUCHDOWN || kind == EVENT_TAKEOFF;
      if ((clip_events || phase) && event_value(kind, p, u) > 0.0) out[n++] = kind;
    }
    return n;
  }

  Vec sq = Vec::Zero(6), sv = Vec::Zero(5);

  void adv(double s, double t0, bool project, Vec& qs, Vec& vs) {
    advance(s, qs, vs);
    if (project) inv_project(t0 + s, qs, vs);
  }

  // Illinois on the step length; false with error set when there is no sign change
  bool locate(int kind, double upper, double f_lo, double f_hi, double t0, bool project,
              double& root) {
    double lo = 0.0, hi = upper, tol = cfg.event_tol;
    if (!(std::isfinite(f_lo) && std::isfinite(f_hi)) || f_lo > 0.0 || f_hi <= 0.0) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "event location: no sign change over the step (f(0) = %.3g, f(%.3g s) = %.3g)",
                    f_lo, upper, f_hi);
      error = buf;
      return false;
    }
    int last = 0;
    for (int it = 0; it < 60; ++it) {
      if (hi - lo <= tol) break;
      double mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
      if (!(lo < mid && mid < hi)) mid = 0.5 * (lo + hi);
      adv(mid, t0, project, sq, sv);
      double p[2], u[2];
      foot_state(sq, sv, p, u);
      double f_mid = event_value(kind, p, u);
      if (f_mid > 0.0) {
        hi = mid; f_hi = f_mid;
        if (last == 1) f_lo *= 0.5;
        last = 1;
      } else {
        lo = mid; f_lo = f_mid;
        if (last == -1) f_hi *= 0.5;
        last = -1;
      }
    }
    root = hi;
    return true;
  }

  void change_mode(int ev) {
    if (ev == EVENT_UNLOAD) { mode = UNLOADED; return; }
    if (ev == EVENT_FLAT) { mode = LOADED; anchor[0] = foot[0]; anchor[1] = foot[1]; return; }
    if (ev == EVENT_TAKEOFF) {
      mode = FLIGHT; has_contact = false; last_zmp = NAN;
      event_kind = EVENT_TAKEOFF; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
      if (cfg.projection) inv_start(t, q, v);
      return;
    }
    anchor[0] = foot[0]; anchor[1] = foot[1];  // the stick point: where the foot meets it
    if (ev == EVENT_RELOAD) { mode = LOADED; return; }
    // the ground before (in flight) and after the touch-down (stance: the sole's reach)
    double before = support(step_start_x, foot[1]).h;
    mode = LOADED;
    double depth = penetration(foot[0], foot[1]);
    double jump = std::fabs(support(foot[0], foot[1]).h - before);
    if (!explicit_euler() && depth > cfg.riser_depth && jump > 0.0) {
      failure = FAILURE_RISER; failure_value[0] = foot[0]; failure_value[1] = depth;
    }
    slip = 0.0;
    event_kind = EVENT_TOUCHDOWN; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
  }

  Vec q1 = Vec::Zero(6), v1 = Vec::Zero(5);

  // One step of `step` or up to the first mode change; false on an error.
  bool substep(const Law& law, double step, bool clip_events, double& used, int& event) {
    step_start_x = q[0];
    if (has_contact) pivot_hook(law.torque[2]);
    bool loaded = (mode == LOADED || mode == PIVOT) && has_contact;
    Linearization lin;
    if (loaded) lin = linearize(contact, 0.0);
    prepare(q, v, law, loaded ? &lin : nullptr);
    // an external force changes the flight's invariants: they restart at each pushed
    // step's start with the push's share, and again at its end
    bool project = mode == FLIGHT && cfg.projection;
    if (project && push_joint > 0) {
      inv_start(t, q, v);
      double m = cfg.mass;
      inv_acc[0] = push_force[0] / m; inv_acc[1] = push_force[1] / m;
      double cx = data_inv.com[0][0], cy = data_inv.com[0][1];
      inv_mudot = (push_world[0] - cx) * push_force[1] - (push_world[1] - cy) * push_force[0];
    }
    double t0 = t;
    adv(step, t0, project, q1, v1);
    double p1[2], u1[2];
    foot_state(q1, v1, p1, u1);
    int events[2];
    int ne = pending_events(p1, u1, clip_events, events);
    bool have_end = false;
    Contact end;
    if (loaded && ne == 0) {
      end = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
      have_end = true;
      if (mode == PIVOT && pivot_drag(p1, u1)) end = pivot_force(p1[0], p1[1], u1[0], u1[1]);
      if (end.sliding) {
        // stick failed over this step: redo it sliding, the friction at its cap
        double sign = std::copysign(1.0, end.tangential_trial);
        Linearization slide = linearize(contact, sign);
        prepare(q, v, law, &slide);
        advance(step, q1, v1);
        foot_state(q1, v1, p1, u1);
        ne = pending_events(p1, u1, clip_events, events);
        have_end = false;
        if (ne == 0) {
          double normal = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]).normal_trial;
          double ax = anchor[0], ay = anchor[1];
          dragged_anchor(p1[0], p1[1], ax, ay, normal);
          slip += std::hypot(ax - anchor[0], ay - anchor[1]);
          anchor[0] = ax; anchor[1] = ay;
          end = force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
          have_end = true;
        }
      }
    }
    event = ne ? events[0] : EVENT_NONE;
    if (ne && !explicit_euler()) {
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
    }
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
  bool step_once(const Command& c, const Law& law, double t_end) {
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

  // ---- state in and out ---------------------------------------------------------------
  void load_state(const PhState* st) {
    t = st->t;
    for (int i = 0; i < 6; ++i) q[i] = st->q[i];
    for (int i = 0; i < 5; ++i) v[i] = st->v[i];
    mode = st->mode;
    anchor[0] = st->anchor[0]; anchor[1] = st->anchor[1];
    slip = st->slip; step_start_x = st->step_start_x; last_zmp = st->last_zmp;
    inv_t0 = st->inv_t0;
    inv_com0[0] = st->inv_com0[0]; inv_com0[1] = st->inv_com0[1];
    inv_vcom0[0] = st->inv_vcom0[0]; inv_vcom0[1] = st->inv_vcom0[1];
    inv_mu = st->inv_mu;
    command_time = st->command_time; due_at = st->due_at;
    steps = st->steps;
    fresh = st->fresh != 0; recorded = st->recorded != 0;
    push_joint = st->push_joint;
    push_point[0] = st->push_point[0]; push_point[1] = st->push_point[1];
    push_force[0] = st->push_force[0]; push_force[1] = st->push_force[1];
    pivot_in(st);
    foot_state(q, v, foot, vel);
    has_contact = mode != FLIGHT;
    if (has_contact) contact = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
    event_kind = EVENT_NONE; failure = FAILURE_NONE;
  }
  void store_state(PhState* st) const {
    st->t = t;
    for (int i = 0; i < 6; ++i) st->q[i] = q[i];
    for (int i = 0; i < 5; ++i) st->v[i] = v[i];
    st->mode = mode;
    st->anchor[0] = anchor[0]; st->anchor[1] = anchor[1];
    st->slip = slip; st->step_start_x = step_start_x; st->last_zmp = last_zmp;
    st->inv_t0 = inv_t0;
    st->inv_com0[0] = inv_com0[0]; st->inv_com0[1] = inv_com0[1];
    st->inv_vcom0[0] = inv_vcom0[0]; st->inv_vcom0[1] = inv_vcom0[1];
    st->inv_mu = inv_mu;
    st->command_time = command_time; st->due_at = due_at;
    st->force[0] = has_contact ? contact.fx : 0.0;
    st->force[1] = has_contact ? contact.fy : 0.0;
    pivot_out(st);
    st->steps = steps;
    st->event_kind = event_kind; st->event_t = event_t;
    st->event_foot[0] = event_foot[0]; st->event_foot[1] = event_foot[1];
    st->failure = failure;
    for (int i = 0; i < 3; ++i) st->failure_value[i] = failure_value[i];
    st->fresh = fresh ? 1 : 0; st->recorded = recorded ? 1 : 0;
  }

  // The initial mode from the state (the stick point at the foot).
  void start(PhState* st) {
    t = st->t;
    for (int i = 0; i < 6; ++i) q[i] = st->q[i];
    for (int i = 0; i < 5; ++i) v[i] = st->v[i];
    step_start_x = q[0];
    anchor[0] = q[0]; anchor[1] = q[1];
    slip = 0.0; last_zmp = NAN; steps = 0; command_time = t; due_at = t;
    foot_state(q, v, foot, vel);
    mode = LOADED;  // a foot that starts in the ground stands (the sole's stance reach)
    Contact c = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
    double depth = c.penetration, trial = c.normal_trial;
    if (depth < 0.0 || (depth == 0.0 && trial < 0.0)) mode = FLIGHT;
    else mode = trial >= 0.0 ? LOADED : UNLOADED;
    has_contact = mode != FLIGHT;
    contact = c;
    inv_t0 = 0; inv_com0[0] = inv_com0[1] = inv_vcom0[0] = inv_vcom0[1] = inv_mu = 0;
    if (mode == FLIGHT && cfg.projection) inv_start(t, q, v);
    event_kind = EVENT_NONE; failure = FAILURE_NONE;
    fresh = true; recorded = false;
    store_state(st);
    st->log_size = 0;
  }

  // ---- the loop ---------------------------------------------------------------------
  int run(PhState* st, const PhSource* source, const PhLog* log, double t_end) {
    src = source;
    load_state(st);
    int64_t size = st->log_size;
    const double tol = cfg.event_tol;
    const bool schedule = src->kind == SOURCE_SCHEDULE;
    const double limit = schedule ? src->valid_until : kInf;
    const double period = cfg.control_period;
    const bool periodic = !std::isnan(period);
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
    int code = R_END;
    try {
      while (true) {
        Law law;
        if (!recorded) {
          if (schedule && t >= limit) { code = R_EXPIRED; break; }
          if (size >= st->log_limit) { code = R_BUFFER; break; }
          if (fresh) {
            cmd = command_now();
            command_time = t;
            due_at = periodic ? t + period : t;
            fresh = false;
          } else if (!periodic || t >= due_at - tol) {
            // a control instant: a held command goes back to Python, a schedule is
            // evaluated here
            if (!schedule) { code = R_CONTROL; break; }
            cmd = command_at();
            command_time = t;
            due_at = periodic ? t + period : t;
          }
          law = actuator_law(cmd, t - command_time);
          double fx = has_contact ? contact.fx : 0.0, fy = has_contact ? contact.fy : 0.0;
          bool zmp_ok = has_contact && fy > 0.0;
          double zmp = zmp_ok ? law.torque[2] / fy : NAN;
          log_t[size] = t;
          for (int i = 0; i < 6; ++i) log_q[6 * size + i] = q[i];
          for (int i = 0; i < 5; ++i) log_v[5 * size + i] = v[i];
          for (int i = 0; i < 5; ++i) log_tau[5 * size + i] = law.torque[i];
          log_phase[size] = mode != FLIGHT ? 1 : 0;
          log_foot[2 * size] = foot[0]; log_foot[2 * size + 1] = foot[1];
          log_grf[2 * size] = fx; log_grf[2 * size + 1] = fy;
          log_zmp[size] = zmp_ok ? zmp : 0.0;
          log_zmp_valid[size] = zmp_ok ? 1 : 0;
          for (int j = 0; j < 3; ++j) log_saturated[3 * size + j] = law.saturated[j] ? 1 : 0;
          ++size;
          recorded = true;
          last_zmp = zmp;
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
};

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

PH_API int ph_abi_version() { return kAbiVersion; }
#ifndef PINHOP_SOURCE_HASH
#define PINHOP_SOURCE_HASH "unknown"
#endif
PH_API const char* ph_source_hash() { return PINHOP_SOURCE_HASH; }

// The boundary as compiled: field i of the generated table (0 past the end).
PH_API int ph_field(int i, const char** structure, const char** name, long* offset,
                    const char** type, int* count) {
  if (i < 0 || i >= kPhFieldCount) return 0;
  const PhFieldInfo& f = kPhFields[i];
  *structure = f.structure; *name = f.name; *offset = f.offset; *type = f.type;
  *count = f.count;
  return 1;
}
PH_API int ph_struct(int i, const char** name, long* size) {
  if (i < 0 || i >= kPhStructCount) return 0;
  *name = kPhStructs[i].name;
  *size = kPhStructs[i].size;
  return 1;
}
// Enum i of the generated table as compiled (0 past the end).
PH_API int ph_enum(int i, const char** name, int* value) {
  if (i < 0 || i >= kPhEnumCount) return 0;
  *name = kPhEnums[i].name;
  *value = kPhEnums[i].value;
  return 1;
}

// joints: 3 entries of (parent, type: 0 planar / 1 revolute Z); placements: 3 x 12 (R
// row-major, p); inertias: 3 x 13 (mass, lever 3, I 3 x 3 row-major); gravity: 3 (linear);
// terrain: n pieces (edges n - 1, then ref, base, slope n each).
PH_API void* ph_model_new(const int* joints, const double* placements, const double* inertias,
                          const double* gravity, int n_pieces, const double* edges,
                          const double* ref, const double* base, const double* slope) {
  try {
    Model model;
    for (int j = 0; j < 3; ++j) {
      int parent = joints[2 * j], type = joints[2 * j + 1];
      const double* pl = placements + 12 * j;
      Eigen::Matrix3d R;
      R << pl[0], pl[1], pl[2], pl[3], pl[4], pl[5], pl[6], pl[7], pl[8];
      pinocchio::SE3 placement(R, Eigen::Vector3d(pl[9], pl[10], pl[11]));
      pinocchio::JointIndex id;
      std::string name = "joint" + std::to_string(j + 1);
      if (type == 0) id = model.addJoint(parent, pinocchio::JointModelPlanar(), placement, name);
      else if (type == 1) id = model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
      else return nullptr;
      const double* in = inertias + 13 * j;
      Eigen::Matrix3d I;
      I << in[4], in[5], in[6], in[7], in[8], in[9], in[10], in[11], in[12];
      model.appendBodyToJoint(id, pinocchio::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), I),
                              pinocchio::SE3::Identity());
    }
    model.gravity.linear(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]));
    if (model.nq != 6 || model.nv != 5 || n_pieces < 1) return nullptr;
    PhModel* pm = new PhModel{model, Terrain{}};
    pm->terrain.edges.assign(edges, edges + (n_pieces - 1));
    pm->terrain.ref.assign(ref, ref + n_pieces);
    pm->terrain.base.assign(base, base + n_pieces);
    pm->terrain.slope.assign(slope, slope + n_pieces);
    return pm;
  } catch (...) {
    return nullptr;
  }
}
PH_API void ph_model_free(void* model) { delete static_cast<PhModel*>(model); }

// A terrain given by callbacks instead of its pieces (set once, before any run).
PH_API void ph_model_terrain_callbacks(void* model, TerrainFn height, TerrainFn slope) {
  PhModel* pm = static_cast<PhModel*>(model);
  pm->terrain.fn_height = height;
  pm->terrain.fn_slope = slope;
}

PH_API void* ph_run_new(void* model) {
  try {
    return new PhRun(static_cast<const PhModel*>(model));
  } catch (...) {
    return nullptr;
  }
}
PH_API void ph_run_free(void* run) { delete static_cast<PhRun*>(run); }
PH_API void ph_run_config(void* run, const PhConfig* cfg) {
  static_cast<PhRun*>(run)->cfg = *cfg;
}
PH_API const char* ph_error(void* run) { return static_cast<PhRun*>(run)->error.c_str(); }

// The initial mode and invariants of a run from state->t, q, v.
PH_API void ph_start(void* run, PhState* state) { static_cast<PhRun*>(run)->start(state); }

// Step from `state` until something needs Python (see the R_* codes in layout.py).
PH_API int ph_run(void* run, PhState* state, const PhSource* source, const PhLog* log,
                  double t_end) {
  return static_cast<PhRun*>(run)->run(state, source, log, t_end);
}

// ---- primitives, for the oracle tests ---------------------------------------------------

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

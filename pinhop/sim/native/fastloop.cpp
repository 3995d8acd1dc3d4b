// pinhop's compiled inner loop: the simulator of pinhop/sim/simulator.py, step for step.
//
// This file is a port of the Python backend (pinhop.sim.simulator._Run with
// pinhop.sim.integrator.LinearlyImplicitIntegrator, FlightInvariants and locate_root,
// pinhop.sim.ground.GroundModel, and the tabulated commands of
// pinhop.control.interface.CommandSchedule). The same arithmetic in the same order: the
// tests compare both backends state for state. The dynamics are Pinocchio's (aba, crba,
// nonLinearEffects, ccrba, centerOfMass, integrate) through its C++ API, header-only.
//
// The Python side (pinhop/sim/native.py) owns everything discrete and slow: the controller
// (one CommandSchedule per phase), the event list, the failure messages. ph_run() steps
// until something needs it: a touch-down or take-off, the end of the schedule's validity,
// a failure, the end of the run, or a full log buffer.
//
// Plain C ABI over ctypes: arrays of doubles with the layouts of native.py (the indices
// below are mirrored there; ph_abi_version() guards the pair).

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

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

constexpr int kAbiVersion = 3;

// ---- layouts (mirrored in native.py) -------------------------------------------------
// state
enum {
  S_T = 0, S_Q = 1, S_V = 7, S_MODE = 12, S_ANCHOR = 13, S_SLIP = 15, S_STEP_START_X = 16,
  S_LAST_ZMP = 17, S_INV_T0 = 18, S_INV_COM0 = 19, S_INV_VCOM0 = 21, S_INV_MU = 23,
  S_STEPS = 24, S_EVENT_KIND = 25, S_EVENT_T = 26, S_EVENT_FOOT = 27, S_RISER = 29,
  S_RISER_X = 30, S_RISER_DEPTH = 31, S_LOG_SIZE = 32, S_SIZE = 33
};
// config
enum {
  C_DT_FLIGHT = 0, C_DT_STANCE, C_LIFT_OFF, C_EVENT_TOL, C_RISER_DEPTH, C_DIVERGED,
  C_MIN_COG, C_MAX_TILT, C_ZMP_TOL, C_MAX_SLIP, C_MAX_PEN, C_TOE, C_HEEL, C_K, C_C, C_MU,
  C_KT, C_CT, C_PROJECTION, C_FLOOR /* 5 */, C_MASS = C_FLOOR + 5, C_GX, C_GY, C_SIZE
};
// schedule header
enum {
  SC_START = 0, SC_STEP, SC_DURATION, SC_N, SC_KP /* 3 */, SC_KD = SC_KP + 3,
  SC_HAS_WINDOW = SC_KD + 3, SC_WLO, SC_WHI, SC_HAS_SINK, SC_FX, SC_FY, SC_LEVER_A,
  SC_LEVER_B, SC_VALID_UNTIL /* absolute time */, SC_SIZE
};
// return codes
enum { R_END = 0, R_EVENT = 1, R_EXPIRED = 2, R_FAILED = 3, R_BUFFER = 4, R_RECORDED = 5,
       R_ERROR = -1 };
enum { FLIGHT = 0, LOADED = 1, UNLOADED = 2 };
enum { EV_NONE = -1, EV_TOUCHDOWN = 0, EV_TAKEOFF = 1, EV_UNLOAD = 2, EV_RELOAD = 3 };
constexpr int kTouchdownKind = 0, kTakeoffKind = 1;  // pinhop.sim.log TOUCHDOWN, TAKEOFF

const double kPi = 3.14159265358979323846;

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

struct Terrain {
  std::vector<double> edges, heights;
  double height(double x) const {
    auto it = std::upper_bound(edges.begin(), edges.end(), x);  // bisect_right
    return heights[static_cast<size_t>(it - edges.begin())];
  }
};

struct Frame { double nx, ny, tx, ty; };

struct Contact {  // pinhop.sim.ground.ContactForce
  double fx = 0, fy = 0, normal = 0, tangential = 0, penetration = 0, normal_trial = 0,
         tangential_trial = 0;
  bool sliding = false;
  Frame frame{0, 1, 1, 0};
};

struct Linearization { double f[2]; double k[2][2]; double c[2][2]; };

struct Command { double tau[3], qr[3], vr[3], kp[3], kd[3]; bool window; double wlo, whi; };

struct Law { double torque[5], kp[5], kd[5], rate[5]; };

using Vec = Eigen::VectorXd;

typedef pinocchio::ModelTpl<double, 0, pinocchio::HopperJointCollectionTpl> Model;
typedef pinocchio::DataTpl<double, 0, pinocchio::HopperJointCollectionTpl> Data;

struct Sim {
  Model model;  // armature set per call
  Data data;
  Data data_inv;  // FlightInvariants' own data
  Terrain terrain;
  double cfg[C_SIZE];
  std::string error;

  explicit Sim(const Model& m) : model(m), data(m), data_inv(m) {}

  // ---- ground ------------------------------------------------------------------------
  Frame frame_at(double) const { return Frame{0.0, 1.0, 1.0, 0.0}; }  // flat parts only
  double penetration(double x, double y) const {
    Frame f = frame_at(x);
    return (terrain.height(x) - y) * f.ny;
  }
  double psi(double x, double y, double ux, double uy) const {
    Frame f = frame_at(x);
    double d = (terrain.height(x) - y) * f.ny;
    double d_dot = -(f.nx * ux + f.ny * uy);
    return cfg[C_K] * d + std::min(cfg[C_C] * d_dot, 0.0);
  }
  Contact force(double x, double y, double ux, double uy, double ax, double ay) const {
    Contact c;
    Frame f = frame_at(x);
    c.frame = f;
    double d = (terrain.height(x) - y) * f.ny;
    double trial = cfg[C_K] * d - cfg[C_C] * (f.nx * ux + f.ny * uy);
    double f_n = (d > 0.0 && trial > 0.0) ? trial : 0.0;
    double s = f.tx * (x - ax) + f.ty * (y - ay);
    double f_t_trial = -cfg[C_KT] * s - cfg[C_CT] * (f.tx * ux + f.ty * uy);
    double cap = cfg[C_MU] * f_n;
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
  Linearization linearize(const Contact& ct, double slide_sign) const {
    Linearization L;
    const Frame& f = ct.frame;
    double f_n = ct.normal_trial;
    if (slide_sign == 0.0) {
      double f_t = ct.tangential_trial;
      L.f[0] = f_n * f.nx + f_t * f.tx;
      L.f[1] = f_n * f.ny + f_t * f.ty;
      double k = cfg[C_K], kt = cfg[C_KT], c = cfg[C_C], c_t = cfg[C_CT];
      double kxy = (k - kt) * f.nx * f.ny, cxy = (c - c_t) * f.nx * f.ny;
      L.k[0][0] = k * f.nx * f.nx + kt * f.tx * f.tx; L.k[0][1] = kxy;
      L.k[1][0] = kxy; L.k[1][1] = k * f.ny * f.ny + kt * f.ty * f.ty;
      L.c[0][0] = c * f.nx * f.nx + c_t * f.tx * f.tx; L.c[0][1] = cxy;
      L.c[1][0] = cxy; L.c[1][1] = c * f.ny * f.ny + c_t * f.ty * f.ty;
      return L;
    }
    double ax = f.nx + slide_sign * cfg[C_MU] * f.tx, ay = f.ny + slide_sign * cfg[C_MU] * f.ty;
    L.f[0] = f_n * ax; L.f[1] = f_n * ay;
    double k = cfg[C_K], c = cfg[C_C];
    L.k[0][0] = k * (ax * f.nx); L.k[0][1] = k * (ax * f.ny);
    L.k[1][0] = k * (ay * f.nx); L.k[1][1] = k * (ay * f.ny);
    L.c[0][0] = c * (ax * f.nx); L.c[0][1] = c * (ax * f.ny);
    L.c[1][0] = c * (ay * f.nx); L.c[1][1] = c * (ay * f.ny);
    return L;
  }
  void dragged_anchor(double x, double y, double& ax, double& ay, double normal) const {
    Frame f = frame_at(x);
    double s = f.tx * (x - ax) + f.ty * (y - ay);
    double s_cap = cfg[C_MU] * std::max(normal, 0.0) / cfg[C_KT];
    if (std::fabs(s) <= s_cap) return;
    double shift = s - std::copysign(s_cap, s);
    ax = ax + shift * f.tx;
    ay = ay + shift * f.ty;
  }

  // ---- integrator (LinearlyImplicitIntegrator) ----------------------------------------
  Vec iq = Vec::Zero(6), iv = Vec::Zero(5), ikd = Vec::Zero(5), ikp = Vec::Zero(5),
      itau = Vec::Zero(5), ig1 = Vec::Zero(5), tmp = Vec::Zero(5), dv = Vec::Zero(5),
      dq = Vec::Zero(5);
  bool iflight = true, idense = false;
  Eigen::Matrix<double, 5, 5> mass, damping, stiffness;
  Eigen::Matrix<double, 5, 1> f0;

  void prepare(const Vec& q, const Vec& v, const Law& law, const Linearization* lin) {
    iq = q; iv = v; idense = false; iflight = (lin == nullptr);
    for (int i = 0; i < 5; ++i) {
      ikd[i] = law.kd[i]; ikp[i] = law.kp[i]; itau[i] = law.torque[i];
      ig1[i] = law.kp[i] * law.rate[i];
    }
    if (lin == nullptr) return;
    double c = q[2], s = q[3];
    double fx = lin->f[0], fy = lin->f[1];
    itau[0] += c * fx + s * fy;
    itau[1] += c * fy - s * fx;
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
    model.armature.setZero();
    pinocchio::crba(model, data, q);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    mass = data.M;
    const Vec& h = pinocchio::nonLinearEffects(model, data, q, v);
    damping.setZero(); stiffness.setZero();
    for (int i = 0; i < 5; ++i) { damping(i, i) = ikd[i]; stiffness(i, i) = ikp[i]; }
    damping.topLeftCorner<2, 2>() += c_local;
    stiffness.topLeftCorner<2, 2>() += k_local;
    f0 = itau - h;
    idense = true;
  }

  // theta per DOF times the step (flight), or the step itself (stance)
  void advance(double step, Vec& q_out, Vec& v_out) {
    double theta[5];
    if (iflight) {
      for (int i = 0; i < 5; ++i) {
        double ratio = cfg[C_FLOOR + i] / std::max(step * ikd[i], 1e-300);
        theta[i] = (1.0 - std::min(0.5, ratio)) * step;
      }
    } else {
      for (int i = 0; i < 5; ++i) theta[i] = step;
    }
    if (!idense) {
      for (int i = 0; i < 5; ++i) {
        model.armature[i] = theta[i] * (ikd[i] + (0.5 * step) * ikp[i]);
        tmp[i] = itau[i] + theta[i] * ig1[i];
      }
      const Vec& a = pinocchio::aba(model, data, iq, iv, tmp);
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
    pinocchio::integrate(model, iq, dq, q_out);
  }

  // ---- FlightInvariants ---------------------------------------------------------------
  double inv_t0 = 0, inv_com0[2] = {0, 0}, inv_vcom0[2] = {0, 0}, inv_mu = 0;

  void inv_start(double t, const Vec& q, const Vec& v) {
    const auto& ag = pinocchio::ccrba(model, data_inv, q, v);
    inv_t0 = t;
    inv_com0[0] = data_inv.com[0][0]; inv_com0[1] = data_inv.com[0][1];
    Eigen::Matrix<double, 6, 1> momentum = ag * v;
    inv_vcom0[0] = momentum[0] / cfg[C_MASS];
    inv_vcom0[1] = momentum[1] / cfg[C_MASS];
    inv_mu = momentum[5];
  }
  void inv_project(double t, Vec& q, Vec& v) {
    double tau = t - inv_t0;
    const auto& ag = pinocchio::ccrba(model, data_inv, q, v);
    double px = data_inv.hg.linear()[0], py = data_inv.hg.linear()[1];
    double mu = data_inv.hg.angular()[2];
    double m = cfg[C_MASS], gx = cfg[C_GX], gy = cfg[C_GY];
    double vx0 = inv_vcom0[0], vy0 = inv_vcom0[1];
    double r0 = m * (vx0 + gx * tau) - px;
    double r1 = m * (vy0 + gy * tau) - py;
    double r2 = inv_mu - mu;
    double a = ag(0, 0), b = ag(0, 1), c = ag(0, 2);
    double d = ag(1, 0), e = ag(1, 1), f = ag(1, 2);
    double g = ag(5, 0), h = ag(5, 1), i = ag(5, 2);
    double co0 = e * i - f * h, co1 = f * g - d * i, co2 = d * h - e * g;
    double det = a * co0 + b * co1 + c * co2;
    double x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det;
    double x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det;
    double x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det;
    double com_x = data_inv.com[0][0], com_y = data_inv.com[0][1];
    v[0] += x0; v[1] += x1; v[2] += x2;
    q[0] += inv_com0[0] + (vx0 + 0.5 * gx * tau) * tau - com_x;
    q[1] += inv_com0[1] + (vy0 + 0.5 * gy * tau) * tau - com_y;
  }

  // ---- the run (pinhop.sim.simulator._Run) --------------------------------------------
  double t = 0;
  Vec q = Vec::Zero(6), v = Vec::Zero(5);
  int mode = FLIGHT;
  double anchor[2] = {0, 0}, slip = 0, step_start_x = 0, last_zmp = NAN;
  double foot[2] = {0, 0}, vel[2] = {0, 0};
  bool has_contact = false;
  Contact contact;
  long steps = 0;
  int event_kind = -1; double event_t = 0, event_foot[2] = {0, 0};
  bool riser = false; double riser_x = 0, riser_depth = 0;

  static void foot_state(const Vec& q, const Vec& v, double* p, double* u) {
    double c = q[2], s = q[3];
    p[0] = q[0]; p[1] = q[1];
    u[0] = c * v[0] - s * v[1];
    u[1] = s * v[0] + c * v[1];
  }

  // schedule
  const double* sc = nullptr;
  const double* rows = nullptr;

  Command command_at() const {  // CommandSchedule.command at the current state
    Command cmd;
    double tp = t - sc[SC_START];
    long n = static_cast<long>(sc[SC_N]);
    double step = sc[SC_STEP];
    if (tp >= sc[SC_DURATION]) {
      const double* last = rows + 12 * (n - 1);
      for (int j = 0; j < 3; ++j) { cmd.qr[j] = last[j]; cmd.vr[j] = 0.0; cmd.tau[j] = last[9 + j]; }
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
        cmd.qr[j] = h00 * a[j] + h10 * a[3 + j] + h01 * b[j] + h11 * b[3 + j];
        cmd.vr[j] = u * a[6 + j] + w * b[6 + j];
        cmd.tau[j] = u * a[9 + j] + w * b[9 + j];
      }
    }
    if (sc[SC_HAS_SINK] != 0.0) {
      double dx = q[0] - sc[SC_FX], dy = q[1] - sc[SC_FY];
      double a = sc[SC_LEVER_A], b = sc[SC_LEVER_B];
      double theta1 = cmd.qr[0], theta2 = theta1 + cmd.qr[1];
      double s1 = a * std::sin(theta1), c1 = a * std::cos(theta1);
      double s2 = b * std::sin(theta2), c2 = b * std::cos(theta2);
      double j00 = s1, j01 = s1 + s2, j10 = -c1, j11 = -c1 - c2;
      double det = j00 * j11 - j01 * j10;
      if (!(std::fabs(det) < 1e-9)) {
        double d0 = (j11 * -dx - j01 * -dy) / det;
        double d1 = (-j10 * -dx + j00 * -dy) / det;
        double r0 = cmd.qr[0], r1 = cmd.qr[1], r2 = cmd.qr[2];
        cmd.qr[0] = r0 + (-d0 - d1); cmd.qr[1] = r1 + d0; cmd.qr[2] = r2 + d1;
      }
    }
    for (int j = 0; j < 3; ++j) { cmd.kp[j] = sc[SC_KP + j]; cmd.kd[j] = sc[SC_KD + j]; }
    cmd.window = sc[SC_HAS_WINDOW] != 0.0;
    cmd.wlo = sc[SC_WLO]; cmd.whi = sc[SC_WHI];
    return cmd;
  }

  Law actuator_law(const Command& cmd, double elapsed) const {
    double c1 = q[2], s1 = q[3], knee_q = q[4], hip_q = q[5];
    double ankle_v = v[2], knee_v = v[3], hip_v = v[4];
    double kp_a = cmd.kp[0], kp_k = cmd.kp[1], kp_h = cmd.kp[2];
    double kd_a = cmd.kd[0], kd_k = cmd.kd[1], kd_h = cmd.kd[2];
    double qr_a = cmd.qr[0], qr_k = cmd.qr[1], qr_h = cmd.qr[2];
    double vr_a = cmd.vr[0], vr_k = cmd.vr[1], vr_h = cmd.vr[2];
    double ff_a = cmd.tau[0], ff_k = cmd.tau[1], ff_h = cmd.tau[2];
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
      if (cmd.window) {
        double r_y = std::max(has_contact ? contact.fy : 0.0, 0.0);
        ankle = std::min(std::max(raw, cmd.wlo * r_y), cmd.whi * r_y);
      }
      if (ankle != raw) { kp_a = 0.0; kd_a = 0.0; }  // clipped: a constant torque
    }
    return Law{{0, 0, ankle, knee, hip}, {0, 0, kp_a, kp_k, kp_h}, {0, 0, kd_a, kd_k, kd_h},
               {0, 0, r_ankle, r_knee, r_hip}};
  }

  // returns a failure code (0: none); codes mirror native.py's FAILURES
  int check(const double* torque) {
    double q0 = q[0], q1 = q[1], c1 = q[2], s1 = q[3], q4 = q[4], q5 = q[5];
    double speed = 0.0;
    for (int i = 0; i < 5; ++i) speed = std::max(speed, std::fabs(v[i]));
    if (!(std::isfinite(q0 + q1 + c1 + s1 + q4 + q5) && speed < cfg[C_DIVERGED])) return 1;
    if (!std::isnan(cfg[C_MIN_COG])) {
      model.armature.setZero();
      const auto& com = pinocchio::centerOfMass(model, data, q);
      double height = com[1] - terrain.height(com[0]);
      if (height < cfg[C_MIN_COG]) return 2;
    }
    if (!std::isnan(cfg[C_MAX_TILT])) {
      double theta3 = std::atan2(s1, c1) + q4 + q5;
      double tilt = std::fabs(wrap_angle(theta3 - 0.5 * kPi));
      if (tilt > cfg[C_MAX_TILT]) return 3;
    }
    if (!has_contact) return 0;
    double depth = contact.penetration, normal = contact.normal;
    if (!std::isnan(cfg[C_MAX_PEN]) && depth > cfg[C_MAX_PEN]) return 4;
    if (!std::isnan(cfg[C_ZMP_TOL])) {
      double tau_a = torque[2], toe = cfg[C_TOE], heel = cfg[C_HEEL], tol = cfg[C_ZMP_TOL];
      if (tau_a > (toe + tol) * normal + 1e-9 || tau_a < -(heel + tol) * normal - 1e-9) return 5;
    }
    if (!std::isnan(cfg[C_MAX_SLIP]) && slip > cfg[C_MAX_SLIP]) return 6;
    return 0;
  }

  double event_value(int kind, const double* p, const double* u) const {
    if (kind == EV_TOUCHDOWN) return penetration(p[0], p[1]);
    if (kind == EV_TAKEOFF) return -penetration(p[0], p[1]) - cfg[C_LIFT_OFF];
    if (kind == EV_RELOAD) return psi(p[0], p[1], u[0], u[1]);
    return -psi(p[0], p[1], u[0], u[1]);
  }

  int pending_events(const double* p, const double* u, bool clip_events, int* out) const {
    int kinds[2], nk = 0, n = 0;
    if (mode == FLIGHT) { kinds[nk++] = EV_TOUCHDOWN; }
    else if (mode == LOADED) { kinds[nk++] = EV_UNLOAD; }
    else { kinds[nk++] = EV_TAKEOFF; kinds[nk++] = EV_RELOAD; }
    for (int j = 0; j < nk; ++j) {
      int kind = kinds[j];
      bool phase = kind == EV_TOUCHDOWN || kind == EV_TAKEOFF;
      if ((clip_events || phase) && event_value(kind, p, u) > 0.0) out[n++] = kind;
    }
    return n;
  }

  Vec sq = Vec::Zero(6), sv = Vec::Zero(5);

  void adv(double s, double t0, bool project, Vec& qs, Vec& vs) {
    advance(s, qs, vs);
    if (project) inv_project(t0 + s, qs, vs);
  }

  // locate_root (Illinois); false with error set when there is no sign change
  bool locate(int kind, double upper, double f_lo, double f_hi, double t0, bool project,
              double& root) {
    double lo = 0.0, hi = upper, tol = cfg[C_EVENT_TOL];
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
    if (ev == EV_UNLOAD) { mode = UNLOADED; return; }
    if (ev == EV_TAKEOFF) {
      mode = FLIGHT; has_contact = false; last_zmp = NAN;
      event_kind = kTakeoffKind; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
      if (cfg[C_PROJECTION] != 0.0) inv_start(t, q, v);
      return;
    }
    anchor[0] = foot[0]; anchor[1] = foot[1];
    mode = LOADED;
    if (ev == EV_RELOAD) return;
    double depth = penetration(foot[0], foot[1]);
    double jump = std::fabs(terrain.height(foot[0]) - terrain.height(step_start_x));
    if (depth > cfg[C_RISER_DEPTH] && jump > 0.0) {
      riser = true; riser_x = foot[0]; riser_depth = depth;
    }
    slip = 0.0;
    event_kind = kTouchdownKind; event_t = t; event_foot[0] = foot[0]; event_foot[1] = foot[1];
  }

  Vec q1 = Vec::Zero(6), v1 = Vec::Zero(5);

  // _Run._substep; returns false on an error; used/event out
  bool substep(const Law& law, double step, bool clip_events, double& used, int& event) {
    step_start_x = q[0];
    bool loaded = mode == LOADED && has_contact;
    Linearization lin;
    if (loaded) lin = linearize(contact, 0.0);
    prepare(q, v, law, loaded ? &lin : nullptr);
    bool project = mode == FLIGHT && cfg[C_PROJECTION] != 0.0;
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
      if (end.sliding) {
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
    event = ne ? events[0] : EV_NONE;
    if (ne) {
      double best = std::numeric_limits<double>::infinity();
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
    if (event != EV_NONE) { change_mode(event); have_end = false; }
    if (mode != FLIGHT) {
      contact = have_end ? end : force(p1[0], p1[1], u1[0], u1[1], anchor[0], anchor[1]);
      has_contact = true;
    }
    used = step;
    return true;
  }

  // _Run.advance
  bool step_once(const Command& cmd, const Law& law, double t_end, double command_time) {
    double step = std::min(mode == FLIGHT ? cfg[C_DT_FLIGHT] : cfg[C_DT_STANCE], t_end - t);
    double used; int event;
    if (!substep(law, step, true, used, event)) return false;
    steps += 1;
    if (event == EV_NONE || event == EV_TOUCHDOWN || event == EV_TAKEOFF) return true;
    double rest = step - used;
    if (rest > cfg[C_EVENT_TOL]) {
      Law law2 = actuator_law(cmd, t - command_time);
      if (!substep(law2, rest, false, used, event)) return false;
      if (has_contact && contact.penetration > 0.0) {
        if (mode == LOADED && contact.normal_trial < 0.0) {
          mode = UNLOADED;
        } else if (mode == UNLOADED && contact.normal_trial > 0.0) {
          change_mode(EV_RELOAD);
          contact = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
        }
      }
    }
    return true;
  }

  void load_state(const double* st) {
    t = st[S_T];
    for (int i = 0; i < 6; ++i) q[i] = st[S_Q + i];
    for (int i = 0; i < 5; ++i) v[i] = st[S_V + i];
    mode = static_cast<int>(st[S_MODE]);
    anchor[0] = st[S_ANCHOR]; anchor[1] = st[S_ANCHOR + 1];
    slip = st[S_SLIP]; step_start_x = st[S_STEP_START_X]; last_zmp = st[S_LAST_ZMP];
    inv_t0 = st[S_INV_T0];
    inv_com0[0] = st[S_INV_COM0]; inv_com0[1] = st[S_INV_COM0 + 1];
    inv_vcom0[0] = st[S_INV_VCOM0]; inv_vcom0[1] = st[S_INV_VCOM0 + 1];
    inv_mu = st[S_INV_MU];
    steps = static_cast<long>(st[S_STEPS]);
    foot_state(q, v, foot, vel);
    has_contact = mode != FLIGHT;
    if (has_contact) contact = force(foot[0], foot[1], vel[0], vel[1], anchor[0], anchor[1]);
    event_kind = -1; riser = false;
  }
  void store_state(double* st) const {
    st[S_T] = t;
    for (int i = 0; i < 6; ++i) st[S_Q + i] = q[i];
    for (int i = 0; i < 5; ++i) st[S_V + i] = v[i];
    st[S_MODE] = mode;
    st[S_ANCHOR] = anchor[0]; st[S_ANCHOR + 1] = anchor[1];
    st[S_SLIP] = slip; st[S_STEP_START_X] = step_start_x; st[S_LAST_ZMP] = last_zmp;
    st[S_INV_T0] = inv_t0;
    st[S_INV_COM0] = inv_com0[0]; st[S_INV_COM0 + 1] = inv_com0[1];
    st[S_INV_VCOM0] = inv_vcom0[0]; st[S_INV_VCOM0 + 1] = inv_vcom0[1];
    st[S_INV_MU] = inv_mu;
    st[S_STEPS] = static_cast<double>(steps);
    st[S_EVENT_KIND] = event_kind; st[S_EVENT_T] = event_t;
    st[S_EVENT_FOOT] = event_foot[0]; st[S_EVENT_FOOT + 1] = event_foot[1];
    st[S_RISER] = riser ? 1.0 : 0.0; st[S_RISER_X] = riser_x; st[S_RISER_DEPTH] = riser_depth;
  }
};

}  // namespace

extern "C" {

PH_API int ph_abi_version() { return kAbiVersion; }
#ifndef PINHOP_SOURCE_HASH
#define PINHOP_SOURCE_HASH "unknown"
#endif
PH_API const char* ph_source_hash() { return PINHOP_SOURCE_HASH; }
PH_API int ph_layout(int which) {
  switch (which) {
    case 0: return S_SIZE;
    case 1: return C_SIZE;
    case 2: return SC_SIZE;
    default: return -1;
  }
}

// joints: 3 entries of (parent, type: 0 planar / 1 revolute Z); placements: 3 x 12 (R row-major,
// p); inertias: 3 x 13 (mass, lever 3, I 3 x 3 row-major); gravity: 3 (linear).
PH_API void* ph_new(const int* joints, const double* placements, const double* inertias,
             const double* gravity, const double* edges, int n_edges, const double* heights) {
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
    if (model.nq != 6 || model.nv != 5) return nullptr;
    Sim* sim = new Sim(model);
    sim->terrain.edges.assign(edges, edges + n_edges);
    sim->terrain.heights.assign(heights, heights + n_edges + 1);
    for (int i = 0; i < C_SIZE; ++i) sim->cfg[i] = NAN;
    return sim;
  } catch (...) {
    return nullptr;
  }
}

PH_API void ph_free(void* handle) { delete static_cast<Sim*>(handle); }

PH_API void ph_set_config(void* handle, const double* cfg) {
  std::memcpy(static_cast<Sim*>(handle)->cfg, cfg, sizeof(double) * C_SIZE);
}

// Pinocchio's ABA with an armature, for the tests (out: acceleration, nv).
PH_API void ph_aba(void* handle, const double* q, const double* v, const double* tau,
            const double* armature, double* out) {
  Sim* sim = static_cast<Sim*>(handle);
  Eigen::Map<const Vec> qm(q, 6), vm(v, 5), tm(tau, 5), am(armature, 5);
  sim->model.armature = am;
  Eigen::VectorXd a = pinocchio::aba(sim->model, sim->data, Vec(qm), Vec(vm), Vec(tm));
  sim->model.armature.setZero();
  std::memcpy(out, a.data(), sizeof(double) * 5);
}

PH_API const char* ph_error(void* handle) { return static_cast<Sim*>(handle)->error.c_str(); }

// Step from `state` with `schedule` until something needs Python (see the return codes).
// log_*: the recorder's buffers (rows from state[S_LOG_SIZE] up to capacity).
// failure_out: the failure code when R_FAILED.
PH_API int ph_run(void* handle, double* state, const double* schedule, const double* rows,
           double t_end, int record_only, double* log_t, double* log_q, double* log_v,
           double* log_tau, int8_t* log_phase, double* log_foot, double* log_grf,
           double* log_zmp, uint8_t* log_zmp_valid, long capacity, int* failure_out) {
  Sim& s = *static_cast<Sim*>(handle);
  s.sc = schedule;
  s.rows = rows;
  s.load_state(state);
  long size = static_cast<long>(state[S_LOG_SIZE]);
  const double tol = s.cfg[C_EVENT_TOL];
  int code = R_END;
  *failure_out = 0;
  const double limit = schedule[SC_VALID_UNTIL];
  bool first = true;
  try {
    while (true) {
      // the same test as the controller's (the time reaching the schedule's end)
      if (s.t >= limit) {
        if (first) {
          s.error = "the controller returned a schedule that has already expired";
          code = R_ERROR;
        } else {
          code = R_EXPIRED;
        }
        break;
      }
      if (size >= capacity) { code = R_BUFFER; break; }
      first = false;
      Command cmd = s.command_at();
      double command_time = s.t;
      Law law = s.actuator_law(cmd, 0.0);
      // record
      double fx = s.has_contact ? s.contact.fx : 0.0, fy = s.has_contact ? s.contact.fy : 0.0;
      double zmp = NAN;
      bool zmp_ok = s.has_contact && fy > 0.0;
      if (zmp_ok) zmp = law.torque[2] / fy;
      log_t[size] = s.t;
      for (int i = 0; i < 6; ++i) log_q[6 * size + i] = s.q[i];
      for (int i = 0; i < 5; ++i) log_v[5 * size + i] = s.v[i];
      for (int i = 0; i < 5; ++i) log_tau[5 * size + i] = law.torque[i];
      log_phase[size] = s.mode != FLIGHT ? 1 : 0;
      log_foot[2 * size] = s.foot[0]; log_foot[2 * size + 1] = s.foot[1];
      log_grf[2 * size] = fx; log_grf[2 * size + 1] = fy;
      log_zmp[size] = zmp_ok ? zmp : 0.0;
      log_zmp_valid[size] = zmp_ok ? 1 : 0;
      ++size;
      s.last_zmp = zmp_ok ? zmp : NAN;
      int failure = s.riser ? 7 : s.check(law.torque);
      if (failure) { *failure_out = failure; code = R_FAILED; break; }
      if (record_only) { code = R_RECORDED; break; }
      if (s.t >= t_end - tol) { code = R_END; break; }
      // steps end on the schedule's expiry, so the controller's switch is not quantised
      double horizon = std::min(t_end, limit);
      if (!s.step_once(cmd, law, horizon, command_time)) { code = R_ERROR; break; }
      if (std::fabs(s.t - horizon) <= tol) s.t = horizon;
      if (s.event_kind != -1) { code = R_EVENT; break; }
    }
  } catch (const std::exception& exc) {
    s.error = exc.what();
    code = R_ERROR;
  }
  s.store_state(state);
  state[S_LOG_SIZE] = static_cast<double>(size);
  return code;
}

}  // extern "C"

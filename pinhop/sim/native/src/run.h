// The compiled model (PhModel) and one run (PhRun): the run's data members, and its
// member functions declared here, grouped by the part that defines them.
//
// PhModel is immutable once built and shared by any number of runs; each run has its own
// PhRun (its Data, a scratch copy of the model for the armature, the settings, the state),
// so runs on one model need no lock. A part of api.cpp's one translation unit (see there).
#pragma once

#include "common.h"
#include "planar_cog.h"
#include "terrain.h"
#include "values.h"

namespace {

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

  explicit PhRun(const PhModel* m)
      : pm(m), work(m->model), data(work), data_inv(work), data_push(work) {
    work.armature.setZero();
    std::memset(&cfg, 0, sizeof cfg);
    body_inertia[0].setZero();
    for (int i = 1; i < 4; ++i) body_inertia[i] = work.inertias[i].matrix();
  }
  const Terrain& terrain() const { return pm->terrain; }

  // ---- ground (ground.h) --------------------------------------------------------------
  // The sole (heel..toe) over the terrain: its support and the carrying surface's line, from
  // which the penetration is measured (pinhop.sim.terrain.sole_support; a callback terrain:
  // the line under the ankle, the whole sole).
  struct Chain { double lo, hi, top; size_t first, last; };
  mutable std::vector<Chain> chains;

  // surfaces above the ankle by more than this do not carry the sole: 0 in flight (a free
  // foot is caught by ground it comes down on), 2 cm in stance (a standing sole sinks in)
  double reach() const { return mode == FLIGHT ? 0.0 : 0.02; }
  Support support(double x, double y) const;
  static Frame frame_of(double slope);
  Frame frame_at(double x, double y) const;
  double penetration(double x, double y) const;
  double psi(double x, double y, double ux, double uy) const;
  Contact force(double x, double y, double ux, double uy, double ax, double ay) const;
  Linearization linearize(const Contact& ct, double slide_sign) const;
  void dragged_anchor(double x, double y, double& ax, double& ay, double normal) const;

  // ---- the pivoting foot (pivot.h) ----------------------------------------------------
  // PIVOT: the massless foot a strut from P (the support's end) to the ankle A. Along it
  // f_a = max(0, k (L0 - L) - c L_dot), across it -tau / L (the ankle torque tau's
  // reaction), F = f_a e + (-tau / L) e_perp with e = (A - P) / L, e_perp = (-e_y, e_x).
  double pivot[2] = {0, 0}, pivot_length = 0, pivot_angle = 0, pivot_turn = 0, pivot_tau = 0;
  double pivot_normal[2] = {0, 1};

  Contact pivot_force(double x, double y, double ux, double uy) const;
  Linearization pivot_linearize(const Contact& ct) const;
  void maybe_pivot(double tau);
  bool pivot_drag(const double* p, const double* u);
  double pivot_rotation(const double* p) const;
  double pivot_event(int kind, const double* p) const;
  void pivot_in(const PhState* st);
  void pivot_out(PhState* st) const;
  void pivot_hook(double tau);

  // ---- integrators (integrator.h) -----------------------------------------------------
  Vec iq = Vec::Zero(6), iv = Vec::Zero(5), ikd = Vec::Zero(5), ikp = Vec::Zero(5),
      itau = Vec::Zero(5), ig1 = Vec::Zero(5), tmp = Vec::Zero(5), dv = Vec::Zero(5),
      dq = Vec::Zero(5);
  bool iflight = true, idense = false;
  Eigen::Matrix<double, 5, 5> mass, damping, stiffness;
  Eigen::Matrix<double, 5, 1> f0;

  bool explicit_euler() const { return cfg.integrator == INTEGRATOR_EULER; }
  void prepare(const Vec& q, const Vec& v, const Law& law, const Linearization* lin);
  void advance(double step, Vec& q_out, Vec& v_out);

  // ---- external force (push.h) --------------------------------------------------------
  int push_joint = 0;
  double push_point[2] = {0, 0}, push_force[2] = {0, 0}, push_world[2] = {0, 0};
  Eigen::Matrix<double, 6, 5> push_jacobian;

  void push_generalized(const Vec& q, int joint, const double* point, const double* f,
                        double* out);

  // ---- flight invariants (projection.h) -----------------------------------------------
  double inv_t0 = 0, inv_com0[2] = {0, 0}, inv_vcom0[2] = {0, 0}, inv_mu = 0;
  // a push's share of the invariants over one step: COG acceleration F / m and the rate
  // of mu_G, (p - c) x F (zero but within a pushed flight step)
  double inv_acc[2] = {0, 0}, inv_mudot = 0;

  void inv_start(double t0, const Vec& q0, const Vec& v0);
  void inv_push_start();
  void inv_project(double at, Vec& qp, Vec& vp);

  // ---- the run's state (state.h) ------------------------------------------------------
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

  static void foot_state(const Vec& qs, const Vec& vs, double* p, double* u);
  void load_state(const PhState* st);
  void store_state(PhState* st) const;
  void start(PhState* st);

  // ---- commands (commands.h) ----------------------------------------------------------
  const PhSource* src = nullptr;

  Command command_at() const;
  Command command_held() const;
  Command command_now() const;

  // ---- the actuator law (actuator.h) --------------------------------------------------
  Law actuator_law(const Command& c, double elapsed) const;

  // ---- failure criteria (failure.h) ---------------------------------------------------
  bool cog_surely_above(double min) const;
  int check(const double* torque);

  // ---- events (events.h) --------------------------------------------------------------
  Vec sq = Vec::Zero(6), sv = Vec::Zero(5);

  double event_value(int kind, const double* p, const double* u) const;
  int pending_events(const double* p, const double* u, bool clip_events, int* out) const;
  void adv(double s, double t0, bool project, Vec& qs, Vec& vs);
  bool locate(int kind, double upper, double f_lo, double f_hi, double t0, bool project,
              double& root);
  void change_mode(int ev);

  // ---- steps (step.h) -----------------------------------------------------------------
  Vec q1 = Vec::Zero(6), v1 = Vec::Zero(5);

  bool begin_step(const Law& law);
  bool end_loaded(const Law& law, double step, bool clip_events, double* p1, double* u1,
                  int* events, int& ne, Contact& end);
  bool first_event(double& step, double t0, bool project, double* p1, double* u1,
                   const int* events, int ne, int& event);
  bool substep(const Law& law, double step, bool clip_events, double& used, int& event);
  bool step_once(const Command& c, const Law& law, double t_end);

  // ---- the loop (loop.h) --------------------------------------------------------------
  int run(PhState* st, const PhSource* source, const PhLog* log, double t_end);
  bool control_instant(bool schedule, bool periodic, double period, double tol);
  void record(const PhLog* log, int64_t row, const Law& law);
};

}  // namespace

// pinhop's physics step: the one implementation of the simulator's continuous dynamics,
// and its C API.
//
// What is compiled: the compliant ground over a piecewise-linear terrain (Kelvin-Voigt
// normal force, a stick spring capped by Coulomb friction; ground.h) with the pivoting foot
// (pivot.h), the linearly implicit step and the explicit (semi-implicit Euler) baseline over
// Pinocchio's dynamics (integrator.h, aba.h, push.h), the projection of a flight onto its
// ballistic invariants (projection.h), the location of contact events inside a step
// (Illinois; events.h, step.h), the actuator law (PD + feed-forward with the ZMP window and
// the drive's torque-speed limit; commands.h, actuator.h), the failure criteria (failure.h,
// planar_cog.h), and the loop that strings them together until something discrete needs
// Python (loop.h; pinhop.sim.backends.compiled): a touch-down or take-off, a schedule's
// expiry, a held command's control instant, a failure, the end, a full log chunk. The
// dynamics are Pinocchio's (aba, crba, nonLinearEffects, ccrba, centerOfMass, integrate)
// through its header-only C++ API.
//
// The boundary (structures, return codes, failure codes, event kinds, modes) comes from
// ph_layout.h, generated from pinhop/sim/native/layout.py at build time; the loader checks
// every field of it. The compiled model (PhModel: Pinocchio's Model and the terrain) is
// immutable once built; each run has its own PhRun (run.h: its Data, a scratch copy of the
// model for the armature, the run's state), so runs on one model need no lock.
//
// One translation unit: this file is the only .cpp of the library and includes every part
// (the .h files beside it, each one concept, their functions inline in one anonymous
// namespace). Pinocchio's templates are compiled once (a second unit would double the
// build's 25 s), and the compiler sees the whole step at once, so it inlines across the
// parts as it did when they were one file.
//
// A slow Python oracle of every primitive lives in tests/sim/oracle/ (the tests compare
// them primitive by primitive and over whole runs; their entry points are in probes.h).

#include "aba.h"
#include "actuator.h"
#include "commands.h"
#include "common.h"
#include "events.h"
#include "failure.h"
#include "ground.h"
#include "integrator.h"
#include "loop.h"
#include "pivot.h"
#include "planar_cog.h"
#include "projection.h"
#include "push.h"
#include "run.h"
#include "state.h"
#include "step.h"
#include "terrain.h"
#include "values.h"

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

}  // extern "C"

#include "probes.h"

// The plain values the parts pass each other: the ground under the sole, the contact frame,
// the ground force at one state and its linearisation, a joint command and the actuator
// law's output. A part of api.cpp's one translation unit (see there).
#pragma once

namespace {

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

}  // namespace

// The controller's reference tables (pinhop.control.tables), compiled.
//
// pk_flight_table: a flight plan (pinhop.planning.flight.FlightPlan) sampled on the
// controller's uniform grid, as FlightPlan.sample_grid does it: the knee and hip quintics with
// the pull-up correction of eqs. (20)-(21), theta3 from eq. (16) integrated piece by piece
// (3 Gauss-Legendre nodes per grid interval, summed), its rate (eq. 16) and acceleration
// (d/dt of eq. 16), the foot's acceleration (the ballistic COG minus eqs. (1)-(2)'s second
// derivative), then the knee and hip torques of the batched inverse dynamics
// (pinhop.model.analytic.chain_inverse_dynamics) and the lowest foot height over the
// flight's last quarter (the landing dip of pinhop.control.hopping).
// pk_stance_table: the stance plan's three quintics on the grid and the foot-fixed
// inverse dynamics' three torques.
// pk_flight_takeoff: the plan's angles at t = 0 (FlightPlan.takeoff_state_q_v_a's, same bits).
// pk_flight_heights: the plan's foot heights on a grid from any time (the landing dip's).
//
// The table kernels write ReferenceTable's row layout: per grid point q_ref (3), step * v_ref
// (3), v_ref (3), tau_ff (3). The arithmetic is the Python reference's, operation for
// operation (build with -ffp-contract=off), except the quintics' and the quadratures' sums,
// which numpy does in matrix products (BLAS: another order): tests hold the tables to 1e-12
// relative. No allocation: every grid point is computed in one pass.

#include <cmath>
#include <cstdint>

#include "pk.h"

namespace {

//! Robot vector layout (pinhop.planning.flight.compiled.robot_vector): per link (lower
//! leg, upper leg, body) length, mass, inertia, COM ratio; then g, the COG levers a, b, c
//! and the constants d1, d2, d3, e12, e13, e23 of eq. (3).
struct Robot {
    double length[3], mass[3], inertia[3], ratio[3];
    double g, a, b, c;
    double d1, d2, d3, e12, e13, e23;
};

Robot read_robot(const double* r) {
    Robot out;
    for (int i = 0; i < 3; ++i) {
        out.length[i] = r[4 * i];
        out.mass[i] = r[4 * i + 1];
        out.inertia[i] = r[4 * i + 2];
        out.ratio[i] = r[4 * i + 3];
    }
    out.g = r[12];
    out.a = r[13];
    out.b = r[14];
    out.c = r[15];
    out.d1 = r[16];
    out.d2 = r[17];
    out.d3 = r[18];
    out.e12 = r[19];
    out.e13 = r[20];
    out.e23 = r[21];
    return out;
}

//! x(t) = sum_k c_k (t / T)^k and its first two derivatives, as polynomials.evaluate_together.
struct Quintic {
    double duration;
    double c[6];
};

const double kFactors[3][6] = {{1.0, 1.0, 1.0, 1.0, 1.0, 1.0},
                               {1.0, 2.0, 3.0, 4.0, 5.0, 0.0},
                               {2.0, 6.0, 12.0, 20.0, 0.0, 0.0}};

//! Orders 0 .. top (top <= 2) of ``q`` at time ``t`` into ``out``.
void quintic_orders(const Quintic& q, double t, int top, double* out) {
    const double T = q.duration;
    double powers[6];
    powers[0] = 1.0;
    powers[1] = t / T;
    for (int k = 2; k < 6; ++k) powers[k] = powers[k - 1] * powers[1];
    for (int d = 0; d <= top; ++d) {
        double sum = 0.0;
        for (int k = 0; k < 6 - d; ++k) sum = sum + (q.c[k + d] * kFactors[d][k]) * powers[k];
        out[d] = d == 0 ? sum : sum / (d == 1 ? T : T * T);
    }
}

//! The pull-up profile f and its derivatives (pinhop.planning.pullup.correction_profiles).
struct Profile {
    double T, ts, kappa, scale;
};

Profile make_profile(double T, double ts) {
    Profile p;
    p.T = T;
    p.ts = ts;
    p.kappa = 1.0 / ts - 1.0 / (T - ts);
    p.scale = 1.0 / std::pow(ts * (T - ts), 3.0);
    return p;
}

void profile_orders(const Profile& f, double t, int top, double* out) {
    const double p = t * (f.T - t);
    const double lin = 1.0 - 3.0 * (t - f.ts) * f.kappa;
    const double p3 = std::pow(p, 3.0);
    out[0] = lin * p3 * f.scale;
    if (top < 1) return;
    const double dp = f.T - 2.0 * t;
    const double du = 3.0 * (p * p) * dp * f.scale;
    out[1] = -3.0 * f.kappa * p3 * f.scale + lin * du;
    if (top < 2) return;
    const double ddu = (6.0 * p * (dp * dp) - 6.0 * (p * p)) * f.scale;
    out[2] = -6.0 * f.kappa * du + lin * ddu;
}

//! Flight vector layout (pinhop.planning.flight.compiled.flight_vector).
struct Flight {
    Quintic knee, hip;
    double K12, K23;
    Profile profile;
    double mu, theta3_base, nu, ydot, cog_x, cog_y;
    double nodes[3], weights[3];
};

Flight read_flight(const double* p) {
    Flight f;
    f.knee.duration = p[0];
    f.hip.duration = p[0];
    for (int k = 0; k < 6; ++k) {
        f.knee.c[k] = p[1 + k];
        f.hip.c[k] = p[7 + k];
    }
    f.K12 = p[13];
    f.K23 = p[14];
    f.profile = make_profile(p[15], p[16]);
    f.mu = p[17];
    f.theta3_base = p[18];
    f.nu = p[19];
    f.ydot = p[20];
    f.cog_x = p[21];
    f.cog_y = p[22];
    for (int j = 0; j < 3; ++j) {
        f.nodes[j] = p[23 + j];
        f.weights[j] = p[26 + j];
    }
    return f;
}

//! The corrected knee and hip angles of eqs. (20)-(21), orders 0 .. top.
void corrected(const Flight& f, double t, int top, double* z12, double* z23) {
    double knee[3], hip[3], prof[3];
    quintic_orders(f.knee, t, top, knee);
    quintic_orders(f.hip, t, top, hip);
    profile_orders(f.profile, t, top, prof);
    for (int d = 0; d <= top; ++d) {
        z12[d] = knee[d] + f.K12 * prof[d];
        z23[d] = hip[d] + f.K23 * prof[d];
    }
}

//! Eq. (3)'s coefficients (A3, A23, A12) at (z12, z23).
void coefficients(const Robot& r, double z12, double z23, double* A) {
    const double pp = r.e12 * std::cos(z12);
    const double rr = r.e13 * std::cos(z12 + z23);
    const double ss = pp + r.e23 * std::cos(z23) + rr;
    A[0] = r.d1 + r.d2 + r.d3 + ss + ss;
    A[1] = r.d1 + r.d2 + ss + pp;
    A[2] = r.d1 + pp + rr;
}

//! Eq. (16): theta3dot from the coefficients and the knee and hip rates.
double rate_of(double mu, const double* A, double v12, double v23) {
    return (mu + A[1] * v23 + A[2] * v12) / A[0];
}

//! d/dt of eq. (16) with mu_G constant (analytic.theta3_acceleration).
double acceleration_of(const Robot& r, const double* A, double rate, const double* z12,
                       const double* z23) {
    const double s12 = std::sin(z12[0]), s23 = std::sin(z23[0]);
    const double s123 = std::sin(z12[0] + z23[0]);
    const double e12d = r.e12 * s12 * z12[1];
    const double e13d = r.e13 * s123 * (z12[1] + z23[1]);
    const double e23d = r.e23 * s23 * z23[1];
    const double a3dot = -2.0 * (e12d + e13d + e23d);
    const double a23dot = -2.0 * e12d - e13d - e23d;
    const double a12dot = -e12d - e13d;
    return (A[1] * z23[2] + A[2] * z12[2] + a23dot * z23[1] + a12dot * z12[1] - a3dot * rate) /
           A[0];
}

//! The absolute angles, rates and accelerations of the three links, with their sines and
//! cosines, from (theta12, theta23, theta3) and their derivatives.
struct Links {
    double theta[3], rate[3], acc[3], s[3], c[3];
};

Links absolute(const double* th, const double* rt, const double* ac) {
    Links k;
    const double theta2 = th[2] - th[1];
    const double w2 = rt[2] - rt[1];
    const double e2 = ac[2] - ac[1];
    k.theta[0] = theta2 - th[0];
    k.rate[0] = w2 - rt[0];
    k.acc[0] = e2 - ac[0];
    k.theta[1] = theta2;
    k.rate[1] = w2;
    k.acc[1] = e2;
    k.theta[2] = th[2];
    k.rate[2] = rt[2];
    k.acc[2] = ac[2];
    for (int i = 0; i < 3; ++i) {
        k.s[i] = std::sin(k.theta[i]);
        k.c[i] = std::cos(k.theta[i]);
    }
    return k;
}

//! The foot's acceleration in a flight whose COG is ballistic: (0, -g) minus the second
//! derivative of eqs. (1)-(2) (analytic.cog_acceleration with a fixed foot).
void foot_acceleration(const Robot& r, const Links& k, double* out) {
    const double a = r.a, b = r.b, c = r.c;
    const double w1 = k.rate[0], w2 = k.rate[1], w3 = k.rate[2];
    const double e1 = k.acc[0], e2 = k.acc[1], e3 = k.acc[2];
    const double s1 = k.s[0], s2 = k.s[1], s3 = k.s[2];
    const double c1 = k.c[0], c2 = k.c[1], c3 = k.c[2];
    const double xddot = 0.0 - a * s1 * e1 - b * s2 * e2 - c * s3 * e3 - a * c1 * (w1 * w1) -
                         b * c2 * (w2 * w2) - c * c3 * (w3 * w3);
    const double yddot = 0.0 + a * c1 * e1 + b * c2 * e2 + c * c3 * e3 - a * s1 * (w1 * w1) -
                         b * s2 * (w2 * w2) - c * s3 * (w3 * w3);
    out[0] = 0.0 - xddot;
    out[1] = -r.g - yddot;
}

//! analytic.chain_inverse_dynamics at one state: (ankle, knee, hip) torques.
void chain_torques(const Robot& r, const Links& k, double fax, double fay, double* tau) {
    double px[3], py[3], gx[3], gy[3], fx[3], fy[3], spin[3];
    double jx = 0.0, jy = 0.0, jax = fax, jay = fay;
    for (int i = 0; i < 3; ++i) {
        const double c = k.c[i], s = k.s[i], rate = k.rate[i], acc = k.acc[i];
        const double ux = -s * acc - c * rate * rate;
        const double uy = c * acc - s * rate * rate;
        const double lever = r.ratio[i] * r.length[i];
        const double m = r.mass[i];
        px[i] = jx;
        py[i] = jy;
        gx[i] = jx + lever * c;
        gy[i] = jy + lever * s;
        fx[i] = m * (jax + lever * ux);
        fy[i] = m * (jay + lever * uy + r.g);
        spin[i] = r.inertia[i] * acc;
        jx = jx + r.length[i] * c;
        jy = jy + r.length[i] * s;
        jax = jax + r.length[i] * ux;
        jay = jay + r.length[i] * uy;
    }
    for (int j = 0; j < 3; ++j) {
        double total = 0.0;
        for (int i = j; i < 3; ++i)
            total = total + spin[i] + (gx[i] - px[j]) * fy[i] - (gy[i] - py[j]) * fx[i];
        tau[j] = total;
    }
}

//! The grid of pinhop.control.hopping._grid: numpy.linspace(0, duration, n).
double grid_time(double duration, int64_t n, int64_t i) {
    if (i == n - 1) return duration;
    return static_cast<double>(i) * (duration / static_cast<double>(n - 1)) + 0.0;
}

//! The integral of eq. (16) over [t0, t1] by the plan's 3-node rule: width * (rates . w).
double piece_integral(const Robot& r, const Flight& f, double t0, double t1) {
    const double width = t1 - t0;
    double rates[3];
    for (int j = 0; j < 3; ++j) {
        double z12[2], z23[2], A[3];
        corrected(f, t0 + width * f.nodes[j], 1, z12, z23);
        coefficients(r, z12[0], z23[0], A);
        rates[j] = rate_of(f.mu, A, z12[1], z23[1]);
    }
    return width * (rates[0] * f.weights[0] + rates[1] * f.weights[1] + rates[2] * f.weights[2]);
}

//! One row of ReferenceTable: q (3), step * v (3), v (3), tau (3).
void write_row(double* row, const double* q, const double* v, const double* tau, double step) {
    for (int j = 0; j < 3; ++j) {
        row[j] = q[j];
        row[3 + j] = step * v[j];
        row[6 + j] = v[j];
        row[9 + j] = tau[j];
    }
}

//! The foot height of the plan at time t (the COG's parabola minus eq. (2)).
double foot_height(const Robot& r, const Flight& f, const Links& k, double t) {
    const double cog = f.cog_y + f.ydot * t - 0.5 * r.g * t * t;
    return cog - (r.a * k.s[0] + r.b * k.s[1] + r.c * k.s[2]);
}

//! pinhop.control.hopping._grid_minimum over the points from ``first`` on.
double grid_minimum(const double* heights, int64_t first, int64_t n) {
    int64_t i = first;
    for (int64_t j = first + 1; j < n; ++j)
        if (heights[j] < heights[i]) i = j;
    if (i == 0 || i == n - 1 || i == first) return heights[i];
    const double lo = heights[i - 1], mid = heights[i], hi = heights[i + 1];
    const double curvature = lo - 2.0 * mid + hi;
    if (curvature <= 0.0) return mid;
    return mid - (hi - lo) * (hi - lo) / (8.0 * curvature);
}

//! Orders 0 .. top of ``q`` at ``t`` by Horner's rule (QuinticPolynomial._at_normalised).
void quintic_horner(const Quintic& q, double t, int top, double* out) {
    const double T = q.duration, s = t / T;
    const double* c = q.c;
    out[0] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
    if (top < 1) return;
    out[1] = (c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))) / T;
    if (top < 2) return;
    out[2] = (2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))) / (T * T);
}

//! theta3 at ``t`` as FlightPlan.theta3 integrates it: the take-off's theta3 plus t times
//! the ``count``-node rule (``rule``: nodes, then weights, on [0, 1]) over eq. (16) on
//! [0, t], with the quintics by Horner's rule.
double theta3_at(const Robot& r, const Flight& f, double t, const double* rule, int64_t count) {
    double integral = 0.0;
    for (int64_t j = 0; j < count; ++j) {
        const double tj = t * rule[j];
        double knee[2], hip[2], prof[2], A[3];
        quintic_horner(f.knee, tj, 1, knee);
        quintic_horner(f.hip, tj, 1, hip);
        profile_orders(f.profile, tj, 1, prof);
        const double z12 = knee[0] + f.K12 * prof[0], z23 = hip[0] + f.K23 * prof[0];
        coefficients(r, z12, z23, A);
        const double rate = rate_of(f.mu, A, knee[1] + f.K12 * prof[1], hip[1] + f.K23 * prof[1]);
        integral = integral + rate * rule[count + j];
    }
    return f.theta3_base + t * integral;
}

}  // namespace

//! Layout sizes, checked by the Python wrapper.
PK_API int64_t pk_tables_robot_size() { return 22; }
PK_API int64_t pk_tables_flight_size() { return 29; }

//! The flight's reference table on n grid points from 0 to T_fl (plan[15]) into ``rows``
//! (n x 12): the plan sampled with the parameters ``plan_robot`` it was made with, the knee
//! and hip feed-forward torques (else zero) from the inverse dynamics of ``robot``. The
//! lowest foot height over the points at or after ``dip_from`` [s] (NaN if none) goes to
//! ``scratch[n]``; ``scratch[0 .. n)`` holds the heights. Returns 0, or 1 when n < 2.
PK_API int64_t pk_flight_table(const double* plan_robot, const double* robot, const double* plan,
                               int64_t n, int64_t feedforward, double dip_from, double* rows,
                               double* scratch) {
    if (n < 2) return 1;
    const Robot r = read_robot(plan_robot);
    const Robot dyn = read_robot(robot);
    const Flight f = read_flight(plan);
    double* heights = scratch;
    const double duration = f.profile.T;
    const double step = duration / static_cast<double>(n - 1);
    double cumulative = 0.0, t = 0.0;
    int64_t first = n;
    for (int64_t i = 0; i < n; ++i) {
        if (i > 0) {
            const double next = grid_time(duration, n, i);
            cumulative = cumulative + piece_integral(r, f, t, next);
            t = next;
        }
        double z12[3], z23[3], A[3];
        corrected(f, t, 2, z12, z23);
        coefficients(r, z12[0], z23[0], A);
        const double rate = rate_of(f.mu, A, z12[1], z23[1]);
        const double th[3] = {z12[0], z23[0], cumulative + f.theta3_base};
        const double rt[3] = {z12[1], z23[1], rate};
        const double ac[3] = {z12[2], z23[2], acceleration_of(r, A, rate, z12, z23)};
        const Links k = absolute(th, rt, ac);
        double tau[3] = {0.0, 0.0, 0.0};
        if (feedforward) {
            double foot[2], all[3];
            foot_acceleration(r, k, foot);
            chain_torques(dyn, k, foot[0], foot[1], all);
            tau[1] = all[1];
            tau[2] = all[2];
        }
        const double q[3] = {th[2] - th[1] - th[0], th[0], th[1]};
        const double v[3] = {rt[2] - rt[1] - rt[0], rt[0], rt[1]};
        write_row(rows + 12 * i, q, v, tau, step);
        if (t >= dip_from) {
            if (first == n) first = i;
            heights[i] = foot_height(r, f, k, t);
        }
    }
    scratch[n] = first < n ? grid_minimum(heights, first, n) : NAN;
    return 0;
}

//! The stance's reference table on n grid points from 0 to ``duration`` into ``rows``:
//! ``polys`` holds the quintics' common duration then the coefficients of theta12, theta23
//! and theta1 (19 doubles); the foot-fixed inverse dynamics' torques when ``feedforward``.
PK_API int64_t pk_stance_table(const double* robot, const double* polys, double duration,
                               int64_t n, int64_t feedforward, double* rows) {
    if (n < 2) return 1;
    const Robot r = read_robot(robot);
    Quintic q[3];
    for (int j = 0; j < 3; ++j) {
        q[j].duration = polys[0];
        for (int k = 0; k < 6; ++k) q[j].c[k] = polys[1 + 6 * j + k];
    }
    const double step = duration / static_cast<double>(n - 1);
    for (int64_t i = 0; i < n; ++i) {
        const double t = grid_time(duration, n, i);
        double x12[3], x23[3], x1[3];
        quintic_orders(q[0], t, 2, x12);
        quintic_orders(q[1], t, 2, x23);
        quintic_orders(q[2], t, 2, x1);
        double tau[3] = {0.0, 0.0, 0.0};
        if (feedforward) {
            const double th[3] = {x12[0], x23[0], x1[0] + x12[0] + x23[0]};
            const double rt[3] = {x12[1], x23[1], x1[1] + x12[1] + x23[1]};
            const double ac[3] = {x12[2], x23[2], x1[2] + x12[2] + x23[2]};
            chain_torques(r, absolute(th, rt, ac), 0.0, 0.0, tau);
        }
        const double qs[3] = {x1[0], x12[0], x23[0]};
        const double vs[3] = {x1[1], x12[1], x23[1]};
        write_row(rows + 12 * i, qs, vs, tau, step);
    }
    return 0;
}

//! The plan's take-off angles (FlightPlan.takeoff_state_q_v_a's): the corrected knee and
//! hip angles at t = 0 with their first two derivatives, theta3 (the take-off shape's) with
//! eq. (16)'s rate and its derivative, into ``out`` (z12, z12dot, z12ddot, z23, ..., theta3,
//! ...: 9 doubles). At t = 0 the power basis, Horner's rule and the pull-up profile give the
//! same bits, so these equal the Python evaluators' exactly.
PK_API int64_t pk_flight_takeoff(const double* plan_robot, const double* plan, double* out) {
    const Robot r = read_robot(plan_robot);
    const Flight f = read_flight(plan);
    double z12[3], z23[3], A[3];
    corrected(f, 0.0, 2, z12, z23);
    coefficients(r, z12[0], z23[0], A);
    const double rate = rate_of(f.mu, A, z12[1], z23[1]);
    const double th3[3] = {f.theta3_base, rate, acceleration_of(r, A, rate, z12, z23)};
    for (int d = 0; d < 3; ++d) {
        out[d] = z12[d];
        out[3 + d] = z23[d];
        out[6 + d] = th3[d];
    }
    return 0;
}

//! The plan's foot heights on numpy.linspace(start, stop, n) into ``heights``, as
//! FlightPlan.sample_grid(times, orders=(), foot=(0,)) gives them: theta3 at ``start`` by
//! the dense rule (``rule``: ``count`` nodes then weights; FlightPlan.theta3's), then
//! integrated piece by piece. Returns 0, or 1 when n < 2.
PK_API int64_t pk_flight_heights(const double* plan_robot, const double* plan, const double* rule,
                                 int64_t count, double start, double stop, int64_t n,
                                 double* heights) {
    if (n < 2) return 1;
    const Robot r = read_robot(plan_robot);
    const Flight f = read_flight(plan);
    const double base = start == 0.0 ? f.theta3_base : theta3_at(r, f, start, rule, count);
    const double step = (stop - start) / static_cast<double>(n - 1);
    double cumulative = 0.0, t = start;
    for (int64_t i = 0; i < n; ++i) {
        if (i > 0) {
            const double next = i == n - 1 ? stop : static_cast<double>(i) * step + start;
            cumulative = cumulative + piece_integral(r, f, t, next);
            t = next;
        }
        double z12[2], z23[2];
        corrected(f, t, 1, z12, z23);
        const double th[3] = {z12[0], z23[0], cumulative + base};
        const double zero[3] = {0.0, 0.0, 0.0};
        heights[i] = foot_height(r, f, absolute(th, zero, zero), t);
    }
    return 0;
}

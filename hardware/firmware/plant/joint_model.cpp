#include "joint_model.hpp"

#include <cmath>

namespace sma::plant::joint_model {
namespace {

constexpr double PI = 3.14159265358979323846;

struct Residual {  // the residual of sim.joint_model.equilibrium, in rad
    const JointState& state;
    double T_a_C, T_b_C, moment_Nmm;
    const WireParams& w;
    double S, g, e0;

    double sigma_b(double sigma_a) const { return (S * sigma_a + moment_Nmm) / S; }
    double operator()(double sigma_a) const {
        const double eps_a = hysteresis::strain(hysteresis::respond(state.wire_a, T_a_C, sigma_a, w), sigma_a, w);
        const double s_b = sigma_b(sigma_a);
        const double eps_b = hysteresis::strain(hysteresis::respond(state.wire_b, T_b_C, s_b, w), s_b, w);
        return (eps_a - e0) / g + (eps_b - e0) / g;
    }
};

// scipy.optimize.brentq (scipy/optimize/Zeros/brentq.c), line for line, given f(xa), f(xb).
template <class F>
double brentq(const F& f, double xa, double xb, double fa, double fb, double xtol, double rtol, int iter) {
    double xpre = xa, xcur = xb, xblk = 0.0, fpre = fa, fcur = fb, fblk = 0.0, spre = 0.0, scur = 0.0;
    if (fpre == 0.0) return xpre;
    if (fcur == 0.0) return xcur;
    for (int i = 0; i < iter; ++i) {
        if (fpre != 0.0 && fcur != 0.0 && (std::signbit(fpre) != std::signbit(fcur))) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (std::fabs(fblk) < std::fabs(fcur)) {
            xpre = xcur;
            xcur = xblk;
            xblk = xpre;
            fpre = fcur;
            fcur = fblk;
            fblk = fpre;
        }
        const double delta = (xtol + rtol * std::fabs(xcur)) / 2.0;
        const double sbis = (xblk - xcur) / 2.0;
        if (fcur == 0.0 || std::fabs(sbis) < delta) return xcur;
        if (std::fabs(spre) > delta && std::fabs(fcur) < std::fabs(fpre)) {
            double stry;
            if (xpre == xblk) {
                stry = -fcur * (xcur - xpre) / (fcur - fpre);  // interpolate
            } else {
                const double dpre = (fpre - fcur) / (xpre - xcur);  // extrapolate
                const double dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            const double lim = 3.0 * std::fabs(sbis) - delta;
            if (2.0 * std::fabs(stry) < (std::fabs(spre) < lim ? std::fabs(spre) : lim)) {
                spre = scur;  // good short step
                scur = stry;
            } else {
                spre = sbis;  // bisect
                scur = sbis;
            }
        } else {
            spre = sbis;  // bisect
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        xcur += std::fabs(scur) > delta ? scur : (sbis > 0.0 ? delta : -delta);
        fcur = f(xcur);
    }
    return xcur;
}

}  // namespace

double Geometry::section_mm3() const {
    const double d_mm = 10.0 * wire.d_cm;
    return PI * d_mm * d_mm * d_mm / 32.0;
}
double Geometry::strain_per_rad() const { return wire.d_cm / (2.0 * wire.length_cm); }
double Geometry::neutral_strain() const { return mount * wire.d_cm / (2.0 * wire.r0_cm); }

JointState assembled(const Geometry& g) {
    JointState s;
    s.wire_a = hysteresis::assembled(g.neutral_strain(), g.wire);
    s.wire_b = hysteresis::assembled(g.neutral_strain(), g.wire);
    return s;
}

bool equilibrium(const JointState& state, double T_a_C, double T_b_C, const Geometry& g, double moment_Nmm,
                 JointState& out) {
    const Residual r{state, T_a_C, T_b_C, moment_Nmm, g.wire, g.section_mm3(), g.strain_per_rad(),
                     g.neutral_strain()};
    const double lo = -SIGMA_BRACKET_MPa, hi = SIGMA_BRACKET_MPa;
    const double f_lo = r(lo), f_hi = r(hi);
    if (!(f_lo < 0.0 && 0.0 < f_hi)) return false;
    const double s_a = brentq(r, lo, hi, f_lo, f_hi, BRENT_XTOL_MPa, BRENT_RTOL, BRENT_MAXITER);
    const double s_b = r.sigma_b(s_a);
    const hysteresis::WireState new_a = hysteresis::respond(state.wire_a, T_a_C, s_a, g.wire);
    const double eps_a = hysteresis::strain(new_a, s_a, g.wire);
    out.wire_a = new_a;
    out.wire_b = hysteresis::respond(state.wire_b, T_b_C, s_b, g.wire);
    out.angle_rad = (g.neutral_strain() - eps_a) / g.strain_per_rad();
    out.sigma_a_MPa = s_a;
    out.sigma_b_MPa = s_b;
    return true;
}

}  // namespace sma::plant::joint_model

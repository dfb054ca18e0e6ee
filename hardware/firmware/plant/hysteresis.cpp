#include "hysteresis.hpp"

#include <cmath>

namespace sma::plant::hysteresis {
namespace {

constexpr double PI = 3.14159265358979323846;
constexpr double EPS = 1e-15;  // sim.hysteresis._EPS
const double LN_100 = std::log(100.0);

double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

}  // namespace

WireState assembled(double strain, const WireParams& w) {
    const double share = clamp(strain / w.eps_L, 0.0, 1.0);
    return WireState{1.0, share, 1.0, 1.0};
}

double heating_fraction(double T_C, double sigma_MPa, const WireParams& w) {
    if (w.tanaka) {  // Eq. 7
        const double a_A = LN_100 / (w.A_f_C - w.A_s_C);  // 1/°C
        const double expo = a_A * (w.A_s_C - T_C) + a_A / w.C_A_MPa_per_C * sigma_MPa;
        return std::exp(expo < 0.0 ? expo : 0.0);
    }
    const double a_A = PI / (w.A_f_C - w.A_s_C);  // Eq. 6
    const double phase = clamp(a_A * (T_C - w.A_s_C) - a_A / w.C_A_MPa_per_C * sigma_MPa, 0.0, PI);
    return 0.5 * (std::cos(phase) + 1.0);
}

double cooling_fraction(double T_C, const WireParams& w) {
    if (T_C >= w.M_s_C) return 0.0;
    if (w.tanaka) {
        const double a_M = LN_100 / (w.M_s_C - w.M_f_C);  // 1/°C
        return 1.0 - std::exp(a_M * (T_C - w.M_s_C));
    }
    if (T_C <= w.M_f_C) return 1.0;
    return 0.5 * (std::cos(PI * (T_C - w.M_f_C) / (w.M_s_C - w.M_f_C)) + 1.0);
}

double detwinned_floor(double sigma_MPa, double T_C, const WireParams& w) {
    // sim.hysteresis.critical_stress_MPa: the band at T, raised by C_M above M_s (MPa).
    const double shift = w.C_M_MPa_per_C * (T_C - w.M_s_C > 0.0 ? T_C - w.M_s_C : 0.0);
    const double start = w.sigma_s_cr_MPa + shift, finish = w.sigma_f_cr_MPa + shift;
    const double u = clamp((std::fabs(sigma_MPa) - start) / (finish - start), 0.0, 1.0);
    return 0.5 * (1.0 - std::cos(PI * u));
}

double modulus(double xi, const WireParams& w) { return w.E_A_MPa + xi * (w.E_M_MPa - w.E_A_MPa); }

WireState respond(const WireState& s, double T_C, double sigma_MPa, const WireParams& w) {
    double xi = s.xi, xi_S = s.xi_S, xi_A0 = s.xi_A0, xi_M0 = s.xi_M0;
    // Heating branch (the paper's law), scaled from where it began.
    const double heated = xi_A0 * heating_fraction(T_C, sigma_MPa, w);
    if (heated < xi - EPS) {
        xi_S = xi > 0.0 ? xi_S * heated / xi : 0.0;
        xi = heated;
        xi_M0 = xi;
    } else {
        const double cooled = xi_M0 + (1.0 - xi_M0) * cooling_fraction(T_C, w);
        if (cooled > xi + EPS) {
            xi = cooled;  // new martensite is twinned: xi_S unchanged
            xi_A0 = xi;
        }
    }
    // Detwinning (tension) or twinning back (compression, bent past the arc).
    const double floor = detwinned_floor(sigma_MPa, T_C, w);
    if (sigma_MPa > 0.0 && floor > xi_S) {
        // Brinson: new detwinned martensite from austenite and twinned martensite in proportion.
        const double free = 1.0 - xi_S;
        const double from_austenite = free > 0.0 ? (floor - xi_S) * (1.0 - xi) / free : 0.0;
        xi = xi + from_austenite < 1.0 ? xi + from_austenite : 1.0;
        xi_S = floor;
        xi_A0 = xi_A0 > xi ? xi_A0 : xi;
    } else if (sigma_MPa < 0.0 && xi_S > xi * (1.0 - floor)) {
        xi_S = xi * (1.0 - floor);
    }
    return WireState{xi, xi_S < xi ? xi_S : xi, xi_A0, xi_M0 < xi ? xi_M0 : xi};
}

double strain(const WireState& s, double sigma_MPa, const WireParams& w) {
    return w.eps_L * s.xi_S + (sigma_MPa - w.sigma0_MPa) / modulus(s.xi, w);
}

}  // namespace sma::plant::hysteresis

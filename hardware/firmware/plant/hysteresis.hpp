// The one-way wire with hysteresis, a port of sim/hysteresis.py (each function
// names the Python one it mirrors; the same laws, the same order of operations):
// Brinson (1993) splits the martensite fraction xi into a detwinned part xi_S,
// which carries the strain, and a twinned part xi - xi_S, which keeps the
// wire's shape. Strain is the strain still to recover, relative to the annealed
// arc (Eqs. 3, 4 with Theta = 0):
//
//   eps = eps_L xi_S + (sigma - sigma0) / E(xi)
//
// Heating: the paper's law (Eq. 7 Tanaka, or Eq. 6 Liang-Rogers) scaled from
// where the heating began (xi_A0); cooling between M_s and M_f from xi_M0;
// detwinning by Brinson's band raised by C_M above M_s. Units: °C, MPa, 1.
// Pure: no state but the WireState passed in and returned.
#pragma once

#include "rig_params.hpp"

namespace sma::plant::hysteresis {

struct WireState {         // sim.hysteresis.WireState (all fractions in [0, 1])
    double xi = 1.0;       // martensite fraction
    double xi_S = 1.0;     // of which detwinned (carries strain eps_L xi_S)
    double xi_A0 = 1.0;    // martensite where the current heating branch began
    double xi_M0 = 1.0;    // martensite where the current cooling branch began
};

// sim.hysteresis.assembled: cold martensite forced to `strain` and left stress-free.
WireState assembled(double strain, const WireParams& w);
// sim.hysteresis.heating_fraction: xi on heating from full martensite (Eq. 7 or Eq. 6).
double heating_fraction(double T_C, double sigma_MPa, const WireParams& w);
// sim.hysteresis.cooling_fraction: twinned martensite formed on cooling from austenite.
double cooling_fraction(double T_C, const WireParams& w);
// sim.hysteresis.detwinned_floor: the detwinned fraction |sigma| at T forces (Brinson 1993).
double detwinned_floor(double sigma_MPa, double T_C, const WireParams& w);
// sim.hysteresis.modulus, Eq. 4: E(xi) = E_A + xi (E_M - E_A), MPa.
double modulus(double xi, const WireParams& w);
// sim.hysteresis.respond: the state after the wire is brought to (T, sigma), quasi-static.
WireState respond(const WireState& s, double T_C, double sigma_MPa, const WireParams& w);
// sim.hysteresis.strain, Eq. 3 with Brinson's split.
double strain(const WireState& s, double sigma_MPa, const WireParams& w);

}  // namespace sma::plant::hysteresis

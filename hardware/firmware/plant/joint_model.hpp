// The antagonistic joint with one-way, hysteretic wires, a port of
// sim/joint_model.py (each function names the Python one it mirrors). Two
// arc-annealed wires of length l span a 1-DOF joint on opposite sides; at
// joint angle phi (rad, + toward wire a) their strains still to recover are
// (Eq. 1 with the mount phi_0 = mount l / r0):
//
//   eps_a = mount d/(2 r0) - g phi,  eps_b = mount d/(2 r0) + g phi,  g = d/(2 l)
//
// and the moment balance with an external moment M (N mm, + toward a) is
//
//   S sigma_a - S sigma_b + M = 0,  S = pi d³/32 (mm³)
//
// with each sigma from the hysteretic wire (hysteresis.hpp). Eliminating phi
// leaves one root in sigma_a, found by Brent's method exactly as scipy's
// brentq does it (xtol 1e-9 MPa, rtol 1e-12, 200 iterations at most).
// Bounded: no allocation, at most 202 evaluations of the residual.
#pragma once

#include "hysteresis.hpp"
#include "rig_params.hpp"

namespace sma::plant::joint_model {

constexpr double SIGMA_BRACKET_MPa = 3000.0;  // the root is searched within +-3 GPa
constexpr int BRENT_MAXITER = 200;
constexpr double BRENT_XTOL_MPa = 1e-9;
constexpr double BRENT_RTOL = 1e-12;

struct Geometry {            // sim.joint_model.JointParams' derived figures, both wires alike
    WireParams wire;         // wire a and wire b (the rig's true wire)
    double mount = 0.5;
    double section_mm3() const;      // JointParams.section_mm3: S = pi d³/32, mm³
    double strain_per_rad() const;   // JointParams.strain_per_rad: g = d/(2 l), 1/rad
    double neutral_strain() const;   // JointParams.neutral_strain: mount d/(2 r0), 1
};

struct JointState {          // sim.joint_model.JointState
    hysteresis::WireState wire_a;
    hysteresis::WireState wire_b;
    double angle_rad = 0.0;
    double sigma_a_MPa = 0.0;
    double sigma_b_MPa = 0.0;
};

// sim.joint_model.assembled: both wires cold and stress-free at the neutral angle.
JointState assembled(const Geometry& g);

// sim.joint_model.equilibrium: the balance with the wires at (T_a, T_b) °C and an external
// moment (N mm). False (and `out` untouched) where no root lies within the bracket, where
// the Python raises ValueError.
bool equilibrium(const JointState& state, double T_a_C, double T_b_C, const Geometry& g, double moment_Nmm,
                 JointState& out);

}  // namespace sma::plant::joint_model

// The simulated rig's parameters, as sim/params.py has them by default (the
// paper's rig: Ayvali & Desai 2013, Table 1 and section 3.1). The plant model
// (plant.hpp) runs with these in place of the MAX31865s and the SSRs; the host
// test tests/hardware/test_firmware_plant.py checks its temperatures against
// sim/ with the same numbers.
#pragma once

#include <cstdint>

namespace sma::plant {

struct ThermalParams {   // sim.params.ThermalParams
    double a2_per_s = 0.047;        // inverse time constant, 1/s
    double R_ohm = 0.35;            // wire resistance, Ω
    double a1_c1 = 7.99;            // Eq. 12: a1(x) = c1 e^(-k1 x) + c2 e^(-k2 x), x in A²
    double a1_k1_per_A2 = 5.417;
    double a1_c2 = 3.413;
    double a1_k2_per_A2 = 0.112;
    double power_window_s = 1.0;    // the power I² s(t) is averaged over this to evaluate a1, s
};

struct RtdParams {       // sim.params.RTDParams (the quantisation is the MAX31865's own code here)
    double lag_s = 0.3;             // first-order lag of the RTD behind the wire, s
    double noise_C = 0.02;          // white noise, standard deviation, °C
    double conversion_hz = 50.0;    // conversions per second (the MAX31865's 50 Hz filter)
};

struct WireParams {      // sim.params.WireParams, the true wire (Tanaka law, Eq. 7)
    double E_A_MPa = 104310.0;      // austenite modulus
    double E_M_MPa = 48690.0;       // martensite modulus
    double C_A_MPa_per_C = 30.0;    // stress influence coefficient
    double A_s_C = 39.5;            // austenite start, °C
    double A_f_C = 64.5;            // austenite finish, °C
    // Not in Table 1 (sim/params.py's choices, docs/joints.md "The wire"): cooling
    // from M_s down to M_f, and Brinson 1993's detwinning band (outer-fibre).
    double M_f_C = 28.0;            // martensite finish, °C
    double M_s_C = 37.0;            // martensite start, °C
    double C_M_MPa_per_C = 8.0;     // martensite's stress influence coefficient
    double sigma_s_cr_MPa = 100.0;  // detwinning starts, MPa
    double sigma_f_cr_MPa = 170.0;  // detwinning finishes, MPa
    double eps_L = 0.0195;          // maximum recoverable strain, 1
    double sigma0_MPa = 0.0;        // stress of the reference state (straight, martensite)
    double d_cm = 0.05334;          // wire diameter, cm
    double r0_cm = 1.37;            // annealed arc radius, cm
    double length_cm = 2.1;         // wire length, cm (a joint's wire spans it)
    bool tanaka = true;             // heating law: Eq. 7 (Tanaka) or Eq. 6 (Liang-Rogers)
};

struct EncoderParams {   // sim.params.EncoderParams (Eq. 2 geometry)
    double L_cm = 1.0;              // encoder axis to pin, cm
    double x_cm = 0.6;              // encoder axis position, cm
    double y_cm = 0.0;
    int32_t counts_per_rev = 4096;  // after x4 decoding
};

// One antagonistic joint (a rig file's [[joint]], sim.params.SimJoint): its two
// wires (board channels; a bends the angle toward +, b toward -), the channel whose
// encoder input reads its angle, and how the wires are mounted (sim/joint_model.py).
struct JointParams {
    uint8_t wire_a = 0;             // board channel of wire a
    uint8_t wire_b = 1;             // board channel of wire b
    uint8_t encoder_channel = 0;    // board channel whose encoder field carries the angle
    double counts_per_deg = 11.377778;  // the joint encoder: 4096 counts per turn
    double mount = 0.5;             // each wire's neutral strain, share of d/(2 r0), in (0, 1)
};

struct RigParams {       // sim.params.RigParams; the load is sim's default: none (sigma = 0)
    double tick_s = 0.002;          // plant step, s (the host loop's 500 Hz)
    double ambient_C = 22.0;        // room, °C
    double current_A = 2.0;         // supply current while a switch is closed, A
    ThermalParams thermal;
    RtdParams rtd;
    WireParams wire;
    EncoderParams encoder;
};

}  // namespace sma::plant

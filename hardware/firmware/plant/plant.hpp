// The rig in the loop: a plant model that stands in for the MAX31865 RTD
// converters and the solid-state relays on a board with neither (the QEMU
// build). The same model as sim/rig.py, per 2 ms tick and per wire:
//
//   dT/dt = a1(xbar) R I² s(t) - a2 (T - T_amb)      Eq. 11 with Eq. 12's a1
//
// integrated exactly for the tick-wise constant switch s; xbar is I² s averaged
// over the last power_window_s. The RTD lags the wire (first order), adds white
// noise and converts at conversion_hz; the converter's output is the MAX31865's
// 15-bit code (PT100, Callendar–Van Dusen, the board's 430 Ω reference), so the
// firmware reads it through the same rtd:: code -> °C path as on the real
// board. The encoder sees the true wire's strain (Eq. 7, 1, 2), except on the
// channels of a cannula's joints' encoders (add_joint; joint_plant.hpp): there
// it reads its joint's angle, balanced from its pair of hysteretic wires.
//
// Pure apart from the seeded noise generator it owns: no clock, no pins; the
// caller steps it once per tick with the outputs as they are.
#pragma once

#include <cstddef>
#include <cstdint>

#include "joint_plant.hpp"
#include "rig_params.hpp"

namespace sma::plant {

constexpr size_t MAX_WIRES = 8;
constexpr size_t MAX_WINDOW_TICKS = 1000;  // power window / tick; 1 s at 2 ms is 500

// The MAX31865's fault status bits the plant can raise (thresholds as the firmware sets them).
constexpr uint8_t FAULT_HIGH_THRESHOLD = 0x80;  // open RTD: the code reads at or near full scale
constexpr uint8_t FAULT_LOW_THRESHOLD = 0x40;   // shorted RTD

// xoshiro128++ with a splitmix64 seed, and Box–Muller: standard normal numbers.
class Noise {
public:
    explicit Noise(uint64_t seed);
    double normal();

private:
    uint32_t next();
    uint32_t s_[4] = {};
    double spare_ = 0.0;
    bool has_spare_ = false;
};

// Eq. 12: a1(x) in °C/J for the power parameter x = duty × I² (A²).
double a1(double x_A2, const ThermalParams& th);
// Eq. 7 (no load) then Eq. 1 and Eq. 2: the encoder's count with the true wire at T_C.
int32_t encoder_counts(double T_C, const RigParams& rig);

struct ConverterThresholds {
    uint16_t low_code = 0;       // below: FAULT_LOW_THRESHOLD
    uint16_t high_code = 32767;  // above: FAULT_HIGH_THRESHOLD
};

class Plant {
public:
    Plant(const RigParams& rig, size_t n_wires, uint64_t seed, ConverterThresholds thresholds);

    // One tick with these switches closed (bit i = wire i). Returns true when
    // a conversion completed at the end of this tick (every conversion_ticks()).
    bool step(uint8_t switches);

    // A [[joint]] on two of this plant's wires, its angle on `encoder_channel`'s encoder
    // (before the first step). False, and nothing added, for a bad one (see joint_error).
    bool add_joint(const JointParams& j);
    // Why a JointParams cannot be added to a plant of n_wires with these joints, or nullptr.
    static const char* joint_error(const JointParams& j, size_t n_wires, const JointParams* joints, size_t n_joints);
    size_t n_joints() const { return n_joints_; }
    bool joint_on(size_t ch) const { return joint_on_[ch] > 0; }  // a joint's encoder is on this channel
    const JointPlant& joint(size_t k) const { return joints_[k]; }

    // An open RTD on a wire from now on (fault injection: the element reads as infinite resistance).
    void open_rtd(size_t wire) { open_[wire] = true; }

    // The latest conversion, held between conversions, as the MAX31865 registers hold it.
    uint16_t rtd_code(size_t wire) const { return code_[wire]; }
    uint8_t rtd_fault(size_t wire) const { return fault_[wire]; }
    int32_t encoder(size_t ch) const {
        return joint_on_[ch] > 0 ? joints_[joint_on_[ch] - 1].counts() : counts_[ch];
    }

    double T_true_C(size_t wire) const { return rig_.ambient_C + rise_C_[wire]; }
    double lagged_C(size_t wire) const { return lagged_C_[wire]; }
    uint32_t ticks() const { return tick_; }
    uint32_t conversion_ticks() const { return conv_ticks_; }

private:
    void convert();

    RigParams rig_;
    size_t n_;
    Noise noise_;
    ConverterThresholds thresholds_;
    uint32_t window_ = 1;      // ticks in the power window
    uint32_t conv_ticks_ = 1;  // ticks per conversion
    double alpha_ = 0.0;       // e^(-a2 dt): exact step of Eq. 11's homogeneous part
    double beta_ = 0.0;        // (1 - alpha) / a2, s
    double gamma_ = 0.0;       // e^(-dt / lag): the RTD's lag per tick
    double power_A2_ = 0.0;    // I², A²
    uint32_t tick_ = 0;
    uint8_t history_[MAX_WINDOW_TICKS] = {};  // the switches of the last window_ ticks, a ring
    uint32_t on_ticks_[MAX_WIRES] = {};       // ticks each wire was on within the window
    double rise_C_[MAX_WIRES] = {};           // T - T_amb, °C
    double lagged_C_[MAX_WIRES] = {};         // the RTD element, °C
    uint16_t code_[MAX_WIRES] = {};
    uint8_t fault_[MAX_WIRES] = {};
    int32_t counts_[MAX_WIRES] = {};
    bool open_[MAX_WIRES] = {};
    JointPlant joints_[MAX_JOINTS];
    size_t n_joints_ = 0;
    uint8_t joint_on_[MAX_WIRES] = {};  // 1 + the joint whose encoder is on this channel, or 0
};

}  // namespace sma::plant

#include "plant.hpp"

#include <cmath>

#include "rtd.hpp"

namespace sma::plant {
namespace {

constexpr double PI = 3.14159265358979323846;

uint64_t splitmix64(uint64_t& x) {
    uint64_t z = (x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

uint32_t rotl(uint32_t x, int k) { return (x << k) | (x >> (32 - k)); }

}  // namespace

Noise::Noise(uint64_t seed) {
    uint64_t x = seed;
    for (int i = 0; i < 4; i += 2) {
        const uint64_t z = splitmix64(x);
        s_[i] = static_cast<uint32_t>(z);
        s_[i + 1] = static_cast<uint32_t>(z >> 32);
    }
}

uint32_t Noise::next() {
    const uint32_t result = rotl(s_[0] + s_[3], 7) + s_[0];
    const uint32_t t = s_[1] << 9;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 11);
    return result;
}

double Noise::normal() {
    if (has_spare_) {
        has_spare_ = false;
        return spare_;
    }
    // Box–Muller on two uniforms in (0, 1].
    const double u1 = (static_cast<double>(next()) + 1.0) / 4294967296.0;
    const double u2 = static_cast<double>(next()) / 4294967296.0;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * PI * u2);
}

double a1(double x_A2, const ThermalParams& th) {
    // Eq. 12
    return th.a1_c1 * std::exp(-th.a1_k1_per_A2 * x_A2) + th.a1_c2 * std::exp(-th.a1_k2_per_A2 * x_A2);
}

int32_t encoder_counts(double T_C, const RigParams& rig) {
    const WireParams& w = rig.wire;
    const EncoderParams& e = rig.encoder;
    // Eq. 7 with no load: xi = exp(a_A (A_s - T)), clipped to 1; a_A puts xi = 0.01 at A_f.
    const double a_A = std::log(100.0) / (w.A_f_C - w.A_s_C);  // 1/°C
    const double expo = a_A * (w.A_s_C - T_C);
    const double xi = std::exp(expo < 0.0 ? expo : 0.0);
    const double eps = w.eps_L * xi;  // Eq. 3 at sigma = sigma0 = 0: the strain still to recover
    const double kappa = 1.0 / w.r0_cm - 2.0 * eps / w.d_cm;  // Eq. 1, 1/cm
    // Eq. 2 solved for the angle on the branch through theta = 0 (sim/geometry.py).
    const double A = 2.0 * e.L_cm * kappa * e.x_cm;
    const double B = 2.0 * e.L_cm * (kappa * e.y_cm - 1.0);
    const double C = 2.0 * e.y_cm - kappa * (e.L_cm * e.L_cm + e.x_cm * e.x_cm + e.y_cm * e.y_cm);
    double ratio = C / std::hypot(A, B);
    if (ratio > 1.0) ratio = 1.0;
    if (ratio < -1.0) ratio = -1.0;
    const double theta = std::atan2(B, A) + std::acos(ratio);  // rad
    return static_cast<int32_t>(std::nearbyint(theta * e.counts_per_rev / (2.0 * PI)));  // half to even, as np.rint
}

Plant::Plant(const RigParams& rig, size_t n_wires, uint64_t seed, ConverterThresholds thresholds)
    : rig_(rig), n_(n_wires > MAX_WIRES ? MAX_WIRES : n_wires), noise_(seed), thresholds_(thresholds) {
    const double dt = rig_.tick_s;
    const long win = std::lround(rig_.thermal.power_window_s / dt);
    window_ = static_cast<uint32_t>(win < 1 ? 1 : (win > static_cast<long>(MAX_WINDOW_TICKS) ? MAX_WINDOW_TICKS : win));
    const long conv = std::lround(1.0 / (rig_.rtd.conversion_hz * dt));
    conv_ticks_ = static_cast<uint32_t>(conv < 1 ? 1 : conv);
    alpha_ = std::exp(-rig_.thermal.a2_per_s * dt);
    beta_ = (1.0 - alpha_) / rig_.thermal.a2_per_s;
    gamma_ = rig_.rtd.lag_s > 0.0 ? std::exp(-dt / rig_.rtd.lag_s) : 0.0;
    power_A2_ = rig_.current_A * rig_.current_A;
    for (size_t w = 0; w < n_; ++w) {
        lagged_C_[w] = rig_.ambient_C;  // at rest at ambient; the registers hold a first, noiseless conversion
        code_[w] = rtd::ohm_to_code(rtd::celsius_to_ohm(rig_.ambient_C));
        counts_[w] = encoder_counts(rig_.ambient_C, rig_);
    }
}

bool Plant::step(uint8_t switches) {
    const uint32_t slot = tick_ % window_;
    const uint8_t leaving = history_[slot];
    history_[slot] = switches;
    for (size_t w = 0; w < n_; ++w) {
        const uint32_t on = (switches >> w) & 1u;
        on_ticks_[w] = on_ticks_[w] + on - ((leaving >> w) & 1u);
        double u = 0.0;  // heating rate a1(xbar) R I² s, °C/s
        if (on != 0) {
            const double xbar = power_A2_ * on_ticks_[w] / window_;  // A², the window ends at this tick
            u = a1(xbar, rig_.thermal) * rig_.thermal.R_ohm * power_A2_;
        }
        rise_C_[w] = alpha_ * rise_C_[w] + beta_ * u;  // Eq. 11, exact for a tick-wise constant input
        lagged_C_[w] = (1.0 - gamma_) * T_true_C(w) + gamma_ * lagged_C_[w];
    }
    ++tick_;
    const bool block_end = tick_ % BALANCE_TICKS == 0;
    for (size_t k = 0; k < n_joints_; ++k) {
        const JointParams& j = joints_[k].params();
        joints_[k].track(T_true_C(j.wire_a), T_true_C(j.wire_b), ((switches >> j.wire_a) & 1u) != 0,
                         ((switches >> j.wire_b) & 1u) != 0, block_end);
    }
    for (size_t k = 0; k < n_joints_; ++k) {
        if (joints_[k].solve_one()) break;  // one equilibrium per tick at most
    }
    if (tick_ % conv_ticks_ != 0) return false;
    convert();
    return true;
}

const char* Plant::joint_error(const JointParams& j, size_t n_wires, const JointParams* joints, size_t n_joints) {
    if (n_joints >= MAX_JOINTS) return "at most 4 joints";
    if (j.wire_a >= n_wires || j.wire_b >= n_wires) return "a joint's wire channel is not on the board";
    if (j.wire_a == j.wire_b) return "a joint's two wires must be on different channels";
    if (j.encoder_channel >= n_wires) return "a joint's encoder channel is not on the board";
    if (!(std::isfinite(j.counts_per_deg) && j.counts_per_deg > 0.0)) return "counts_per_deg must be > 0";
    if (!(j.mount > 0.0 && j.mount < 1.0)) return "a joint's mount must be in (0, 1)";
    for (size_t k = 0; k < n_joints; ++k) {
        const JointParams& o = joints[k];
        if (j.wire_a == o.wire_a || j.wire_a == o.wire_b || j.wire_b == o.wire_a || j.wire_b == o.wire_b)
            return "a wire channel is in two joints";
        if (j.encoder_channel == o.encoder_channel) return "two joints on one encoder channel";
    }
    return nullptr;
}

bool Plant::add_joint(const JointParams& j) {
    JointParams have[MAX_JOINTS];
    for (size_t k = 0; k < n_joints_; ++k) have[k] = joints_[k].params();
    if (joint_error(j, n_, have, n_joints_) != nullptr) return false;
    joints_[n_joints_] = JointPlant(j, rig_.wire);
    joint_on_[j.encoder_channel] = static_cast<uint8_t>(n_joints_ + 1);
    ++n_joints_;
    return true;
}

void Plant::convert() {
    for (size_t w = 0; w < n_; ++w) {
        // The sim draws noise every tick but only samples it at conversions: the same thing.
        const double T = lagged_C_[w] + rig_.rtd.noise_C * (rig_.rtd.noise_C > 0.0 ? noise_.normal() : 0.0);
        const uint16_t code = open_[w] ? uint16_t{32767} : rtd::ohm_to_code(rtd::celsius_to_ohm(T));
        code_[w] = code;
        uint8_t fault = 0;
        if (code > thresholds_.high_code) fault |= FAULT_HIGH_THRESHOLD;
        if (code < thresholds_.low_code) fault |= FAULT_LOW_THRESHOLD;
        fault_[w] = fault;
        counts_[w] = encoder_counts(T_true_C(w), rig_);
    }
}

}  // namespace sma::plant

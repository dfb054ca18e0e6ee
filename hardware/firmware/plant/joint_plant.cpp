#include "joint_plant.hpp"

#include <cmath>

namespace sma::plant {
namespace {

constexpr double PI = 3.14159265358979323846;
constexpr double DEG_TO_RAD = PI / 180.0;  // math.degrees(x) is x / (pi/180)

}  // namespace

JointPlant::JointPlant(const JointParams& p, const WireParams& wire) : p_(p) {
    geom_.wire = wire;
    geom_.mount = p.mount;
    state_ = joint_model::assembled(geom_);
    reset_block();
}

void JointPlant::reset_block() {
    block_tick_ = 0;
    heated_[0] = heated_[1] = false;
    peak_C_[0] = peak_C_[1] = -HUGE_VAL;
}

void JointPlant::track(double T_a_C, double T_b_C, bool on_a, bool on_b, bool block_end) {
    const double T[2] = {T_a_C, T_b_C};
    heated_[0] = heated_[0] || on_a;
    heated_[1] = heated_[1] || on_b;
    for (int w = 0; w < 2; ++w) {
        if (T[w] > peak_C_[w]) {  // strictly: the first hottest tick, as np.argmax
            peak_C_[w] = T[w];
            peak_[w] = Pair{T_a_C, T_b_C, block_tick_};
        }
    }
    const Pair last{T_a_C, T_b_C, block_tick_};
    ++block_tick_;
    if (!block_end) return;
    // SimDriver._balance: skip a joint at rest (off, and within STEADY_C of its last balance).
    const bool moved = std::fabs(T_a_C - balanced_at_C_[0]) > STEADY_C || std::fabs(T_b_C - balanced_at_C_[1]) > STEADY_C;
    if (heated_[0] || heated_[1] || !balanced_once_ || moved) {
        while (pending()) solve_one();  // never the case at <= 12 balances per 100 ticks; bounded anyway
        // balance_block: sorted({argmax of each heated wire} | {the last tick}).
        n_queued_ = next_ = 0;
        Pair ticks[3];
        uint32_t n = 0;
        for (int w = 0; w < 2; ++w) if (heated_[w]) ticks[n++] = peak_[w];
        ticks[n++] = last;
        for (uint32_t i = 0; i < n; ++i) {  // insertion sort by tick, duplicates dropped
            bool dup = false;
            for (uint32_t j = 0; j < n_queued_; ++j) dup = dup || queue_[j].tick == ticks[i].tick;
            if (dup) continue;
            uint32_t k = n_queued_++;
            while (k > 0 && queue_[k - 1].tick > ticks[i].tick) {
                queue_[k] = queue_[k - 1];
                --k;
            }
            queue_[k] = ticks[i];
        }
        balanced_once_ = true;
        balanced_at_C_[0] = T_a_C;
        balanced_at_C_[1] = T_b_C;
    }
    reset_block();
}

bool JointPlant::solve_one() {
    if (!pending()) return false;
    const Pair& at = queue_[next_++];
    joint_model::JointState out;
    if (joint_model::equilibrium(state_, at.T_a_C, at.T_b_C, geom_, 0.0, out)) {
        state_ = out;
    } else {
        ++failed_;
    }
    if (!pending()) {
        published_rad_ = state_.angle_rad;
        counts_ = static_cast<int32_t>(std::nearbyint(state_.angle_rad / DEG_TO_RAD * p_.counts_per_deg));
    }
    return true;
}

}  // namespace sma::plant

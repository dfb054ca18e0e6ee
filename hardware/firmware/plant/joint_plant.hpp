// The joints of a cannula in the rig in the loop: each [[joint]]'s two wires
// keep the plant's thermal model (plant.hpp), and every BALANCE_TICKS the joint
// is balanced from their true temperatures as smalab.hardware.sim_driver does it
// (SimDriver._balance, with sim.joint_plant.balance_block): at the tick where
// each wire heated in the block was hottest (its on-window's end) and at the
// block's end, in tick order, so the transformation sees each heating's peak;
// a joint whose wires stayed off and moved less than STEADY_C since its last
// balance is not balanced again. Its encoder reads the angle of the last
// balance in whole counts (round half to even, as Python's round).
//
// Bounded per tick: a block's balances (at most 3 per joint) are queued with
// their temperatures and solved one per tick, so a pass does at most one
// equilibrium (one Brent solve); a joint's count is published when its last
// queued balance is solved, at most 3 K - 1 ticks (22 ms for K = 4) after the
// block's end. No allocation: K <= MAX_JOINTS.
#pragma once

#include <cstddef>
#include <cstdint>

#include "joint_model.hpp"
#include "rig_params.hpp"

namespace sma::plant {

constexpr size_t MAX_JOINTS = 4;
constexpr uint32_t BALANCE_TICKS = 100;  // sim_driver.BALANCE_S = 0.2 s at 2 ms (10 conversions)
constexpr double STEADY_C = 0.002;       // sim_driver.STEADY_C, °C

class JointPlant {
public:
    JointPlant() = default;
    JointPlant(const JointParams& p, const WireParams& wire);

    // The end of one plant tick: the pair's true temperatures (°C) and whether each was on.
    // `block_end`: this tick ends a balance block (the plant's tick count % BALANCE_TICKS == 0).
    void track(double T_a_C, double T_b_C, bool on_a, bool on_b, bool block_end);
    // Solves one queued balance, if any; true if it did.
    bool solve_one();
    bool pending() const { return next_ < n_queued_; }

    const JointParams& params() const { return p_; }
    int32_t counts() const { return counts_; }       // the encoder: the published balance
    double angle_rad() const { return published_rad_; }
    const joint_model::JointState& state() const { return state_; }
    uint32_t failed_balances() const { return failed_; }  // no root in the bracket (the joint held)

private:
    struct Pair {
        double T_a_C = 0.0, T_b_C = 0.0;
        uint32_t tick = 0;  // within the block
    };
    void reset_block();

    JointParams p_;
    joint_model::Geometry geom_;
    joint_model::JointState state_;
    int32_t counts_ = 0;
    double published_rad_ = 0.0;
    uint32_t failed_ = 0;
    // This block so far.
    uint32_t block_tick_ = 0;
    bool heated_[2] = {false, false};
    double peak_C_[2] = {0.0, 0.0};
    Pair peak_[2];  // both temperatures at each wire's first hottest tick
    // The balances queued at the block's end, in tick order.
    Pair queue_[3];
    uint32_t n_queued_ = 0, next_ = 0;
    bool balanced_once_ = false;
    double balanced_at_C_[2] = {0.0, 0.0};
};

}  // namespace sma::plant

// The cannula's joints in the rig in the loop (plant/hysteresis, joint_model,
// joint_plant): the one-way wire's own checks, the joint's balance, and the
// plant's bookkeeping. Their agreement with sim/ itself is checked from Python
// (tests/hardware/test_firmware_plant.py, plant_joints).
#include <gtest/gtest.h>

#include <cmath>

#include "hysteresis.hpp"
#include "joint_model.hpp"
#include "plant.hpp"
#include "rtd.hpp"

using namespace sma::plant;

namespace {

ConverterThresholds board_thresholds() {
    ConverterThresholds t;
    t.low_code = sma::rtd::ohm_to_code(18.0);
    t.high_code = sma::rtd::ohm_to_code(281.0);
    return t;
}

RigParams quiet_rig() {
    RigParams rig;
    rig.rtd.noise_C = 0.0;
    return rig;
}

JointParams joint(uint8_t a, uint8_t b, uint8_t enc) {
    JointParams j;
    j.wire_a = a;
    j.wire_b = b;
    j.encoder_channel = enc;
    return j;
}

// PWM: `mask` on for on_ticks of every period_ticks, for n periods.
void pwm(Plant& p, uint8_t mask, int on_ticks, int period_ticks, int n) {
    for (int i = 0; i < n; ++i)
        for (int k = 0; k < period_ticks; ++k) p.step(k < on_ticks ? mask : 0);
}

}  // namespace

TEST(Hysteresis, AHeatCoolCycleWithNoLoadRecoversTheArcAndKeepsIt) {
    const WireParams w;
    hysteresis::WireState s = hysteresis::assembled(0.01, w);
    EXPECT_NEAR(hysteresis::strain(s, 0.0, w), 0.01, 1e-15);
    s = hysteresis::respond(s, 90.0, 0.0, w);  // above A_f: austenite
    EXPECT_LT(s.xi, 0.001);
    EXPECT_LT(hysteresis::strain(s, 0.0, w), 1e-4);
    s = hysteresis::respond(s, 22.0, 0.0, w);  // below M_f: martensite again, but twinned
    EXPECT_GT(s.xi, 0.99);
    EXPECT_LT(hysteresis::strain(s, 0.0, w), 1e-4);  // one-way: it keeps the arc
}

TEST(Hysteresis, APartialHeatingTurnsAndReturnsInsideTheOuterLoop) {
    const WireParams w;
    hysteresis::WireState s = hysteresis::assembled(0.01, w);
    s = hysteresis::respond(s, 50.0, 0.0, w);  // part-way between A_s and A_f
    const double half = s.xi;
    EXPECT_GT(half, 0.1);
    EXPECT_LT(half, 0.9);
    s = hysteresis::respond(s, 45.0, 0.0, w);  // cooling above M_s: nothing transforms
    EXPECT_DOUBLE_EQ(s.xi, half);
    s = hysteresis::respond(s, 50.0, 0.0, w);  // back to where it turned: the same
    EXPECT_DOUBLE_EQ(s.xi, half);
}

TEST(JointModel, ColdAndUnloadedTheJointStaysAtItsNeutralAngle) {
    joint_model::Geometry g;
    const joint_model::JointState s0 = joint_model::assembled(g);
    joint_model::JointState s;
    ASSERT_TRUE(joint_model::equilibrium(s0, 22.0, 22.0, g, 0.0, s));
    EXPECT_NEAR(s.angle_rad, 0.0, 1e-9);
    EXPECT_NEAR(s.sigma_a_MPa, s.sigma_b_MPa, 1e-9);  // S sigma_a - S sigma_b = 0
}

TEST(JointModel, HeatingWireABendsTowardItAndTheMomentsBalance) {
    joint_model::Geometry g;
    joint_model::JointState s;
    ASSERT_TRUE(joint_model::equilibrium(joint_model::assembled(g), 80.0, 22.0, g, 0.0, s));
    EXPECT_GT(s.angle_rad * 180.0 / M_PI, 5.0);
    EXPECT_NEAR(s.sigma_a_MPa, s.sigma_b_MPa, 1e-6);
    joint_model::JointState back;  // then b: the joint swings the other way
    ASSERT_TRUE(joint_model::equilibrium(s, 22.0, 80.0, g, 0.0, back));
    EXPECT_LT(back.angle_rad, 0.0);
}

TEST(JointPlant, TheEncoderChannelReadsTheJointAndFollowsTheHeatedWire) {
    Plant p(quiet_rig(), 4, 0, board_thresholds());
    ASSERT_TRUE(p.add_joint(joint(0, 1, 0)));
    ASSERT_TRUE(p.add_joint(joint(2, 3, 1)));
    pwm(p, 0x1, 60, 100, 100);  // wire 0 at 60 % for 20 s
    const int32_t up = p.encoder(0);
    EXPECT_GT(up, static_cast<int32_t>(5 * 11.377778));  // more than 5°
    EXPECT_EQ(p.encoder(0), static_cast<int32_t>(std::nearbyint(p.joint(0).angle_rad() * 180.0 / M_PI * 11.377778)));
    EXPECT_EQ(p.encoder(1), 0);  // joint 1 never heated
    pwm(p, 0x2, 60, 100, 100);  // the antagonist
    EXPECT_LT(p.encoder(0), up);
    EXPECT_EQ(p.joint(0).failed_balances(), 0u);
    EXPECT_NE(p.encoder(2), p.encoder(0));  // channel 2 carries its wire's own strain encoder
}

TEST(JointPlant, ABlocksBalancesAreSolvedOnePerTickAndPublishedTogether) {
    Plant p(quiet_rig(), 8, 0, board_thresholds());
    for (uint8_t k = 0; k < 4; ++k) ASSERT_TRUE(p.add_joint(joint(2 * k, 2 * k + 1, k)));
    // Every wire a heated in the block: each joint queues its peak and its end (2 balances).
    for (uint32_t k = 0; k < BALANCE_TICKS - 1; ++k) p.step(k < 30 ? 0x55 : 0x00);
    for (size_t j = 0; j < 4; ++j) EXPECT_FALSE(p.joint(j).pending());
    p.step(0);  // the block's end: 8 balances queued, one solved
    int ticks = 1;
    while (p.joint(3).pending()) {
        p.step(0);
        ++ticks;
    }
    EXPECT_EQ(ticks, 8);  // 4 joints x 2 balances, one a tick
    for (size_t j = 0; j < 4; ++j) {
        EXPECT_FALSE(p.joint(j).pending());
        EXPECT_EQ(p.joint(j).angle_rad(), p.joint(j).state().angle_rad);  // published
    }
}

TEST(JointPlant, AJointAtRestIsNotBalancedAgain) {
    Plant p(quiet_rig(), 2, 0, board_thresholds());
    ASSERT_TRUE(p.add_joint(joint(0, 1, 0)));
    for (uint32_t k = 0; k < BALANCE_TICKS; ++k) p.step(0);
    EXPECT_FALSE(p.joint(0).pending());  // the first block is balanced: at once, one balance
    for (uint32_t k = 0; k < BALANCE_TICKS - 1; ++k) p.step(0);
    p.step(0);  // a block at the room: nothing queued
    EXPECT_FALSE(p.joint(0).pending());
    EXPECT_EQ(p.encoder(0), 0);
}

TEST(JointPlant, BadJointsAreRefusedInWords) {
    Plant p(quiet_rig(), 8, 0, board_thresholds());
    JointParams ok[1] = {joint(0, 1, 0)};
    EXPECT_STREQ(Plant::joint_error(joint(0, 0, 0), 8, nullptr, 0), "a joint's two wires must be on different channels");
    EXPECT_STREQ(Plant::joint_error(joint(0, 8, 0), 8, nullptr, 0), "a joint's wire channel is not on the board");
    EXPECT_STREQ(Plant::joint_error(joint(2, 3, 9), 8, nullptr, 0), "a joint's encoder channel is not on the board");
    EXPECT_STREQ(Plant::joint_error(joint(1, 2, 3), 8, ok, 1), "a wire channel is in two joints");
    EXPECT_STREQ(Plant::joint_error(joint(2, 3, 0), 8, ok, 1), "two joints on one encoder channel");
    JointParams m = joint(2, 3, 1);
    m.mount = 1.0;
    EXPECT_STREQ(Plant::joint_error(m, 8, ok, 1), "a joint's mount must be in (0, 1)");
    m = joint(2, 3, 1);
    m.counts_per_deg = 0.0;
    EXPECT_STREQ(Plant::joint_error(m, 8, ok, 1), "counts_per_deg must be > 0");
    for (uint8_t k = 0; k < 4; ++k) ASSERT_TRUE(p.add_joint(joint(2 * k, 2 * k + 1, k)));
    EXPECT_FALSE(p.add_joint(joint(0, 1, 5)));
    EXPECT_EQ(p.n_joints(), 4u);
}

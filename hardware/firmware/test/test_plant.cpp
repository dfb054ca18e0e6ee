// The rig-in-the-loop plant (plant/): Eq. 11/12 per tick, the RTD's lag,
// noise and conversion rate, the encoder. Its agreement with sim/ itself is
// checked from Python (tests/hardware/test_firmware_plant.py); these are the
// model's own properties.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "board.hpp"
#include "plant.hpp"
#include "rtd.hpp"

using namespace sma;

namespace {

plant::ConverterThresholds board_thresholds() {
    plant::ConverterThresholds t;
    t.low_code = rtd::ohm_to_code(18.0);
    t.high_code = rtd::ohm_to_code(281.0);
    return t;
}

plant::RigParams quiet_rig() {
    plant::RigParams rig;
    rig.rtd.noise_C = 0.0;
    return rig;
}

double reading_C(const plant::Plant& p, size_t w) { return rtd::code_to_centi_C(p.rtd_code(w)) / 100.0; }

}  // namespace

TEST(Plant, AtRestItReadsTheRoom) {
    plant::Plant p(quiet_rig(), 2, 0, board_thresholds());
    for (int k = 0; k < 5000; ++k) p.step(0);
    EXPECT_NEAR(p.T_true_C(0), 22.0, 1e-12);
    EXPECT_NEAR(reading_C(p, 1), 22.0, 0.02);  // one converter code is about 0.034 °C
    EXPECT_EQ(p.rtd_fault(0), 0);
}

TEST(Plant, AlwaysOnSettlesAtTheSteadyRiseOfEq11And12) {
    const plant::RigParams rig = quiet_rig();
    plant::Plant p(rig, 1, 0, board_thresholds());
    const double x = rig.current_A * rig.current_A;  // duty 1: x = I², A²
    const double rise = plant::a1(x, rig.thermal) / rig.thermal.a2_per_s * rig.thermal.R_ohm * x;  // °C
    for (int k = 0; k < 150000; ++k) p.step(1);  // 300 s, 14 time constants
    EXPECT_NEAR(p.T_true_C(0) - rig.ambient_C, rise, 1e-3);
    EXPECT_NEAR(rise, 64.95, 0.01);  // the paper's rig at 2 A
}

TEST(Plant, FirstOrderStepOfEq11WithTheRtdLagBehind) {
    const plant::RigParams rig = quiet_rig();
    plant::Plant p(rig, 1, 0, board_thresholds());
    const double x = rig.current_A * rig.current_A;
    const double rise = plant::a1(x, rig.thermal) / rig.thermal.a2_per_s * rig.thermal.R_ohm * x;
    const int ticks = 5000;  // 10 s; the power window (1 s) is full after 500 ticks
    for (int k = 0; k < ticks; ++k) p.step(1);
    const double t = ticks * rig.tick_s;
    // After the first second the window is full and a1 constant: close to the step response.
    EXPECT_NEAR(p.T_true_C(0) - rig.ambient_C, rise * (1.0 - std::exp(-rig.thermal.a2_per_s * t)), 1.5);
    EXPECT_LT(p.lagged_C(0), p.T_true_C(0));  // heating: the element lags below the wire
    EXPECT_GT(p.lagged_C(0), p.T_true_C(0) - 1.0);
}

TEST(Plant, ConvertsEveryTenTicksAndHoldsBetween) {
    plant::RigParams rig = quiet_rig();
    plant::Plant p(rig, 1, 0, board_thresholds());
    EXPECT_EQ(p.conversion_ticks(), 10u);  // 50 Hz at 2 ms
    std::vector<int> converted;
    uint16_t held = p.rtd_code(0);
    for (int k = 1; k <= 100; ++k) {
        const bool c = p.step(1);
        if (c) converted.push_back(k);
        if (!c) {
            EXPECT_EQ(p.rtd_code(0), held) << k;
        }
        held = p.rtd_code(0);
    }
    EXPECT_EQ(converted, (std::vector<int>{10, 20, 30, 40, 50, 60, 70, 80, 90, 100}));
}

TEST(Plant, NoiseHasTheRtdSigmaOnTopOfTheConverterStep) {
    plant::Plant p(plant::RigParams{}, 1, 7, board_thresholds());
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    for (int k = 0; k < 200000; ++k) {
        if (!p.step(0)) continue;
        const double r = reading_C(p, 0);
        sum += r;
        sum2 += r * r;
        ++n;
    }
    const double mean = sum / n;
    const double sd = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(mean, 22.0, 0.003);
    // sqrt(0.02² + q²/12), q = one code ≈ 0.034 °C: 0.0223 °C
    EXPECT_NEAR(sd, 0.0223, 0.0015);
}

TEST(Plant, TheSameSeedGivesTheSameReadings) {
    plant::Plant a(plant::RigParams{}, 1, 3, board_thresholds());
    plant::Plant b(plant::RigParams{}, 1, 3, board_thresholds());
    plant::Plant c(plant::RigParams{}, 1, 4, board_thresholds());
    int differ = 0;
    for (int k = 0; k < 1000; ++k) {
        a.step(1);
        b.step(1);
        c.step(1);
        ASSERT_EQ(a.rtd_code(0), b.rtd_code(0));
        differ += a.rtd_code(0) != c.rtd_code(0);
    }
    EXPECT_GT(differ, 10);
}

TEST(Plant, EachWireHeatsOnlyFromItsOwnSwitch) {
    plant::Plant p(quiet_rig(), 3, 0, board_thresholds());
    for (int k = 0; k < 2500; ++k) p.step(0b010);
    EXPECT_NEAR(p.T_true_C(0), 22.0, 1e-12);
    EXPECT_GT(p.T_true_C(1), 30.0);
    EXPECT_NEAR(p.T_true_C(2), 22.0, 1e-12);
}

TEST(Plant, AnOpenRtdReadsFullScaleWithTheHighThresholdFaultAndTheBoardTrips) {
    plant::Plant p(quiet_rig(), 1, 0, board_thresholds());
    p.open_rtd(0);
    while (!p.step(0)) {
    }
    EXPECT_EQ(p.rtd_fault(0), plant::FAULT_HIGH_THRESHOLD);
    ChannelReading r;
    r.T_centi_C = rtd::code_to_centi_C(p.rtd_code(0));
    r.rtd_fault = p.rtd_fault(0);
    BoardInfo info;
    Board board(info, 0);
    board.on_conversion(&r, 20);
    EXPECT_NE(board.state() & STATE_SENSOR_TRIPPED, 0);
}

TEST(Plant, TheEncoderTurnsAsTheWireRecoversItsArc) {
    const plant::RigParams rig;
    const int32_t cold = plant::encoder_counts(22.0, rig);   // martensite: nearly straight
    const int32_t hot = plant::encoder_counts(90.0, rig);    // austenite: the annealed arc
    EXPECT_EQ(cold, plant::encoder_counts(rig.wire.A_s_C, rig));  // nothing moves below A_s (Eq. 7)
    EXPECT_GT(std::abs(hot - cold), 100);
    int32_t prev = cold;
    for (double T = 40.0; T <= 90.0; T += 1.0) {  // monotonic through the transformation
        const int32_t c = plant::encoder_counts(T, rig);
        EXPECT_GE((c - prev) * (hot - cold), 0) << T;
        prev = c;
    }
}

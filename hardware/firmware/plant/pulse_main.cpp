// plant_pulse WIDTH_MS PERIOD_MS DURATION_S [noise_C] [seed]: the plant
// (plant.hpp, default rig) driven open loop, one switch pulse of WIDTH_MS at
// the start of every PERIOD_MS, for DURATION_S. Prints one line per conversion:
//   tick T_true_C lagged_C T_meas_C encoder_counts
// where T_meas_C is the converter's code read back as the firmware reads it
// (rtd::code_to_centi_C). For the comparison with sim/ in the Python tests.
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "plant.hpp"
#include "rtd.hpp"

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: plant_pulse WIDTH_MS PERIOD_MS DURATION_S [noise_C] [seed]\n");
        return 2;
    }
    const long width_ms = std::atol(argv[1]);
    const long period_ms = std::atol(argv[2]);
    const double duration_s = std::atof(argv[3]);
    sma::plant::RigParams rig;
    if (argc > 4) rig.rtd.noise_C = std::atof(argv[4]);
    const unsigned long seed = argc > 5 ? std::strtoul(argv[5], nullptr, 10) : 0;
    sma::plant::ConverterThresholds th;
    th.low_code = sma::rtd::ohm_to_code(18.0);
    th.high_code = sma::rtd::ohm_to_code(281.0);
    sma::plant::Plant plant(rig, 1, seed, th);
    const long tick_ms = std::lround(rig.tick_s * 1000.0);
    const long n = std::lround(duration_s / rig.tick_s);
    for (long k = 0; k < n; ++k) {
        const long t_ms = (k * tick_ms) % period_ms;
        const bool on = t_ms < width_ms;
        if (plant.step(on ? 1 : 0)) {
            const double meas = sma::rtd::code_to_centi_C(plant.rtd_code(0)) / 100.0;
            std::printf("%lu %.9f %.9f %.2f %ld\n", static_cast<unsigned long>(plant.ticks()), plant.T_true_C(0),
                        plant.lagged_C(0), meas, static_cast<long>(plant.encoder(0)));
        }
    }
    return 0;
}

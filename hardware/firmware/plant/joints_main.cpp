// plant_joints N_WIRES A,B,ENC[,COUNTS_PER_DEG[,MOUNT]]...: the plant (plant.hpp,
// default rig, noise off) with these joints, driven open loop by the schedule on
// stdin: lines "TICKS MASK" (MASK in hex, bit i = channel i), one after another.
// Prints one line per conversion:
//   tick T_true_C[0..N_WIRES) then per joint: angle_rad counts
// the angle the joint's encoder reads (its last balance, published). For the
// comparison with smalab.hardware.sim_driver in tests/hardware/test_firmware_plant.py.
#include <cstdio>
#include <cstdlib>

#include "plant.hpp"
#include "rtd.hpp"

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: plant_joints N_WIRES A,B,ENC[,COUNTS_PER_DEG[,MOUNT]]... < schedule\n");
        return 2;
    }
    const long n_wires = std::atol(argv[1]);
    if (n_wires < 2 || n_wires > static_cast<long>(sma::plant::MAX_WIRES)) {
        std::fprintf(stderr, "plant_joints: N_WIRES must be 2..8\n");
        return 2;
    }
    sma::plant::RigParams rig;
    rig.rtd.noise_C = 0.0;
    sma::plant::ConverterThresholds th;
    th.low_code = sma::rtd::ohm_to_code(18.0);
    th.high_code = sma::rtd::ohm_to_code(281.0);
    sma::plant::Plant plant(rig, static_cast<size_t>(n_wires), 0, th);
    for (int i = 2; i < argc; ++i) {
        sma::plant::JointParams j;
        unsigned a = 0, b = 0, e = 0;
        const int got = std::sscanf(argv[i], "%u,%u,%u,%lf,%lf", &a, &b, &e, &j.counts_per_deg, &j.mount);
        j.wire_a = static_cast<uint8_t>(a);
        j.wire_b = static_cast<uint8_t>(b);
        j.encoder_channel = static_cast<uint8_t>(e);
        if (got < 3 || a > 255 || b > 255 || e > 255 || !plant.add_joint(j)) {
            std::fprintf(stderr, "plant_joints: bad joint %s\n", argv[i]);
            return 2;
        }
    }
    long ticks = 0;
    unsigned mask = 0;
    while (std::scanf("%ld %x", &ticks, &mask) == 2) {
        for (long k = 0; k < ticks; ++k) {
            if (!plant.step(static_cast<uint8_t>(mask))) continue;
            std::printf("%lu", static_cast<unsigned long>(plant.ticks()));
            for (long w = 0; w < n_wires; ++w) std::printf(" %.9f", plant.T_true_C(static_cast<size_t>(w)));
            for (size_t j = 0; j < plant.n_joints(); ++j) {
                std::printf(" %.12e %ld", plant.joint(j).angle_rad(), static_cast<long>(plant.joint(j).counts()));
            }
            std::printf("\n");
        }
    }
    return 0;
}

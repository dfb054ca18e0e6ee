// The emulated board's start-up options, read from QEMU's semihosting command
// line (-semihosting-config enable=on,target=native,arg=sma,arg=channels=2,...):
// what the Python emulator takes as --channels, --seed, --ambient, --noise,
// --no-encoder and --corrupt-every, a fault to inject, and a cannula's joints
// (joint=A:B:ENC[:COUNTS_PER_DEG[:MOUNT]], up to 4; run-qemu's --joint).
#pragma once

#include <cstdint>

#include "rig_params.hpp"

namespace qemu_board {

struct Options {
    uint8_t channels = 1;        // wires on the board, 1..8
    bool has_encoder = true;
    uint32_t seed = 0;           // the plant's noise
    double ambient_C = 22.0;     // the room, °C
    double noise_C = 0.02;       // RTD noise, sd, °C
    uint32_t corrupt_every = 0;  // corrupt every Nth frame sent to the host (0: none)
    uint32_t open_rtd_ms = 0;    // channel 0's RTD goes open this many ms after power-on (0: never)
    uint32_t loadtest_ms = 0;    // the loop-load measurement: its own host for this long, then exit (0: off)
    // The joints, in order (their channels are checked against `channels` by the plant).
    sma::plant::JointParams joints[4];
    uint8_t n_joints = 0;
};

// Semihosting SYS_EXIT: QEMU exits with status 0 (the measurement is over).
[[noreturn]] void semihosting_exit();

// Parses "key=value" words separated by spaces; unknown words and bad values are
// ignored (the defaults stay) and counted.
Options parse_options(const char* cmdline, uint32_t& ignored);

// The semihosting command line into buf (NUL-terminated); false if there is none.
bool semihosting_cmdline(char* buf, uint32_t cap);

}  // namespace qemu_board

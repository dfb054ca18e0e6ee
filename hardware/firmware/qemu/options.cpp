#include "options.hpp"

#include <cstring>

namespace qemu_board {
namespace {

// ARM semihosting (BKPT 0xAB on M-profile); QEMU answers it with -semihosting-config enable=on.
int semihost(int op, void* arg) {
    register int r0 asm("r0") = op;
    register void* r1 asm("r1") = arg;
    asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

constexpr int SYS_GET_CMDLINE = 0x15;
constexpr int SYS_EXIT = 0x18;
constexpr uint32_t ADP_STOPPED_APPLICATION_EXIT = 0x20026;

// Decimal only, no libc: strtod would pull newlib's allocator into the image.
bool parse_u32(const char* s, uint32_t& out) {
    if (*s == '\0') return false;
    uint64_t v = 0;
    for (; *s != '\0'; ++s) {
        if (*s < '0' || *s > '9') return false;
        v = v * 10u + static_cast<uint32_t>(*s - '0');
        if (v > 0xFFFFFFFFull) return false;
    }
    out = static_cast<uint32_t>(v);
    return true;
}

// [-]digits[.digits]
bool parse_double(const char* s, double& out) {
    bool negative = false;
    if (*s == '-') {
        negative = true;
        ++s;
    }
    double v = 0.0;
    bool any = false;
    for (; *s >= '0' && *s <= '9'; ++s, any = true) v = v * 10.0 + (*s - '0');
    if (*s == '.') {
        double scale = 0.1;
        for (++s; *s >= '0' && *s <= '9'; ++s, any = true, scale *= 0.1) v += (*s - '0') * scale;
    }
    if (!any || *s != '\0') return false;
    out = negative ? -v : v;
    return true;
}

// A:B:ENC[:COUNTS_PER_DEG[:MOUNT]]: channels 0..7, the rest as parse_double; ranges are the plant's.
bool parse_joint(const char* s, sma::plant::JointParams& j) {
    char field[5][16];
    int n = 0;
    size_t len = 0;
    for (;; ++s) {
        if (*s == ':' || *s == '\0') {
            if (n >= 5) return false;
            field[n][len] = '\0';
            ++n;
            len = 0;
            if (*s == '\0') break;
        } else if (len + 1 < sizeof field[0]) {
            field[n < 5 ? n : 4][len++] = *s;
        } else {
            return false;
        }
    }
    if (n < 3) return false;
    uint32_t ch[3] = {};
    for (int i = 0; i < 3; ++i) {
        if (!parse_u32(field[i], ch[i]) || ch[i] > 7) return false;
    }
    j.wire_a = static_cast<uint8_t>(ch[0]);
    j.wire_b = static_cast<uint8_t>(ch[1]);
    j.encoder_channel = static_cast<uint8_t>(ch[2]);
    if (n > 3 && !parse_double(field[3], j.counts_per_deg)) return false;
    if (n > 4 && !parse_double(field[4], j.mount)) return false;
    return true;
}

bool apply(Options& o, const char* key, const char* value) {
    uint32_t u = 0;
    double d = 0.0;
    if (std::strcmp(key, "channels") == 0 && parse_u32(value, u) && u >= 1 && u <= 8) {
        o.channels = static_cast<uint8_t>(u);
    } else if (std::strcmp(key, "encoder") == 0 && parse_u32(value, u) && u <= 1) {
        o.has_encoder = u == 1;
    } else if (std::strcmp(key, "seed") == 0 && parse_u32(value, u)) {
        o.seed = u;
    } else if (std::strcmp(key, "ambient_C") == 0 && parse_double(value, d) && d >= -10.0 && d <= 45.0) {
        o.ambient_C = d;
    } else if (std::strcmp(key, "noise_C") == 0 && parse_double(value, d) && d >= 0.0 && d <= 5.0) {
        o.noise_C = d;
    } else if (std::strcmp(key, "corrupt_every") == 0 && parse_u32(value, u)) {
        o.corrupt_every = u;
    } else if (std::strcmp(key, "open_rtd_ms") == 0 && parse_u32(value, u)) {
        o.open_rtd_ms = u;
    } else if (std::strcmp(key, "loadtest_ms") == 0 && parse_u32(value, u)) {
        o.loadtest_ms = u;
    } else if (std::strcmp(key, "joint") == 0 && o.n_joints < 4) {
        sma::plant::JointParams j;
        if (!parse_joint(value, j)) return false;
        o.joints[o.n_joints++] = j;
    } else {
        return false;
    }
    return true;
}

}  // namespace

void semihosting_exit() {
    // On 32-bit Arm the reason goes in r1 itself, not in a block.
    semihost(SYS_EXIT, reinterpret_cast<void*>(ADP_STOPPED_APPLICATION_EXIT));
    for (;;) {
    }
}

bool semihosting_cmdline(char* buf, uint32_t cap) {
    struct {
        char* buf;
        uint32_t len;
    } block = {buf, cap};
    if (semihost(SYS_GET_CMDLINE, &block) != 0) return false;
    buf[block.len < cap ? block.len : cap - 1] = '\0';
    return true;
}

Options parse_options(const char* cmdline, uint32_t& ignored) {
    Options o;
    ignored = 0;
    char word[48];
    const char* p = cmdline;
    while (*p != '\0') {
        while (*p == ' ') ++p;
        size_t n = 0;
        while (p[n] != '\0' && p[n] != ' ') ++n;
        if (n == 0) break;
        if (n < sizeof word) {
            std::memcpy(word, p, n);
            word[n] = '\0';
            char* eq = std::strchr(word, '=');
            if (eq != nullptr) {
                *eq = '\0';
                if (!apply(o, word, eq + 1)) ++ignored;
            } else if (p != cmdline) {
                ++ignored;  // the first word is the program's name
            }
        } else {
            ++ignored;
        }
        p += n;
    }
    return o;
}

}  // namespace qemu_board

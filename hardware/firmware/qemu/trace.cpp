#include "trace.hpp"

#include <cstring>

namespace qemu_board {

void Trace::put(char c) {
    if (line_len_ < sizeof line_) {
        line_[line_len_++] = c;
    } else {
        overflow_ = true;
    }
}

Trace& Trace::str(const char* s) {
    while (*s != '\0') put(*s++);
    return *this;
}

Trace& Trace::u32(const char* key, uint32_t v) {
    put(' ');
    str(key);
    put('=');
    char digits[10];
    size_t n = 0;
    do {
        digits[n++] = static_cast<char>('0' + v % 10);
        v /= 10;
    } while (v != 0);
    while (n > 0) put(digits[--n]);
    return *this;
}

Trace& Trace::hex(const char* key, uint32_t v) {
    put(' ');
    str(key);
    str("=0x");
    bool started = false;
    for (int shift = 28; shift >= 0; shift -= 4) {
        const uint32_t d = (v >> shift) & 0xFu;
        if (d != 0 || started || shift == 0) {
            put(static_cast<char>(d < 10 ? '0' + d : 'a' + d - 10));
            started = true;
        }
    }
    return *this;
}

void Trace::end() {
    put('\n');
    if (overflow_ || len_ + line_len_ > sizeof buf_) {
        ++dropped_;
    } else {
        std::memcpy(buf_ + len_, line_, line_len_);
        len_ += line_len_;
    }
    line_len_ = 0;
    overflow_ = false;
}

void Trace::pump() {
    if (len_ == 0) return;
    const size_t n = uart_.write_some(buf_, len_);
    std::memmove(buf_, buf_ + n, len_ - n);
    len_ -= n;
}

}  // namespace qemu_board

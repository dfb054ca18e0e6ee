// The trace: text lines on the second UART (UART1), for the tests and the
// timing figures; never on the host link. Built a line at a time and sent
// without waiting: a line that does not fit in the buffer is dropped whole.
#pragma once

#include <cstddef>
#include <cstdint>

#include "uart.hpp"

namespace qemu_board {

class Trace {
public:
    explicit Trace(Uart& uart) : uart_(uart) {}

    Trace& str(const char* s);
    Trace& u32(const char* key, uint32_t v);  // " key=123"
    Trace& hex(const char* key, uint32_t v);  // " key=0x1f"
    void end();                               // the line is complete: queue it
    void pump();                              // send what the UART takes now
    bool pending() const { return len_ > 0; }
    uint32_t dropped() const { return dropped_; }

private:
    void put(char c);
    Uart& uart_;
    char line_[256] = {};
    size_t line_len_ = 0;
    bool overflow_ = false;
    uint8_t buf_[2048] = {};
    size_t len_ = 0;
    uint32_t dropped_ = 0;
};

}  // namespace qemu_board

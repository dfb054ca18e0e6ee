// CMSDK APB UART: interrupt-driven receive into a ring, polled non-blocking
// transmit. QEMU's model has a one-byte holding register each way and does not
// emulate the baud rate: a byte written is handed to the character device at
// once, or TXFULL stays set while the device cannot take it (a PTY nobody
// reads). Nothing here ever waits for the line.
#pragma once

#include <cstddef>
#include <cstdint>

namespace qemu_board {

class Uart {
public:
    explicit Uart(uint32_t base) : base_(base) {}
    void init(uint32_t baud, bool rx_interrupt);

    // Copies up to n bytes while the transmitter has room; returns how many.
    size_t write_some(const uint8_t* data, size_t n);

    // Receive side: on_rx_irq() from the UART's RX interrupt, read() from the loop.
    void on_rx_irq();
    size_t read(uint8_t* out, size_t cap);
    // Bytes into the receive ring as if they had come down the line (the loop-load
    // measurement's own host); call with the RX interrupt masked or from the loop
    // while nothing else arrives.
    void inject(const uint8_t* data, size_t n);
    bool rx_pending() const { return head_ != tail_; }
    uint32_t rx_overflows() const { return rx_overflows_; }

private:
    static constexpr size_t RX_RING = 512;  // bytes: 128 OUTPUTS frames, 256 ms of host traffic
    uint32_t base_;
    uint8_t ring_[RX_RING] = {};
    volatile size_t head_ = 0;  // written by the interrupt
    volatile size_t tail_ = 0;  // written by the loop
    volatile uint32_t rx_overflows_ = 0;
};

}  // namespace qemu_board

#include "uart.hpp"

#include "mps2.hpp"

namespace qemu_board {

using mps2::reg;

void Uart::init(uint32_t baud, bool rx_interrupt) {
    reg(base_ + mps2::UART_BAUDDIV) = mps2::SYSCLK_HZ / baud;  // >= 16 as the CMSDK UART requires
    uint32_t ctrl = mps2::UART_CTRL_TX_EN | mps2::UART_CTRL_RX_EN;
    if (rx_interrupt) ctrl |= mps2::UART_CTRL_RX_INT_EN;
    reg(base_ + mps2::UART_CTRL) = ctrl;
}

size_t Uart::write_some(const uint8_t* data, size_t n) {
    size_t sent = 0;
    while (sent < n && (reg(base_ + mps2::UART_STATE) & mps2::UART_STATE_TXFULL) == 0) {
        reg(base_ + mps2::UART_DATA) = data[sent++];
    }
    return sent;
}

void Uart::on_rx_irq() {
    // Clear first, then drain: a byte that lands after the last read raises the
    // interrupt again. (Clearing after the drain loses it for good: QEMU hands
    // over no more bytes while RXFULL is set, and nothing would read it.)
    reg(base_ + mps2::UART_INTSTATUS) = mps2::UART_INT_RX;
    while ((reg(base_ + mps2::UART_STATE) & mps2::UART_STATE_RXFULL) != 0) {
        const uint8_t byte = static_cast<uint8_t>(reg(base_ + mps2::UART_DATA));
        const size_t next = (head_ + 1) % RX_RING;
        if (next == tail_) {
            rx_overflows_ = rx_overflows_ + 1;  // the loop fell 256 ms behind: drop, the CRC sorts it out
        } else {
            ring_[head_] = byte;
            head_ = next;
        }
    }
}

void Uart::inject(const uint8_t* data, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        const size_t next = (head_ + 1) % RX_RING;
        if (next == tail_) {
            rx_overflows_ = rx_overflows_ + 1;
            return;
        }
        ring_[head_] = data[i];
        head_ = next;
    }
}

size_t Uart::read(uint8_t* out, size_t cap) {
    size_t n = 0;
    size_t tail = tail_;
    const size_t head = head_;
    while (n < cap && tail != head) {
        out[n++] = ring_[tail];
        tail = (tail + 1) % RX_RING;
    }
    tail_ = tail;
    return n;
}

}  // namespace qemu_board

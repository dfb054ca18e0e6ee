// The registers of QEMU's mps2-an500 this firmware uses: the Cortex-M7's
// SysTick, NVIC and SCB, and the CMSDK APB UARTs (ARM DDI 0479, QEMU's
// hw/char/cmsdk-apb-uart.c). Addresses and IRQ numbers from QEMU's
// hw/arm/mps2.c for the AN385/AN386/AN500 images.
#pragma once

#include <cstdint>

namespace mps2 {

constexpr uint32_t SYSCLK_HZ = 25000000;  // the AN500's system and peripheral clock, 25 MHz

template <typename T = uint32_t>
inline volatile T& reg(uint32_t addr) {
    return *reinterpret_cast<volatile T*>(addr);
}

// -- SysTick (Armv7-M ARM B3.3)
constexpr uint32_t SYST_CSR = 0xE000E010;
constexpr uint32_t SYST_RVR = 0xE000E014;
constexpr uint32_t SYST_CVR = 0xE000E018;
constexpr uint32_t SYST_CSR_ENABLE = 1u << 0;
constexpr uint32_t SYST_CSR_TICKINT = 1u << 1;
constexpr uint32_t SYST_CSR_CLKSOURCE_CPU = 1u << 2;

// -- NVIC and SCB
constexpr uint32_t NVIC_ISER0 = 0xE000E100;
constexpr uint32_t SCB_CPACR = 0xE000ED88;  // coprocessor access: CP10/CP11 = the FPU
constexpr uint32_t DWT_CTRL = 0xE0001000;
constexpr uint32_t DWT_CYCCNT = 0xE0001004;
constexpr uint32_t SCB_DEMCR = 0xE000EDFC;

// -- CMSDK APB UART
constexpr uint32_t UART0_BASE = 0x40004000;  // the host link (protocol v1)
constexpr uint32_t UART1_BASE = 0x40005000;  // the trace (diagnostics, text)
constexpr uint32_t UART0_RX_IRQ = 0;         // TX is RX + 1
constexpr uint32_t UART1_RX_IRQ = 2;

constexpr uint32_t UART_DATA = 0x00;
constexpr uint32_t UART_STATE = 0x04;
constexpr uint32_t UART_CTRL = 0x08;
constexpr uint32_t UART_INTSTATUS = 0x0C;  // write 1 to clear
constexpr uint32_t UART_BAUDDIV = 0x10;

constexpr uint32_t UART_STATE_TXFULL = 1u << 0;
constexpr uint32_t UART_STATE_RXFULL = 1u << 1;
constexpr uint32_t UART_CTRL_TX_EN = 1u << 0;
constexpr uint32_t UART_CTRL_RX_EN = 1u << 1;
constexpr uint32_t UART_CTRL_RX_INT_EN = 1u << 3;
constexpr uint32_t UART_INT_RX = 1u << 1;

inline void enable_irq(uint32_t n) { reg(NVIC_ISER0) = 1u << n; }

}  // namespace mps2

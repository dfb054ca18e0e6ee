// Start-up for the Cortex-M7 of mps2-an500: the vector table, the reset
// handler (FPU on, .data copied, .bss zeroed, static constructors) and the
// fault handlers. No C library start files: newlib is used only for libm and
// memcpy/memmove.
#include <cstddef>
#include <cstdint>

#include "mps2.hpp"

extern "C" {
extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();

void firmware_main();  // qemu/main.cpp (not main(): C++ forbids calling that)
void Reset_Handler();
void Default_Handler();
void HardFault_Handler();
void SysTick_Handler();
void UART0_RX_Handler();

// C++ runtime pieces a bare-metal image needs (no exceptions, no heap).
void __cxa_pure_virtual() { for (;;) {} }
void* __dso_handle = nullptr;
}

// Before any code that may touch a floating-point register: CP10/CP11 full access.
extern "C" __attribute__((naked, noreturn)) void Reset_Handler() {
    asm volatile(
        "ldr r0, =0xE000ED88\n"
        "ldr r1, [r0]\n"
        "orr r1, r1, #(0xF << 20)\n"
        "str r1, [r0]\n"
        "dsb\n"
        "isb\n"
        "b reset_continue\n");
}

extern "C" __attribute__((noreturn, used)) void reset_continue() {
    uint32_t* src = &__data_load;
    for (uint32_t* dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
    for (uint32_t* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
    for (auto* f = __init_array_start; f < __init_array_end; ++f) (*f)();
    firmware_main();
    for (;;) asm volatile("wfi");
}

extern "C" void Default_Handler() { for (;;) {} }
extern "C" void HardFault_Handler() { for (;;) {} }  // the outputs are off: nothing drives the plant's switches

using Vector = void (*)();
constexpr size_t N_EXTERNAL = 32;  // the AN500's interrupt lines used here are all below 32

__attribute__((section(".vectors"), used)) const Vector vectors[16 + N_EXTERNAL] = {
    reinterpret_cast<Vector>(&__stack_top),
    Reset_Handler,
    Default_Handler,    // NMI
    HardFault_Handler,  // HardFault
    HardFault_Handler,  // MemManage
    HardFault_Handler,  // BusFault
    HardFault_Handler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    Default_Handler,  // SVCall
    Default_Handler,  // DebugMon
    nullptr,
    Default_Handler,  // PendSV
    SysTick_Handler,
    UART0_RX_Handler,  // IRQ 0: UART0 RX (the host link)
    // IRQ 1.. : unused, Default_Handler
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler,
};

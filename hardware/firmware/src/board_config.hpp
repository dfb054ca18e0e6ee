// Pin assignments and board constants, one table per target. Change pins here
// only; src/main.cpp reads everything from this file.
#pragma once

#include <stdint.h>

namespace cfg {

constexpr int8_t NO_PIN = -1;

#if defined(ARDUINO_ARCH_RP2040)
// Raspberry Pi Pico (arduino-pico core). 26 usable GPIOs: 4 wires with encoders.
constexpr uint8_t N_CHANNELS = 4;
constexpr int8_t PIN_SPI_MISO = 16;  // SPI0 RX
constexpr int8_t PIN_SPI_SCK = 18;   // SPI0 SCK
constexpr int8_t PIN_SPI_MOSI = 19;  // SPI0 TX
constexpr uint8_t PIN_RTD_CS[N_CHANNELS] = {17, 20, 21, 22};   // MAX31865 chip selects
constexpr uint8_t PIN_OUTPUT[N_CHANNELS] = {2, 3, 4, 5};       // MOSFET gate / SSR input
constexpr int8_t PIN_ENC_A[N_CHANNELS] = {6, 8, 10, 12};       // NO_PIN: no encoder on that wire
constexpr int8_t PIN_ENC_B[N_CHANNELS] = {7, 9, 11, 13};
#elif defined(__IMXRT1062__)
// Teensy 4.0 / 4.1 (Teensyduino). Every pin takes interrupts: 8 wires with encoders.
// Pins 24-37 are on the 4.1's extra pads; a Teensy 4.0 needs a smaller table.
constexpr uint8_t N_CHANNELS = 8;
constexpr int8_t PIN_SPI_MISO = NO_PIN;  // fixed: SPI MOSI 11, MISO 12, SCK 13
constexpr int8_t PIN_SPI_SCK = NO_PIN;
constexpr int8_t PIN_SPI_MOSI = NO_PIN;
constexpr uint8_t PIN_RTD_CS[N_CHANNELS] = {10, 9, 8, 7, 6, 5, 4, 3};
constexpr uint8_t PIN_OUTPUT[N_CHANNELS] = {14, 15, 16, 17, 18, 19, 20, 21};
constexpr int8_t PIN_ENC_A[N_CHANNELS] = {22, 24, 26, 28, 30, 32, 34, 36};
constexpr int8_t PIN_ENC_B[N_CHANNELS] = {23, 25, 27, 29, 31, 33, 35, 37};
#elif defined(SMA_BOARD_QEMU_MPS2)
// QEMU's mps2-an500 (qemu/): no pins. The rig in the loop (plant/) stands in for
// the MAX31865s and the outputs; the number of wires is a start-up option.
constexpr uint8_t N_CHANNELS = 8;
#else
#error "board_config.hpp: no pin table for this board (RP2040, Teensy 4.x or QEMU's mps2-an500)"
#endif

constexpr bool OUTPUT_ACTIVE_HIGH = true;  // MOSFET / SSR on when the pin is high
constexpr uint8_t RTD_WIRES = 3;           // 2, 3 or 4-wire PT100 (jumpers on the MAX31865 board too)
constexpr double RREF_OHM = 430.0;         // reference resistor on the MAX31865 board, Ω
constexpr uint16_t CONVERSION_HZ = 50;     // MAX31865 auto-conversion with the 50 Hz filter
constexpr uint32_t CONVERSION_PERIOD_MS = 1000 / CONVERSION_HZ;  // 20 ms
// MAX31865 fault thresholds, Ω: outside them the chip sets fault bit 0x80 (open
// RTD reads near full scale) or 0x40 (shorted). -200 °C ≈ 18.5 Ω, +500 °C ≈ 280.9 Ω.
constexpr double RTD_LOW_FAULT_OHM = 18.0;
constexpr double RTD_HIGH_FAULT_OHM = 281.0;
constexpr uint32_t SPI_HZ = 1000000;  // the Adafruit library's own clock, mode 1
constexpr uint8_t FW_MAJOR = 1;
constexpr uint8_t FW_MINOR = 0;

}  // namespace cfg

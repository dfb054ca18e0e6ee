# The image for QEMU's mps2-an500: a Cortex-M7 with the double-precision FPU
# (FPv5-D16), like the Teensy 4.1's i.MX RT1062. Included by ../CMakeLists.txt
# when cross-compiling.
#   SMA_RIG_IN_THE_LOOP (ON): the plant model (plant/) in place of the
#   MAX31865s and the SSRs. The emulated board has neither, so this image
#   needs it; the option names the substitution rather than hiding it.
option(SMA_RIG_IN_THE_LOOP "the plant model stands in for the RTD converters and the SSRs" ON)
if(NOT SMA_RIG_IN_THE_LOOP)
    message(FATAL_ERROR "mps2-an500 has no MAX31865 and no SSRs: the QEMU image needs SMA_RIG_IN_THE_LOOP=ON")
endif()

set(CPU_FLAGS -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard)
set(FW_FLAGS ${CPU_FLAGS} -Os -g -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti
    -fno-threadsafe-statics -fno-use-cxa-atexit)

add_executable(sma_fw_mps2_an500.elf
    ${CORE_SOURCES}
    ${PLANT_SOURCES}
    qemu/startup.cpp
    qemu/main.cpp
    qemu/uart.cpp
    qemu/trace.cpp
    qemu/options.cpp
)
target_include_directories(sma_fw_mps2_an500.elf PRIVATE core plant src qemu)
target_compile_definitions(sma_fw_mps2_an500.elf PRIVATE SMA_BOARD_QEMU_MPS2=1 SMA_RIG_IN_THE_LOOP=1)
target_compile_options(sma_fw_mps2_an500.elf PRIVATE ${FW_FLAGS} ${WARNINGS})
target_link_options(sma_fw_mps2_an500.elf PRIVATE ${CPU_FLAGS} -nostartfiles --specs=nano.specs --specs=nosys.specs
    -T${CMAKE_CURRENT_SOURCE_DIR}/qemu/mps2_an500.ld -Wl,--gc-sections -Wl,-Map=sma_fw_mps2_an500.map
    -Wl,--print-memory-usage)
target_link_libraries(sma_fw_mps2_an500.elf PRIVATE m)
add_custom_command(TARGET sma_fw_mps2_an500.elf POST_BUILD
    COMMAND ${CMAKE_SIZE} sma_fw_mps2_an500.elf > sma_fw_mps2_an500.size
    COMMENT "arm-none-eabi-size sma_fw_mps2_an500.elf")

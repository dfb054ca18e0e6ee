# The firmware's CMake build, two ways:
#   host (default): core/ and plant/ with their GoogleTest suite (run-tests);
#   cross, with -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake: the image for
#   QEMU's mps2-an500 (qemu/, run by run-qemu), the same core/ sources.
# The Arduino boards (RP2040, Teensy 4.1) are built by PlatformIO: platformio.ini.
cmake_minimum_required(VERSION 3.16)
project(sma_firmware C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

set(WARNINGS -Wall -Wextra -Werror -pedantic)
set(CORE_SOURCES core/protocol.cpp core/tx_queue.cpp core/board.cpp core/rtd.cpp)
set(PLANT_SOURCES plant/plant.cpp plant/hysteresis.cpp plant/joint_model.cpp plant/joint_plant.cpp)

if(CMAKE_CROSSCOMPILING)
    include(qemu/board.cmake)
    return()
endif()

add_library(core STATIC ${CORE_SOURCES})
target_include_directories(core PUBLIC core)
target_compile_options(core PRIVATE ${WARNINGS})

add_library(plant STATIC ${PLANT_SOURCES})
target_include_directories(plant PUBLIC plant)
target_link_libraries(plant PUBLIC core)
target_compile_options(plant PRIVATE ${WARNINGS})

# Prints the plant's temperatures for an open-loop pulse (tests/hardware/test_firmware_plant.py).
add_executable(plant_pulse plant/pulse_main.cpp)
target_link_libraries(plant_pulse PRIVATE plant)
target_compile_options(plant_pulse PRIVATE ${WARNINGS})

# The plant with a cannula's joints, open loop from a schedule (test_firmware_plant.py).
add_executable(plant_joints plant/joints_main.cpp)
target_link_libraries(plant_joints PRIVATE plant)
target_compile_options(plant_joints PRIVATE ${WARNINGS})

find_package(GTest REQUIRED)
enable_testing()

add_executable(core_tests
    test/test_protocol.cpp
    test/test_board.cpp
    test/test_rtd.cpp
    test/test_plant.cpp
    test/test_joint.cpp
)
target_link_libraries(core_tests PRIVATE core plant GTest::gtest_main)
target_compile_options(core_tests PRIVATE ${WARNINGS})
target_compile_definitions(core_tests PRIVATE VECTORS_FILE="${CMAKE_CURRENT_SOURCE_DIR}/test/vectors.txt")

include(GoogleTest)
gtest_discover_tests(core_tests)

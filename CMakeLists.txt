cmake_minimum_required(VERSION 3.25)
project(clap VERSION 0.1.0 LANGUAGES C CXX)

# CLAP: Closed-Loop Alignment with Pressure. One library per subsystem
# (src/<name>), one `clap` binary (apps/), GoogleTest suites beside the code.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
# ccache, when present, shares objects between build folders and rebuilds.
find_program(CLAP_CCACHE ccache)
if(CLAP_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${CLAP_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CLAP_CCACHE})
endif()

option(CLAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(CLAP_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(CLAP_BUILD_FIRMWARE "Build the pressure-board firmware with avr-gcc when present" ON)
option(CLAP_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)

# Warnings on for project code only (third-party headers are SYSTEM includes).
add_library(clap_warnings INTERFACE)
target_compile_options(clap_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local
                       -Wno-missing-field-initializers)

set(CLAP_VERSION_STRING "${PROJECT_VERSION}")
add_library(clap_headers INTERFACE)
target_include_directories(clap_headers INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(clap_headers INTERFACE CLAP_VERSION="${CLAP_VERSION_STRING}")

find_package(Threads REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(mujoco REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Torch REQUIRED)
find_package(PNG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavcodec libavformat libswscale libavutil)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
find_library(OSMESA_LIBRARY OSMesa)
# Torch's config adds its own flags; keep them off non-torch targets.
set(CLAP_TORCH_LIBS ${TORCH_LIBRARIES})

if(CLAP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(CLAP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# clap_add_test(NAME SOURCES... LIBS ...): one GoogleTest binary registered with CTest.
function(clap_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT CLAP_BUILD_TESTS)
    return()
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main clap_warnings)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${T_TIMEOUT}
                       WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
endfunction()

# clap_add_bench(NAME SOURCES... LIBS ...): one Google Benchmark binary (never a test).
function(clap_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  if(NOT CLAP_BUILD_BENCH)
    return()
  endif()
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark clap_warnings)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endfunction()

# Subsystems, in the direction data flows.
add_subdirectory(src/common)
add_subdirectory(firmware)
add_subdirectory(src/pressure)
add_subdirectory(src/kinematics)
add_subdirectory(src/render)
add_subdirectory(src/viz)
add_subdirectory(src/sim)
add_subdirectory(src/tasks)
add_subdirectory(src/robot)
add_subdirectory(src/data)
add_subdirectory(src/collect)
add_subdirectory(src/policy)
add_subdirectory(src/runtime)
add_subdirectory(src/eval)
add_subdirectory(src/bridge)
add_subdirectory(apps)

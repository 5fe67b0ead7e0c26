# clap_pressure: frame codec (include/clap/pressure/frame.h, shared with the
# firmware), streaming decoder, termios serial reader, health rules, board ->
# host clock map and 300 Hz -> 30 Hz synchroniser, PressureSource backends,
# CSV/HDF5 recordings, and the simavr harness that runs the real firmware.
pkg_check_modules(SIMAVR IMPORTED_TARGET simavr)

add_library(clap_pressure decoder.cpp serial_reader.cpp contact_state.cpp source.cpp recording.cpp
            characterise.cpp)
target_link_libraries(clap_pressure PUBLIC clap_headers clap_common Threads::Threads
                      PRIVATE hdf5::hdf5 clap_warnings)
if(NOT TARGET hdf5::hdf5)
  target_include_directories(clap_pressure SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(clap_pressure PRIVATE ${HDF5_C_LIBRARIES})
endif()

if(SIMAVR_FOUND)
  add_library(clap_board_sim sim/board_sim.cpp)
  target_link_libraries(clap_board_sim PUBLIC clap_headers PRIVATE PkgConfig::SIMAVR clap_warnings)
  target_compile_definitions(clap_board_sim PUBLIC CLAP_HAVE_BOARD_SIM=1)
  # The CLI links clap_pressure; simulate-board needs the harness too.
  target_link_libraries(clap_pressure PUBLIC clap_board_sim)
endif()
if(CLAP_FIRMWARE_ELF)
  target_compile_definitions(clap_pressure PUBLIC CLAP_FIRMWARE_ELF_PATH="${CLAP_FIRMWARE_ELF}"
                             CLAP_FIRMWARE_HEX_PATH="${CLAP_FIRMWARE_HEX}")
endif()

clap_add_test(clap_pressure_tests TIMEOUT 120
  SOURCES tests/decoder_test.cpp tests/contact_state_test.cpp tests/serial_pty_test.cpp
          tests/recording_test.cpp tests/sensor_model_test.cpp tests/characterise_test.cpp
  LIBS clap_pressure util)

if(SIMAVR_FOUND)
  clap_add_test(clap_firmware_tests TIMEOUT 120 SOURCES tests/firmware_sim_test.cpp LIBS clap_pressure clap_board_sim)
  if(TARGET clap_firmware AND TARGET clap_firmware_tests)
    add_dependencies(clap_firmware_tests clap_firmware)
  endif()
  if(CLAP_SKETCH_ELF AND TARGET clap_firmware_tests)
    target_compile_definitions(clap_firmware_tests PRIVATE CLAP_SKETCH_ELF_PATH="${CLAP_SKETCH_ELF}")
    add_dependencies(clap_firmware_tests clap_firmware_sketch)
  endif()
endif()

clap_add_bench(pressure_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../../bench/pressure_bench.cpp LIBS clap_pressure util)

if(CLAP_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CLAP_BUILD_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++)")
  endif()
  add_executable(pressure_decoder_fuzz fuzz/decoder_fuzz.cpp decoder.cpp)
  target_link_libraries(pressure_decoder_fuzz PRIVATE clap_headers)
  target_compile_options(pressure_decoder_fuzz PRIVATE -Wall -Wextra -Wpedantic)
  target_compile_options(pressure_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(pressure_decoder_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
endif()

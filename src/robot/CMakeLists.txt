# clap_robot: the real Unitree Z1 behind robot::Robot (z1_sdk UDP protocol to
# z1_ctrl), the suction driver and camera interfaces, and the loopback z1_ctrl
# emulator that stands in for the arm in tests and `clap robot emulate-z1`.
add_library(clap_robot z1_protocol.cpp udp_socket.cpp z1_robot.cpp devices.cpp emulator/z1_emulator.cpp)
target_link_libraries(clap_robot PUBLIC clap_headers clap_common Threads::Threads
                      PRIVATE clap_kinematics clap_pressure clap_warnings)

clap_add_test(clap_robot_tests TIMEOUT 60
  SOURCES tests/z1_protocol_test.cpp tests/z1_robot_test.cpp tests/crop_window_test.cpp
  LIBS clap_robot clap_pressure util)

clap_add_bench(z1_bench SOURCES bench/z1_bench.cpp LIBS clap_robot)

# clap_kinematics: Z1 forward/inverse kinematics with the suction tool offset (no MuJoCo).
add_library(clap_kinematics z1_kinematics.cpp)
target_link_libraries(clap_kinematics PUBLIC clap_common PRIVATE clap_warnings)

clap_add_test(clap_kinematics_tests SOURCES tests/kinematics_test.cpp LIBS clap_kinematics)

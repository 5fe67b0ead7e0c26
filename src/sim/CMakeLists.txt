# clap_sim: the MuJoCo scene (MJCF from a SceneSpec), the suction cup and vacuum line model,
# and SimRobot (robot::Robot). Rendering is optional: linked only when clap_render exists.
add_library(clap_sim scene_spec.cpp sim_config.cpp scene_mjcf.cpp sim_robot.cpp)
target_link_libraries(clap_sim PUBLIC clap_common clap_kinematics mujoco::mujoco PRIVATE clap_warnings)
if(TARGET clap_render)
  target_link_libraries(clap_sim PRIVATE clap_render)
  target_compile_definitions(clap_sim PRIVATE CLAP_SIM_WITH_RENDER=1)
endif()

clap_add_test(clap_sim_tests SOURCES tests/sim_test.cpp tests/cup_test.cpp LIBS clap_sim)
if(TARGET clap_sim_tests AND TARGET clap_render)
  target_compile_definitions(clap_sim_tests PRIVATE CLAP_SIM_WITH_RENDER=1)
endif()
clap_add_bench(clap_sim_bench SOURCES ${PROJECT_SOURCE_DIR}/bench/sim_bench.cpp LIBS clap_sim mujoco::mujoco)
if(TARGET clap_sim_bench AND TARGET clap_render)
  target_compile_definitions(clap_sim_bench PRIVATE CLAP_SIM_WITH_RENDER=1)
endif()

# The `clap` command line. Every apps/*_commands.cpp registers its own
# subcommands (command_registry.h); it links every subsystem library.
file(GLOB CLAP_COMMAND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_commands.cpp)
add_executable(clap main.cpp ${CLAP_COMMAND_SOURCES})
set(CLAP_ALL_LIBS clap_common clap_pressure clap_kinematics clap_render clap_viz clap_sim clap_tasks
    clap_robot clap_data clap_collect clap_policy clap_runtime clap_eval clap_bridge)
foreach(lib IN LISTS CLAP_ALL_LIBS)
  if(TARGET ${lib})
    target_link_libraries(clap PRIVATE ${lib})
  endif()
endforeach()
target_link_libraries(clap PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json clap_warnings)
target_include_directories(clap PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(clap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

if(CLAP_BUILD_TESTS)
  # The whole study on the smoke preset (issue acceptance; about a minute).
  add_test(NAME reproduce_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/reproduce_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-reproduce-smoke)
  set_tests_properties(reproduce_smoke PROPERTIES TIMEOUT 900)
  # The README's main job on the shipped checkpoint, one short trial.
  add_test(NAME demo_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/demo_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-demo-smoke
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(demo_smoke PROPERTIES TIMEOUT 600)
  # One takeover round (DAgger) on the smoke preset, and its resume.
  add_test(NAME dagger_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/dagger_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-dagger-smoke)
  set_tests_properties(dagger_smoke PROPERTIES TIMEOUT 300)
  # How precisely a policy must see: the expert's sweep, two points on P1.
  add_test(NAME perception_sweep_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/perception_sweep_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-perception-sweep)
  set_tests_properties(perception_sweep_smoke PROPERTIES TIMEOUT 300)
  # `clap train --resume` keeps the run's own step count.
  add_test(NAME train_resume_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/train_resume_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-train-resume)
  set_tests_properties(train_resume_smoke PROPERTIES TIMEOUT 300)
  # The documented chain behind run TRSOXT2, at the smoke scale (a few minutes).
  add_test(NAME chain_smoke
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/chain_smoke.sh $<TARGET_FILE:clap>
                   ${CMAKE_BINARY_DIR}/test-chain-smoke)
  # Started first: it is the longest, and otherwise runs alone at the end.
  set_tests_properties(chain_smoke PROPERTIES TIMEOUT 900 COST 1000)
endif()

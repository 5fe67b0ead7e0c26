# clap_tasks: the tasks of Sec. IV-A (goal layouts, randomisation, evaluation
# scenes, JSON), the judge of Sec. IV-A/IV-D, and the scripted expert with its
# trial runner. Needs clap_sim (scene names, SimRobot) and clap_kinematics (IK).
if(NOT TARGET clap_sim OR NOT TARGET clap_kinematics)
  message(STATUS "clap_tasks: skipped (clap_sim or clap_kinematics missing)")
  return()
endif()
add_library(clap_tasks task_layout.cpp scene_random.cpp scene_json.cpp judge.cpp expert.cpp
            trial.cpp)
target_link_libraries(clap_tasks PUBLIC clap_common clap_sim clap_kinematics
                      nlohmann_json::nlohmann_json PRIVATE clap_warnings)
# apps/sim_commands.cpp compiles its commands only where this is defined.
target_compile_definitions(clap_tasks PUBLIC CLAP_TASKS_HAVE_SIM=1)

clap_add_test(clap_tasks_tests
              SOURCES tests/layout_test.cpp tests/judge_test.cpp tests/reach_test.cpp
                      tests/expert_test.cpp
              LIBS clap_tasks)

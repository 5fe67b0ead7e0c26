# clap_tasks: the tasks of Sec. IV-A (goal layouts, randomisation, evaluation
# scenes, JSON), the judge of Sec. IV-A/IV-D, and the scripted expert with its
# trial runner (the last two need clap_sim and clap_kinematics).
set(CLAP_TASKS_SOURCES task_layout.cpp scene_random.cpp scene_json.cpp judge.cpp)
set(CLAP_TASKS_HAVE_SIM OFF)
if(TARGET clap_sim AND TARGET clap_kinematics)
  set(CLAP_TASKS_HAVE_SIM ON)
  list(APPEND CLAP_TASKS_SOURCES expert.cpp trial.cpp)
else()
  list(APPEND CLAP_TASKS_SOURCES scene_names_fallback.cpp)
endif()
add_library(clap_tasks ${CLAP_TASKS_SOURCES})
target_link_libraries(clap_tasks PUBLIC clap_common nlohmann_json::nlohmann_json
                      PRIVATE clap_warnings)
if(CLAP_TASKS_HAVE_SIM)
  target_link_libraries(clap_tasks PUBLIC clap_sim clap_kinematics)
  target_compile_definitions(clap_tasks PUBLIC CLAP_TASKS_HAVE_SIM=1)
endif()

set(CLAP_TASKS_TEST_SOURCES tests/layout_test.cpp tests/judge_test.cpp)
set(CLAP_TASKS_TEST_LIBS clap_tasks)
if(TARGET clap_kinematics)
  list(APPEND CLAP_TASKS_TEST_SOURCES tests/reach_test.cpp)
  list(APPEND CLAP_TASKS_TEST_LIBS clap_kinematics)
endif()
if(CLAP_TASKS_HAVE_SIM)
  list(APPEND CLAP_TASKS_TEST_SOURCES tests/expert_test.cpp)
endif()
clap_add_test(clap_tasks_tests SOURCES ${CLAP_TASKS_TEST_SOURCES} LIBS ${CLAP_TASKS_TEST_LIBS})

# clap_eval: the evaluation protocol: closed-loop trials in simulation, the
# statistics (Fisher exact test), the paper's tables and the study pipeline.
add_library(clap_eval statistics.cpp tables.cpp paper_reference.cpp study.cpp)
target_link_libraries(clap_eval PUBLIC clap_common clap_runtime nlohmann_json::nlohmann_json
                      PRIVATE clap_warnings)
if(TARGET clap_sim AND TARGET clap_tasks AND TARGET clap_policy AND TARGET clap_viz
   AND TARGET clap_render AND TARGET clap_collect)
  target_sources(clap_eval PRIVATE trial.cpp evaluate.cpp study_runner.cpp compare.cpp aim_probe.cpp
                 dagger.cpp)
  target_link_libraries(clap_eval PUBLIC clap_sim clap_tasks clap_policy clap_viz clap_render
                        clap_collect)
endif()

set(CLAP_EVAL_TEST_SOURCES tests/statistics_test.cpp)
if(TARGET clap_sim AND TARGET clap_tasks AND TARGET clap_policy AND TARGET clap_collect)
  list(APPEND CLAP_EVAL_TEST_SOURCES tests/trial_test.cpp tests/compare_test.cpp tests/dagger_test.cpp)
endif()
clap_add_test(clap_eval_tests SOURCES ${CLAP_EVAL_TEST_SOURCES} LIBS clap_eval)

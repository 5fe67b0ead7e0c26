# clap_eval: the evaluation protocol's statistics and the paper's tables.
add_library(clap_eval statistics.cpp tables.cpp paper_reference.cpp)
target_link_libraries(clap_eval PUBLIC clap_common PRIVATE clap_warnings)

clap_add_test(clap_eval_tests SOURCES tests/statistics_test.cpp LIBS clap_eval)

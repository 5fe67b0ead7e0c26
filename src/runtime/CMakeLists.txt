# clap_runtime: the chunk executor with the real-time abort of eq. (9).
add_library(clap_runtime chunk_executor.cpp)
target_link_libraries(clap_runtime PUBLIC clap_common PRIVATE clap_warnings)

clap_add_test(clap_runtime_tests SOURCES tests/chunk_executor_test.cpp LIBS clap_runtime)

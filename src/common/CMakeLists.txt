# clap_common: shared value types and small utilities (atomic files, progress, seeds, CPU features, stop requests, parallel jobs).
add_library(clap_common types.cpp files.cpp progress.cpp names.cpp cpu.cpp stop_request.cpp parallel.cpp)
target_link_libraries(clap_common PUBLIC clap_headers PRIVATE clap_warnings Threads::Threads)

clap_add_test(clap_common_tests SOURCES tests/common_test.cpp LIBS clap_common)

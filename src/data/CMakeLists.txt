# clap_data: episodes on disk (HDF5), reversal (eq. 8), subsampling, manifests,
# and the dwell / coverage analyses of Sec. III-D and IV-A (figures via clap_viz).
add_library(clap_data episode_io.cpp conversion.cpp manifest.cpp mixture.cpp analysis.cpp)
target_link_libraries(clap_data PUBLIC clap_common clap_headers
                      PRIVATE hdf5::hdf5 nlohmann_json::nlohmann_json clap_warnings)
if(TARGET clap_viz AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/../viz/plot.cpp)
  target_sources(clap_data PRIVATE figures.cpp)
  target_link_libraries(clap_data PRIVATE clap_viz)
  target_compile_definitions(clap_data PUBLIC CLAP_DATA_HAVE_FIGURES=1)
else()
  target_compile_definitions(clap_data PUBLIC CLAP_DATA_HAVE_FIGURES=0)
endif()

clap_add_test(clap_data_tests
              SOURCES tests/episode_io_test.cpp tests/conversion_test.cpp tests/manifest_test.cpp
                      tests/analysis_test.cpp tests/mixture_test.cpp tests/test_episodes.cpp
              LIBS clap_data hdf5::hdf5)

clap_add_bench(data_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../../bench/data_bench.cpp LIBS clap_data)

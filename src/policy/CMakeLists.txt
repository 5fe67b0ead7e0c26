# clap_policy: the pressure-aware policy (eqs. 2-7) in libtorch: encoder,
# fusion, backbone, flow-matching action expert, variants, normaliser,
# trainer, checkpoints. The only library that includes torch; its public
# headers (include/clap/policy) do not.
add_library(clap_policy config.cpp transforms.cpp synthetic.cpp model.cpp trainer.cpp native_policy.cpp
            suction_timing.cpp chunk_tracking.cpp turn_reading.cpp)
target_link_libraries(clap_policy
  PUBLIC clap_headers clap_common clap_data nlohmann_json::nlohmann_json
  PRIVATE clap_viz clap_kinematics clap_tasks ${CLAP_TORCH_LIBS} clap_warnings)
target_include_directories(clap_policy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# One torch test binary (each torch process pays ~0.65 s to start).
clap_add_test(clap_policy_tests SOURCES tests/policy_test.cpp
              LIBS clap_policy clap_kinematics ${CLAP_TORCH_LIBS} TIMEOUT 600)
if(TARGET clap_policy_tests)
  target_include_directories(clap_policy_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

clap_add_bench(clap_policy_bench SOURCES ${CMAKE_SOURCE_DIR}/bench/policy_bench.cpp
               LIBS clap_policy ${CLAP_TORCH_LIBS})
if(TARGET clap_policy_bench)
  target_include_directories(clap_policy_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# clap_collect: the human-like operator (wrapping the scripted expert) and
# demonstration acquisition in simulation (Sec. III-D). Needs the simulator
# and the expert; skipped (with the `clap collect` command) until they exist.
set(CLAP_COLLECT_OK OFF)
if(TARGET clap_sim AND TARGET clap_tasks AND TARGET clap_kinematics AND TARGET clap_data)
  get_target_property(_clap_tasks_defs clap_tasks INTERFACE_COMPILE_DEFINITIONS)
  if(_clap_tasks_defs MATCHES "CLAP_TASKS_HAVE_SIM=1")
    set(CLAP_COLLECT_OK ON)
  endif()
endif()

if(CLAP_COLLECT_OK)
  add_library(clap_collect operator.cpp acquisition.cpp)
  target_link_libraries(clap_collect PUBLIC clap_data clap_sim clap_tasks clap_kinematics clap_runtime clap_common
                        PRIVATE clap_warnings)
  target_compile_definitions(clap_collect PUBLIC CLAP_HAVE_COLLECT=1)

  clap_add_test(clap_collect_tests SOURCES tests/collect_test.cpp LIBS clap_collect clap_data TIMEOUT 600)

  if(TARGET data_bench)
    target_link_libraries(data_bench PRIVATE clap_collect)
    target_compile_definitions(data_bench PRIVATE CLAP_BENCH_COLLECT=1)
  endif()
endif()

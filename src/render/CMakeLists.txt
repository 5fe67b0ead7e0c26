# clap_render: headless MuJoCo rendering (EGL surfaceless Mesa, OSMesa fallback).
# libEGL and libOSMesa are opened at run time (gl_context.cpp says why), so
# only their headers are used here.
add_library(clap_render renderer.cpp gl_context.cpp)
target_link_libraries(clap_render PUBLIC clap_headers clap_common
                      PRIVATE mujoco::mujoco ${CMAKE_DL_LIBS} clap_warnings)
target_include_directories(clap_render SYSTEM PRIVATE ${EGL_INCLUDE_DIRS})

clap_add_test(clap_render_tests SOURCES tests/renderer_test.cpp
              LIBS clap_render mujoco::mujoco)
if(CLAP_BUILD_TESTS)
  # The same suite once more on the fallback backend (one backend per process).
  add_test(NAME clap_render_tests_osmesa COMMAND clap_render_tests)
  set_tests_properties(clap_render_tests_osmesa PROPERTIES ENVIRONMENT CLAP_GL=osmesa
                       TIMEOUT 300 WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  # And on EGL's device platform (the path NVIDIA's EGL takes; Mesa has a
  # software device, so it runs here too).
  add_test(NAME clap_render_tests_egl_device COMMAND clap_render_tests)
  set_tests_properties(clap_render_tests_egl_device PROPERTIES
                       ENVIRONMENT "CLAP_GL=egl;CLAP_EGL_PLATFORM=device"
                       TIMEOUT 300 WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
endif()

clap_add_bench(clap_render_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../../bench/render_bench.cpp
               LIBS clap_render mujoco::mujoco)

# clap_viz: PNG (libpng), MP4 (libavcodec/libavformat/libswscale), and a small
# raster kit (canvas, bitmap font, line plots, frame overlays) for figures.
add_library(clap_viz png.cpp video.cpp canvas.cpp font.cpp plot.cpp overlay.cpp)
target_link_libraries(clap_viz PUBLIC clap_headers clap_common
                      PRIVATE PNG::PNG PkgConfig::LIBAV clap_warnings)

clap_add_test(clap_viz_tests SOURCES tests/image_io_test.cpp tests/canvas_test.cpp
              LIBS clap_viz PkgConfig::LIBAV)

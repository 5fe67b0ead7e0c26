# clap_bridge: the openpi pi0 / pi0.5 policy-server client behind policy::Policy:
# a minimal msgpack codec with openpi-client's numpy convention, an RFC 6455
# websocket over TCP, the observation / action mapping, and a fake openpi
# server (tests, `clap bridge serve-fake`). No torch.
add_library(clap_bridge msgpack.cpp ndarray.cpp websocket.cpp openpi_client.cpp fake_openpi_server.cpp)
target_link_libraries(clap_bridge PUBLIC clap_headers clap_common Threads::Threads
                      PRIVATE nlohmann_json::nlohmann_json clap_warnings)

clap_add_test(clap_bridge_tests TIMEOUT 60
  SOURCES tests/msgpack_test.cpp tests/websocket_test.cpp tests/openpi_client_test.cpp
  LIBS clap_bridge)

# The real-arm path end to end on loopback: Z1Robot + emulator with OpenPiClient + fake server.
clap_add_test(clap_bridge_loop_tests TIMEOUT 60 SOURCES tests/closed_loop_test.cpp LIBS clap_bridge clap_robot)

# Interop with real Python encoders (websockets + msgpack + numpy, as openpi's server).
clap_add_test(clap_bridge_interop_tests TIMEOUT 60 SOURCES tests/openpi_interop_test.cpp LIBS clap_bridge)
if(TARGET clap_bridge_interop_tests)
  target_compile_definitions(clap_bridge_interop_tests PRIVATE
    CLAP_OPENPI_REFERENCE_SERVER="${CMAKE_CURRENT_SOURCE_DIR}/tests/openpi_reference_server.py")
endif()

clap_add_bench(bridge_bench SOURCES bench/bridge_bench.cpp LIBS clap_bridge)

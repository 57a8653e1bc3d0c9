# The live view of a running experiment (docs/live.md): Foxglove WebSocket protocol, HTTP and
# WebSocket server (Boost.Beast, header-only: Debian libboost-dev), the rig's live topics and
# their MCAP recording.
file(GLOB live_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
flexid_add_library(live SOURCES ${live_sources}
  DEPS flexid::rig flexid::datasets
  PRIVATE_DEPS flexid::report Boost::headers nlohmann_json::nlohmann_json Threads::Threads)

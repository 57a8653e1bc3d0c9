# The live view: Foxglove protocol, live topics, the server against a Beast WebSocket client.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_live SOURCES ${sources} DEPS flexid::live flexid::datasets Boost::headers
  nlohmann_json::nlohmann_json)

# The flexid executable: each cmd_*.cpp registers one subcommand (see command.hpp).
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(flexid ${cli_sources})
target_link_libraries(flexid PRIVATE flexid::model flexid::datasets flexid::ident flexid::control
  flexid::rig CLI11::CLI11)
set_target_properties(flexid PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# Where `flexid pipeline` finds the shipped data by default (overridable with --data/--scenarios).
target_compile_definitions(flexid PRIVATE
  FLEXID_DATASETS_DIR="${PROJECT_SOURCE_DIR}/datasets"
  FLEXID_SCENARIOS_DIR="${PROJECT_SOURCE_DIR}/scenarios")

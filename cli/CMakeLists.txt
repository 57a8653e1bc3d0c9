# The flexid executable: each cmd_*.cpp registers one subcommand (see command.hpp).
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(flexid ${cli_sources})
target_link_libraries(flexid PRIVATE flexid::model flexid::datasets flexid::ident flexid::control
  flexid::rig flexid::studies flexid::report CLI11::CLI11)
set_target_properties(flexid PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# Where `flexid pipeline` finds the shipped data by default (overridable with --data/--scenarios):
# PREFIX/FLEXID_INSTALL_DATADIR beside an installed executable, else this source tree.
target_compile_definitions(flexid PRIVATE
  FLEXID_INSTALL_DATADIR="${FLEXID_INSTALL_DATADIR}"
  FLEXID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# `flexid --version` names the git revision it was built from (regenerated at every build).
set(git_revision_header ${PROJECT_BINARY_DIR}/generated/cli/flexid_git_revision.hpp)
add_custom_target(flexid_git_revision
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DGIT_REVISION_HEADER=${git_revision_header} -P ${PROJECT_SOURCE_DIR}/cmake/FlexidGitRevision.cmake
  BYPRODUCTS ${git_revision_header}
  COMMENT "git revision for flexid --version")
add_dependencies(flexid flexid_git_revision)
target_include_directories(flexid PRIVATE ${PROJECT_BINARY_DIR}/generated/cli)
install(TARGETS flexid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

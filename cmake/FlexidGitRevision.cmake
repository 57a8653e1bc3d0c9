# cmake -P script run at every build of the flexid executable: writes GIT_REVISION_HEADER with the
# source tree's `git describe` (or "unknown" outside a git checkout). configure_file rewrites it
# only when the revision changed, so an unchanged tree recompiles nothing.
execute_process(COMMAND git -C "${SOURCE_DIR}" describe --always --dirty --abbrev=12
  OUTPUT_VARIABLE FLEXID_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE result ERROR_QUIET)
if(NOT result EQUAL 0 OR FLEXID_GIT_REVISION STREQUAL "")
  set(FLEXID_GIT_REVISION "unknown")
endif()
file(WRITE "${GIT_REVISION_HEADER}.in"
  "// Generated at build time by cmake/FlexidGitRevision.cmake: do not edit.\n"
  "#pragma once\n#define FLEXID_GIT_REVISION \"@FLEXID_GIT_REVISION@\"\n")
configure_file("${GIT_REVISION_HEADER}.in" "${GIT_REVISION_HEADER}" @ONLY)

# End-to-end tests that run the flexid executable.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
flexid_add_test(test_cli SOURCES ${sources} DEPS flexid::datasets flexid::model flexid::ident flexid::control
  nlohmann_json::nlohmann_json TIMEOUT 300 LOCKED "RigLiveView.*" live_view)
add_dependencies(test_cli flexid)
# The report tests drive Chromium with tests/report/browser_check.cjs and report/web's npm packages.
target_compile_definitions(test_cli PRIVATE FLEXID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# 10 s per controller against the emulator process (ctest -L soak; not in CI).
flexid_add_test(test_cli_soak SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/rig_soak.cpp
  DEPS flexid::datasets flexid::model LABELS soak TIMEOUT 900)
add_dependencies(test_cli_soak flexid)
# The MPI campaign tests need mpirun (FindMPI's MPIEXEC_EXECUTABLE) when flexid has MPI.
if(FLEXID_WITH_MPI)
  target_compile_definitions(test_cli PRIVATE FLEXID_WITH_MPI=1
    FLEXID_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

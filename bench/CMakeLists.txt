# Each bench/*.cpp is one Google Benchmark program: bench_<name>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  flexid_add_benchmark(bench_${name} SOURCES ${src}
    DEPS flexid::model flexid::datasets flexid::ident flexid::control flexid::rig flexid::studies)
endforeach()
# bench_ident times ident's internal Gram kernel against Eigen's (ident/src/pem_internal.hpp).
target_include_directories(bench_ident PRIVATE ${PROJECT_SOURCE_DIR}/ident/src)
# The campaign benchmark runs the flexid executable (and mpirun, when flexid has MPI).
add_dependencies(bench_campaign flexid)
target_compile_definitions(bench_campaign PRIVATE FLEXID_BINARY="$<TARGET_FILE:flexid>")
if(FLEXID_WITH_MPI)
  target_compile_definitions(bench_campaign PRIVATE FLEXID_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# Each bench/*.cpp is one Google Benchmark program: bench_<name>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  flexid_add_benchmark(bench_${name} SOURCES ${src}
    DEPS flexid::model flexid::datasets flexid::ident flexid::control flexid::rig)
endforeach()

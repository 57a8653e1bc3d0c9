# Every dependency is a Debian 12 package installed by scripts/setup.sh.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(SUNDIALS 6.4 REQUIRED COMPONENTS cvodes nvecserial sunmatrixdense sunlinsoldense)
find_package(CLI11 2.1 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
# Boost.Beast and Boost.Asio for the live view's server (header-only; Debian libboost-dev).
find_package(Boost 1.74 REQUIRED)

# MPI (OpenMPI, libopenmpi-dev) for `mpirun -n N flexid scenarios run` (docs/scenarios.md): on
# when found unless -DFLEXID_WITH_MPI=OFF; -DFLEXID_WITH_MPI=ON without it is an error.
find_package(MPI COMPONENTS CXX QUIET)
option(FLEXID_WITH_MPI "Scenario campaigns sharded over MPI ranks (mpirun)" ${MPI_CXX_FOUND})
if(FLEXID_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "FLEXID_WITH_MPI=ON but no MPI C++ library was found (install "
    "libopenmpi-dev and openmpi-bin, or configure with -DFLEXID_WITH_MPI=OFF)")
endif()

# OpenCV core, libsodium and libyaml ship no CMake config: one file wraps each in an imported
# target, used here and by the installed flexidConfig.cmake.
include(FlexidImportedTargets)

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
endif()
if(FLEXID_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

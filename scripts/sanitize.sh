#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer (gcc; clang 14's ASan dies at
# start-up on this glibc): a Release build with -DFLEXID_SANITIZERS=ON in ./build-asan, then
# ctest without the soak, fuzz, package (the out-of-tree consumer is not built with the
# sanitizer runtime) and format labels. Any report fails the run. .ci/run calls it after
# scripts/test.sh (which has installed the packages). No Python module here (-DFLEXID_PYTHON=OFF):
# an ASan-built extension loaded by an uninstrumented python3 needs the ASan runtime
# LD_PRELOADed into the interpreter (and then reports the interpreter's own leaks), so the
# pytest suite runs in the ordinary build only. No MPI either (-DFLEXID_WITH_MPI=OFF): OpenMPI's
# start-up allocations stay reachable at exit and LeakSanitizer reports them; the build without
# MPI is tested here instead (the command says how to enable it).
# -O1, as the AddressSanitizer documentation recommends for it: the build is the larger part of
# this script's time, and gcc compiles the Eigen-heavy sources about 40 % faster at -O1 than at
# -O3 under the sanitizers (ident/src/grey_box.cpp 17.1 -> 10.4 s, pem.cpp 14.1 -> 8.5 s).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
jobs=$(nproc 2>/dev/null || echo 2)
CC=gcc CXX=g++ cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Release -DFLEXID_SANITIZERS=ON \
  -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" -DCMAKE_C_FLAGS_RELEASE="-O1 -DNDEBUG" \
  -DBUILD_TESTING=ON -DFLEXID_BUILD_BENCHMARKS=OFF -DFLEXID_PYTHON=OFF -DFLEXID_WITH_MPI=OFF >/dev/null
cmake --build build-asan -j"$jobs"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan --output-on-failure -j"$jobs" -LE "soak|fuzz|package|format" --timeout 1200

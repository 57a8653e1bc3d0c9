#!/usr/bin/env bash
# Set-up (packages, Release build) and the whole test suite through ctest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
ctest --test-dir build --output-on-failure -j"$(nproc 2>/dev/null || echo 2)" -LE "soak|fuzz"

#!/usr/bin/env bash
# The main job on the embedded default: set-up (packages, Release build), then the flexid
# pipeline on the shipped datasets and the simulated rig. Extra arguments go to the pipeline
# (e.g. --out DIR, --backend udp://HOST:PORT); results land in flexid-out/ by default and a
# second run replaces them (--force), since they are all regenerated from the shipped data.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh" >&2
cd "$root"
exec build/flexid pipeline --force "$@"

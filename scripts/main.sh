#!/usr/bin/env bash
# The main job on the embedded default: set-up (packages, Release build), then the flexid
# pipeline on the shipped datasets and the simulated rig. Extra arguments go to the pipeline.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh" >&2
cd "$root"
if build/flexid pipeline --help >/dev/null 2>&1; then
  exec build/flexid pipeline "$@"
fi
# Until the pipeline subcommand lands, the main job prints the IST rig's model.
exec build/flexid model --preset ist "$@"

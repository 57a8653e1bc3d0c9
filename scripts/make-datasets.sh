#!/usr/bin/env bash
# Regenerates the shipped logs in datasets/ from the simulated IST rig (see datasets/README.md).
# Usage: scripts/make-datasets.sh [path/to/flexid]   (default: build/flexid)
set -euo pipefail
cd "$(dirname "$0")/.."
FLEXID=${1:-build/flexid}
OUT=datasets
sim() { "$FLEXID" simulate --preset ist-rig --force --quiet "$@"; }

# (a) torque steps at 0.5 ms for 1.4 s (seed sec. 4.3): identification and validation.
sim --input step:amplitude=-0.05,start=0.1 --duration 1.4 --ts 0.0005 --seed 1 \
    --out $OUT/ist-step-identification.csv
sim --input step:amplitude=-0.0575,start=0.1 --duration 1.4 --ts 0.0005 --seed 2 \
    --out $OUT/ist-step-validation.csv
# (b) 0.02 rad joint-angle square wave, period 64 s, 1 ms, PD joint loop (seed ch. 5), first 4 s.
sim --input joint-square:amplitude=0.02,period=64,kp=600,kv=8 --duration 4 --ts 0.001 --seed 3 \
    --out $OUT/ist-joint-square-kp600.csv
sim --input joint-square:amplitude=0.02,period=64,kp=45,kv=1 --duration 4 --ts 0.001 --seed 4 \
    --out $OUT/ist-joint-square-kp45.csv
# (c) PRBS torque for ARMAX and grey-box work: one full period of a 10-bit sequence.
sim --input prbs:amplitude=0.02,bits=10,hold=0.005 --duration 5.115 --ts 0.001 --seed 5 \
    --out $OUT/ist-prbs.csv
# (d) PRBS joint-angle reference under the PD joint loop (Kp = 45, Kv = 1): the rich
# counterpart of (b) for ARMAX joint reference -> tip (seed ch. 5 used a single square wave).
sim --input joint-prbs:amplitude=0.02,bits=9,hold=0.01,kp=45,kv=1 --duration 5.11 --ts 0.001 \
    --seed 6 --out $OUT/ist-joint-prbs-kp45.csv
du -ch $OUT/*.csv $OUT/*.yaml | tail -1

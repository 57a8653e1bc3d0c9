#!/usr/bin/env bash
# Builds the libFuzzer targets with clang into ./build-fuzz and runs one of them.
# Usage: scripts/fuzz.sh TARGET SECONDS
#   TARGET: rig_protocol, rig_key_file, log_import, model_file, documents, scenario_file,
#   campaign_rows, excitation_spec, live_protocol.
#   ctest -L fuzz runs each for 10 minutes (not in CI).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${1:?usage: scripts/fuzz.sh TARGET SECONDS}"
seconds="${2:?usage: scripts/fuzz.sh TARGET SECONDS}"
cd "$root"
CXX=clang++ CC=clang cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFLEXID_FUZZ=ON \
  -DBUILD_TESTING=OFF >/dev/null
cmake --build build-fuzz --target "fuzz_$target" -j"$(nproc 2>/dev/null || echo 2)" >/dev/null
corpus="build-fuzz/corpus/$target"
mkdir -p "$corpus"
# Seed a new corpus from the shipped files (sidecars are YAML documents; documents take a
# first byte that picks the loader: 2 = sidecar).
if [ -z "$(ls -A "$corpus")" ]; then
  case "$target" in
    # The first 16 KiB of each shipped log: whole logs (up to 0.9 MB) held the fuzzer at ~90
    # executions/s (docs/bad-inputs.md); the 1 MiB line limit has unit tests of its own.
    log_import) for f in datasets/*.csv; do head -c 16384 "$f" > "$corpus/$(basename "$f")"; done ;;
    model_file) for f in datasets/*.yaml; do head -c 65536 "$f" > "$corpus/$(basename "$f")"; done ;;
    documents)
      for f in datasets/*.yaml; do { printf '\002'; head -c 65535 "$f"; } > "$corpus/sidecar-$(basename "$f")"; done ;;
    # Two bytes (runs in the campaign, where the text splits into two files), then summary rows:
    # in order, out of order, a duplicate, a torn last line.
    excitation_spec)
      for s in 'step:amplitude=0.05,start=0.1' 'prbs:amplitude=0.02,bits=10,hold=0.005' \
        'chirp:amplitude=0.02,f0=0.5,f1=40,duration=10' 'joint-square:amplitude=0.02,period=2' \
        'multisine:amplitude=0.02,f0=0.5,f1=40,count=80,spacing=linear,phases=crest' \
        'multisine:amplitude=0.02,f0=0.5,f1=40,count=40,lines=random-odd,group=4,seed=3'; do
        printf '%s' "$s" > "$corpus/$(printf '%s' "$s" | cksum | cut -d' ' -f1)"
      done ;;
    live_protocol)
      for s in '{"op":"subscribe","subscriptions":[{"id":0,"channelId":1},{"id":1,"channelId":2}]}' \
        '{"op":"unsubscribe","subscriptionIds":[0,1]}' '{"op":"advertise","channels":[]}' \
        '{"op":"getParameters","parameterNames":["a"],"id":"x"}'; do
        printf '%s' "$s" > "$corpus/$(printf '%s' "$s" | cksum | cut -d' ' -f1)"
      done ;;
    campaign_rows)
      header='run,controller,scenario,repetition,seed,rms_error_m,peak_error_m,residual_vibration_m,peak_torque_Nm,settling_time_s,pass,failed,status'
      row() { printf '%s,torque,nominal,%s,7,0.001,0.002,0.0003,0.1,0.37,%s,%s,ok\n' "$1" "$1" "$2" "$3"; }
      { printf '\007\120'; echo "$header"; row 0 pass ''; row 2 fail rms_error_m; row 1 pass '';
        echo "$header"; row 4 pass ''; row 3 pass ''; row 2 fail rms_error_m; printf '5,torq'; } \
        > "$corpus/journals.csv"
      { printf '\003\377'; echo "$header"; row 0 pass ''; row 1 pass ''; row 2 pass ''; } \
        > "$corpus/summary.csv" ;;
  esac
fi
dict=()
case "$target" in
  model_file|documents|scenario_file) dict=(-dict=fuzz/yaml.dict) ;;
esac
[ "$target" = scenario_file ] && [ -z "$(ls -A "$corpus")" ] && cp scenarios/*.yaml "$corpus"/
exec "build-fuzz/fuzz/fuzz_$target" "$corpus" "${dict[@]}" -max_total_time="$seconds" -timeout=10 \
  -print_final_stats=1

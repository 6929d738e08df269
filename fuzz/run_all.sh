#!/usr/bin/env bash
# Runs every fuzz target for 1,000,000 executions or 10 minutes, whichever comes first, from the seed
# corpus in fuzz/corpus/<target> (new inputs go to target/fuzz-corpus/<target>, not into the repo).
# Needs cargo-fuzz (`cargo install cargo-fuzz`); runs on stable Rust with `-s none` (no sanitizer).
# Prints one summary line per target; a crash leaves its input in fuzz/artifacts/<target>/.
set -euo pipefail
cd "$(dirname "$0")"
runs=${RUNS:-1000000}
seconds=${SECONDS_PER_TARGET:-600}
targets=${*:-depth_png camera_json keyboard_json rig_json jsonl stripe_decode features}
cargo fuzz build -s none -O
for t in $targets; do
  work=../target/fuzz-corpus/$t
  mkdir -p "$work"
  log=../target/fuzz-$t.log
  status=ok
  cargo fuzz run -s none -O "$t" "$work" "corpus/$t" -- \
    -runs="$runs" -max_total_time="$seconds" -max_len=16384 -print_final_stats=1 >"$log" 2>&1 || status=FAILED
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  secs=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' || echo "$seconds")
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
  echo "$t: $status, $execs executions in ${secs} s, coverage $cov edges (log $log)"
done

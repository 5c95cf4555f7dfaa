#!/usr/bin/env bash
# Builds the libFuzzer harnesses (preset `fuzz`: clang, ASan + UBSan) and runs each for a bounded
# time from its seed corpus in tests/fuzz/corpus/<target>/ (new inputs go to build/fuzz/corpus/,
# crashes to build/fuzz/artifacts/<target>/). Prints executions and crashes per target; exits 1 if
# any target crashed. Runs FUZZ_JOBS (default: the number of cores) harnesses at a time.
# Usage: scripts/fuzz.sh [seconds per target, default 30] [target ...]
set -euo pipefail
cd "$(dirname "$0")/.."
all_targets=(asf amc bvh model_file recipe server_request client_text)
seconds=${1:-30}
shift || true
# libFuzzer reads -max_total_time=asf as 0, which means no limit at all.
[[ "$seconds" =~ ^[1-9][0-9]*$ ]] || {
  echo "fuzz: seconds per target must be a positive whole number, got '$seconds'" >&2
  echo "usage: scripts/fuzz.sh [seconds per target, default 30] [target ...]" >&2
  exit 2
}
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || {
    echo "fuzz: unknown target '$t' (targets: ${all_targets[*]})" >&2
    exit 2
  }
done
command -v clang++ >/dev/null || {
  echo "fuzz: needs clang++ and libFuzzer: scripts/install-deps.sh (clang libclang-rt-14-dev)" >&2
  exit 1
}
start=$SECONDS
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j "${JOBS:-$(nproc)}"
echo "fuzz: harnesses built in $((SECONDS - start)) s; ${seconds} s per target"
export TDBN_SOURCE_DIR=$PWD
# Leaks are reported at exit by LeakSanitizer; protobuf's and gRPC's one-time globals are not ours.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=\'$PWD/tests/sanitizers/lsan.supp\'}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# Reports with file:line (llvm-14 from scripts/install-deps.sh).
for s in /usr/lib/llvm-14/bin/llvm-symbolizer "$(command -v llvm-symbolizer || true)"; do
  if [ -x "$s" ]; then export ASAN_SYMBOLIZER_PATH=${ASAN_SYMBOLIZER_PATH:-$s}; break; fi
done
# One harness: its log in build/fuzz/<target>.log, its result line in build/fuzz/<target>.result.
run_target() {
  local t=$1 work=build/fuzz/corpus/$1 artifacts=build/fuzz/artifacts/$1 log=build/fuzz/$1.log
  mkdir -p "$work" "$artifacts"
  local before rc=0 execs crashes
  before=$(ls "$artifacts" | wc -l)
  "build/fuzz/tests/fuzz/${t}_fuzz" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" "tests/fuzz/corpus/$t" \
    >"$log" 2>&1 || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  crashes=$(( $(ls "$artifacts" | wc -l) - before ))
  [ "$rc" -eq 0 ] || [ "$crashes" -gt 0 ] || crashes=1
  echo "$t ${execs:-?} $crashes $(ls "$work" | wc -l) $rc" >"build/fuzz/$t.result"
}
# A stopped run stops its harnesses too, instead of leaving them to their time limit.
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
trap 'exit 130' INT TERM
# As many harnesses at a time as there are cores (FUZZ_JOBS): each is single-threaded.
parallel=${FUZZ_JOBS:-$(nproc)}
for t in "${targets[@]}"; do
  rm -f "build/fuzz/$t.result"
  run_target "$t" &
  while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do wait -n || true; done
done
wait
failed=0
printf '%-16s %12s %8s %8s\n' target executions crashes corpus
for t in "${targets[@]}"; do
  read -r name execs crashes corpus rc <"build/fuzz/$t.result" || { name=$t execs=? crashes=1 corpus=? rc=1; }
  printf '%-16s %12s %8s %8s\n' "$name" "$execs" "$crashes" "$corpus"
  [ "$rc" -eq 0 ] || { failed=1; echo "  see build/fuzz/$t.log and build/fuzz/artifacts/$t/"; }
done
echo "fuzz: $((SECONDS - start)) s in all"
exit $failed

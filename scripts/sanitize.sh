#!/usr/bin/env bash
# Builds and tests the sanitizer presets: asan (AddressSanitizer + UBSan + LeakSanitizer; the unit
# and integration tests) and tsan (ThreadSanitizer; the server_*, client_* and faults_input tests).
# Each build compiles only the test binaries its test preset runs (plus the CLIs they spawn), at
# -O1 -g1.
# Any sanitizer report fails the run, including one from a child process a test spawned (whose
# stderr the test captures): reports go to files under build/<preset>/sanitizer-reports/, which
# must stay empty. Third-party suppressions are in tests/sanitizers/. tsan also runs a canary with
# a deliberate race of ours (tests/sanitizers/tsan_canary.cc) that must be reported.
# Usage: scripts/sanitize.sh [asan|tsan|all]   (JOBS=n to change the parallelism)
set -euo pipefail
cd "$(dirname "$0")/.."
which=${1:-all}
case "$which" in
  asan) presets=(asan) ;;
  tsan) presets=(tsan) ;;
  all) presets=(asan tsan) ;;
  *) echo "usage: $0 [asan|tsan|all]" >&2; exit 2 ;;
esac
scripts/install-deps.sh
jobs=${JOBS:-$(nproc)}
summary=()

# The integration tests share one walk/run model that each build trains once and caches
# (tests/common/test_model.cc), in seconds in the release build but slowly under a sanitizer, in
# every test process that starts before the cache exists. When the release build's cached model is
# newer than every source it is trained from, the sanitizer build starts from a copy (with a new
# mtime, so that it counts as fresh there). Nothing goes unchecked: training is single-threaded
# (nothing for TSan to see), and ASan runs it in the model unit tests on their own small models.
seed_test_model() {
  local release_cache=build/release/test_cache/walkrun.tdbn
  local cache=build/$1/test_cache/walkrun.tdbn
  [ -f "$release_cache" ] || return 0
  [ -f "$cache" ] && [ "$cache" -nt "$release_cache" ] && return 0
  if [ -n "$(find core tests/common data/cmu CMakeLists.txt -newer "$release_cache" -print -quit)" ]; then
    return 0  # its sources changed since: the sanitizer build trains its own
  fi
  mkdir -p "$(dirname "$cache")"
  cp "$release_cache" "$cache.tmp" && mv "$cache.tmp" "$cache"
  echo "sanitize: $1: test model copied from the release build's cache"
}
for preset in "${presets[@]}"; do
  start=$(date +%s)
  cmake --preset "$preset" >/dev/null
  # The test binaries are named after their tests; their add_dependencies bring the CLIs.
  mapfile -t targets < <(ctest --preset "$preset" -N | sed -n 's/^ *Test *#[0-9]*: //p')
  [ ${#targets[@]} -gt 0 ] || { echo "sanitize: $preset selects no tests" >&2; exit 1; }
  ntests=${#targets[@]}
  if [ "$preset" = tsan ]; then targets+=(tsan_canary); fi
  cmake --build "build/$preset" -j "$jobs" --target "${targets[@]}"
  built=$(date +%s)
  seed_test_model "$preset"
  reports=$PWD/build/$preset/sanitizer-reports
  rm -rf "$reports"
  mkdir -p "$reports"
  # Spliced into the presets' ASAN/UBSAN/TSAN_OPTIONS: every process writes its reports to
  # $reports/report.<program>.<pid> instead of stderr. Paths are quoted for the sanitizers' option
  # parser, which otherwise splits at a space.
  export TDBN_SANITIZER_LOG_OPTIONS="log_path='$reports/report':log_exe_name=1"
  set +e
  ctest --preset "$preset" -j "$jobs"
  rc=$?
  set -e
  unset TDBN_SANITIZER_LOG_OPTIONS
  found=$(find "$reports" -type f | wc -l)
  if [ "$found" -gt 0 ]; then
    echo "sanitize: $preset: $found sanitizer report file(s):" >&2
    for f in "$reports"/*; do
      echo "==== $f" >&2
      cat "$f" >&2
    done
  fi
  canary=""
  if [ "$preset" = tsan ]; then
    # The canary's deliberate race must be reported: otherwise the annotations or suppressions
    # would hide races in our code too (tests/sanitizers/tsan_canary.cc).
    canary_dir=$PWD/build/tsan/canary-reports
    rm -rf "$canary_dir"
    mkdir -p "$canary_dir"
    canary_options="ignore_noninstrumented_modules=1:suppressions='$PWD/tests/sanitizers/tsan.supp'"
    set +e
    TSAN_OPTIONS="$canary_options:log_path='$canary_dir/report'" \
      build/tsan/tests/sanitizers/tsan_canary >/dev/null
    canary_rc=$?
    set -e
    if [ "$canary_rc" -ne 0 ] && grep -qs CanaryCountFrame "$canary_dir"/*; then
      canary=", canary race reported"
    else
      echo "sanitize: tsan: the canary's deliberate race was NOT reported (exit $canary_rc)" >&2
      rc=1
    fi
  fi
  end=$(date +%s)
  line="$preset: $ntests tests, build $((built - start)) s, tests $((end - built)) s, $found report(s)$canary"
  echo "sanitize: $line"
  summary+=("$line")
  [ "$rc" -eq 0 ] && [ "$found" -eq 0 ] || { echo "sanitize: $preset FAILED" >&2; exit 1; }
done
printf 'sanitize: passed: %s\n' "${summary[@]}"

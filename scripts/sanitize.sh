#!/usr/bin/env bash
# Builds and tests the sanitizer presets: asan (AddressSanitizer + UBSan; unit and integration
# tests) and tsan (ThreadSanitizer; integration tests). Any sanitizer report fails the run: the
# builds use -fno-sanitize-recover=all and the test presets set halt_on_error / exitcode, with the
# third-party suppressions in tests/sanitizers/. Usage: scripts/sanitize.sh [asan|tsan|all]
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
for preset in "${presets[@]}"; do
  start=$(date +%s)
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
  ctest --preset "$preset" -j "$jobs"
  echo "sanitize: $preset passed in $(( $(date +%s) - start )) s"
done

#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs every CTest label
# (unit, integration, behaviour), two soaks (scripts/soak.sh: no gaps, no errors, flat server RSS):
# 200 REALTIME sessions on a call each for 30 s and 2,000 on calls of 100 (attach_many) for 60 s,
# the unit and integration tests again under ASan + UBSan
# (scripts/sanitize.sh asan), the server and client tests under ThreadSanitizer
# (scripts/sanitize.sh tsan), each fuzz harness for 30 s (scripts/fuzz.sh), then the container test
# (scripts/docker-test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh release
ctest --preset release -j "$(nproc)"
scripts/soak.sh --sessions 200 --seconds 30
scripts/soak.sh --sessions 2000 --per-stream 100 --seconds 60
scripts/sanitize.sh asan  # ASan + UBSan build of the unit and integration tests, zero reports
scripts/sanitize.sh tsan  # TSan build of the server_* and client_* tests, zero reports
scripts/fuzz.sh 30  # every libFuzzer harness 30 s (2 at a time) from its seed corpus; a crash fails
scripts/docker-test.sh
